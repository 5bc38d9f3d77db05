//! The game's WebSocket protocol end to end, with a Rust client against an in-process server on
//! loopback: the episode flow, recording, live certification, and bad messages closing only
//! their own connection.

use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use playsafe_game::protocol::ServerMsg;
use serde_json::json;
use tokio_tungstenite::tungstenite::Message;

use crate::common::{config, scenario, send, start, Ws};

/// The next protocol message; `None` once the connection is closed (within 20 s).
async fn next(ws: &mut Ws) -> Option<ServerMsg> {
    crate::common::next(ws).await.ok()
}

async fn hello(ws: &mut Ws) -> u64 {
    send(ws, json!({"type": "hello", "name": "tester"})).await;
    match next(ws).await {
        Some(ServerMsg::Welcome { player, h, .. }) => {
            assert_eq!(h, 0.02);
            player
        }
        m => panic!("expected welcome, got {m:?}"),
    }
}

/// Plays one episode with a steering law `command(y, x)`; returns (outcome, steps, states seen).
async fn play_one(ws: &mut Ws, command: impl Fn(&[f64]) -> [f64; 2]) -> (String, u64, u64, String) {
    send(ws, json!({"type": "start"})).await;
    let mut states = 0;
    let mut last_k = 0;
    loop {
        match next(ws).await.expect("connection open") {
            ServerMsg::Episode { .. } => {}
            ServerMsg::State { k, x, .. } => {
                assert_eq!(k, last_k + 1, "no dropped steps");
                last_k = k;
                states += 1;
                let c = command(&x);
                send(ws, json!({"type": "input", "command": c})).await;
            }
            ServerMsg::End {
                outcome,
                steps,
                file,
                ..
            } => return (outcome, steps, states, file.expect("recorded")),
            ServerMsg::Certified { .. } | ServerMsg::Coverage(_) => {}
            m => panic!("unexpected {m:?}"),
        }
    }
}

/// Steers the assisted rigid object to the goal (2, 0): a velocity-tracking command.
fn to_goal(x: &[f64]) -> [f64; 2] {
    let v_des = [(2.0 - x[0]).clamp(-0.5, 0.5), (0.0 - x[2]).clamp(-0.5, 0.5)];
    [2.0 * (v_des[0] - x[1]), 2.0 * (v_des[1] - x[3])]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_episode_is_played_recorded_and_certified_live() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), "rigid-object", 50.0)).await;
    let mut ws = server.human().await;
    let player = hello(&mut ws).await;
    let (outcome, steps, states, file) = play_one(&mut ws, to_goal).await;
    assert_eq!(outcome, "goal");
    assert_eq!(steps, states, "a state message for every step");
    assert!(file.contains("/human/"), "{file}");
    // The live certification arrives as a broadcast.
    let mut certified = None;
    let mut coverage = None;
    while coverage.is_none() {
        match next(&mut ws).await.unwrap() {
            ServerMsg::Certified {
                valid,
                player: p,
                reason,
                radius,
                ..
            } => {
                assert_eq!(p, player);
                assert!(valid, "{reason:?}");
                certified = Some(radius);
            }
            ServerMsg::Coverage(c) => coverage = Some(c),
            _ => {}
        }
    }
    let cov = coverage.unwrap();
    assert!(certified.unwrap() > 0.0);
    assert_eq!((cov.valid_episodes, cov.episodes), (1, 1));
    assert!(cov.fraction > 0.0);
    // A second episode, aborted mid-way, is recorded too.
    send(&mut ws, json!({"type": "start"})).await;
    loop {
        if let Some(ServerMsg::State { k, .. }) = next(&mut ws).await {
            // Some input (an episode without any is not recorded), then abort.
            send(&mut ws, json!({"type": "input", "command": [0.2, 0.0]})).await;
            if k >= 10 {
                send(&mut ws, json!({"type": "abort"})).await;
                break;
            }
        }
    }
    loop {
        if let Some(ServerMsg::End { outcome, .. }) = next(&mut ws).await {
            assert_eq!(outcome, "aborted");
            break;
        }
    }
    drop(ws);
    let files = server.stop().await;
    assert_eq!(files.len(), 1);
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), 2);
    assert_eq!(
        ds.episodes[0].start.source,
        playsafe_dataset::SourceKind::Human
    );
    assert_eq!(ds.episodes[0].start.source_name, "tester");
    // `playsafe certify` on the recording reproduces the live certificate's trajectory.
    let live = playsafe_certify::read_certificate(&dir.path().join("live.cert.json")).unwrap();
    let fresh = playsafe_certify::certify(
        &scenario("rigid-object"),
        &files,
        &playsafe_certify::CertifyOptions::default(),
    )
    .unwrap()
    .certificate;
    assert_eq!(live.trajectories.len(), 1);
    assert_eq!(fresh.trajectories.len(), 1);
    // The live certificate names its recording relative to the dataset root (DESIGN.md §4.1).
    let named = &live.trajectories[0].source.file;
    assert!(named.starts_with("human/play-"), "{named}");
    assert!(dir.path().join(named).is_file(), "{named}");
    let (a, b) = (&live.trajectories[0], &fresh.trajectories[0]);
    assert_eq!(
        (a.q.clone(), a.omega.clone(), a.goal_step),
        (b.q.clone(), b.omega.clone(), b.goal_step)
    );
    assert_eq!(
        (a.k.clone(), a.p.clone(), a.alpha, a.r0),
        (b.k.clone(), b.p.clone(), b.alpha, b.r0)
    );
    assert_eq!(live.coverage, fresh.coverage);
}

/// The car (issue 21): the welcome says the stick is a velocity command with its speeds; an
/// episode steered to car-wide's Goal is recorded as a valid run of the plant; its live
/// certification arrives, as a certificate or — while the car's input band over the tube is
/// not certified — as a reason, and the coverage counts the episode either way.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_car_episode_is_recorded_and_its_live_certification_reported() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), "car-wide", 50.0)).await;
    let mut ws = server.human().await;
    send(&mut ws, json!({"type": "hello", "name": "driver"})).await;
    match next(&mut ws).await {
        Some(ServerMsg::Welcome {
            command,
            speeds,
            assist,
            scenario,
            ..
        }) => {
            assert_eq!(command, playsafe_game::protocol::CommandKind::Velocity);
            assert_eq!(speeds, Some([0.7, 1.5]));
            assert!(assist);
            assert_eq!(scenario["plant"]["kind"], "car");
        }
        m => panic!("expected welcome, got {m:?}"),
    }
    // Towards the goal (6, 0) with a small stick: the lower command speed, 0.7 m/s.
    let (outcome, steps, states, file) = play_one(&mut ws, |x| {
        let (dx, dy) = (6.0 - x[0], -x[1]);
        let n = dx.hypot(dy).max(1e-9);
        [0.1 * dx / n, 0.1 * dy / n]
    })
    .await;
    assert_eq!(outcome, "goal");
    assert_eq!(steps, states);
    let (valid, reason) = loop {
        if let Some(ServerMsg::Certified { valid, reason, .. }) = next(&mut ws).await {
            break (valid, reason);
        }
    };
    let coverage = loop {
        if let Some(ServerMsg::Coverage(c)) = next(&mut ws).await {
            break c;
        }
    };
    assert_eq!(coverage.episodes, 1);
    assert_eq!(coverage.valid_episodes, usize::from(valid));
    if !valid {
        let reason = reason.expect("a reason");
        assert!(!reason.is_empty());
        eprintln!("not certified live: {reason}");
    }
    drop(ws);
    let files = server.stop().await;
    assert_eq!(files.len(), 1);
    assert!(file.contains("/human/"), "{file}");
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), 1);
    let e = &ds.episodes[0];
    assert_eq!(e.end.outcome, playsafe_dataset::Outcome::Goal);
    // The recording re-run from its core inputs is a valid trajectory of the car.
    let s = scenario("car-wide");
    let omegas: Vec<nalgebra::DVector<f64>> = e
        .samples
        .iter()
        .filter_map(|x| x.omega.clone().map(nalgebra::DVector::from_vec))
        .collect();
    let run = playsafe_plants::rollout::rollout(
        &s,
        e.start.init_offset.as_deref().unwrap(),
        playsafe_plants::rollout::Drive::Core(&omegas),
        s.h / 10.0,
        playsafe_plants::rollout::StopAt::InputsEnd,
    )
    .unwrap();
    run.is_valid(&s).unwrap();
    assert!(e.samples.iter().all(|x| 0.5 < x.x[3] && x.x[3] < 2.5));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_messages_close_only_their_connection() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), "rigid-object", 20.0)).await;
    // A player in an episode keeps receiving states while others misbehave.
    let mut good = server.human().await;
    hello(&mut good).await;
    send(&mut good, json!({"type": "start"})).await;

    let cases: Vec<(Message, u16)> = vec![
        (Message::Text("not json".into()), 1008),
        (
            Message::Text(json!({"type": "fly"}).to_string().into()),
            1008,
        ),
        (
            Message::Text(
                json!({"type": "input", "command": [1, 2, 3]})
                    .to_string()
                    .into(),
            ),
            1008,
        ),
        (Message::Text("x".repeat(5000).into()), 1009),
        (Message::Binary(vec![1, 2, 3].into()), 1003),
        (
            Message::Text(json!({"type": "hello", "kind": "human"}).to_string().into()),
            1008,
        ),
    ];
    for (i, (msg, code)) in cases.into_iter().enumerate() {
        let mut bad = server.human().await;
        // (The last case is a second hello after the first.)
        hello(&mut bad).await;
        bad.send(msg).await.unwrap();
        let mut got = None;
        while let Some(m) = tokio::time::timeout(Duration::from_secs(10), bad.next())
            .await
            .unwrap()
        {
            match m {
                Ok(Message::Close(Some(f))) => {
                    got = Some(u16::from(f.code));
                    break;
                }
                Ok(Message::Close(None)) | Err(_) => break,
                _ => {}
            }
        }
        assert_eq!(got, Some(code), "case {i}");
    }
    // A 10 MB frame, far beyond the limit: refused by the WebSocket layer, with a close frame
    // (1009) that reaches the client — the rest of the frame is read and discarded, so the
    // close is not lost to a TCP reset.
    let mut huge = server.human().await;
    hello(&mut huge).await;
    let _ = huge.send(Message::Text("y".repeat(10 << 20).into())).await;
    let code = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            match huge.next().await {
                Some(Ok(Message::Close(Some(f)))) => return Some(u16::from(f.code)),
                None | Some(Err(_)) | Some(Ok(Message::Close(None))) => return None,
                _ => {}
            }
        }
    })
    .await
    .unwrap();
    assert_eq!(code, Some(1009));
    // The good player's episode went on to its end, and the next one plays.
    loop {
        if let Some(ServerMsg::End { .. }) = next(&mut good).await {
            break;
        }
    }
    send(&mut good, json!({"type": "start"})).await;
    let mut seen = 0;
    while seen < 20 {
        if let Some(ServerMsg::State { .. }) = next(&mut good).await {
            seen += 1;
        }
    }
    drop(good);
    server.stop().await;
}

/// With rotation (here: a new file for every episode), the live certificate written after the
/// server stops cites every recording with the SHA-256 of the finished file on disk, rotated
/// files included (DESIGN.md §4.1).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_live_certificate_is_rebound_to_rotated_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path(), "rigid-object", 50.0);
    cfg.limits.rotate_bytes = 1;
    let server = start(cfg).await;
    let mut ws = server.human().await;
    hello(&mut ws).await;
    let mut files = Vec::new();
    for _ in 0..3 {
        let (outcome, _, _, file) = play_one(&mut ws, to_goal).await;
        assert_eq!(outcome, "goal");
        files.push(file);
        // Its certification and the new coverage.
        loop {
            if let Some(ServerMsg::Coverage(c)) = next(&mut ws).await {
                if c.episodes == files.len() {
                    break;
                }
            }
        }
    }
    files.dedup();
    assert_eq!(files.len(), 3, "one file per episode");
    drop(ws);
    server.stop().await;
    let live = playsafe_certify::read_certificate(&dir.path().join("live.cert.json")).unwrap();
    assert!(!live.trajectories.is_empty());
    for t in &live.trajectories {
        let bytes = std::fs::read(dir.path().join(&t.source.file)).unwrap();
        assert_eq!(
            t.source.sha256,
            playsafe_certify::format::sha256_hex(&bytes),
            "{}",
            t.source.file
        );
    }
}
