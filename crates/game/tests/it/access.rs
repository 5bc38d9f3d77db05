//! Issue 19 end to end: who may connect (hostile origins, missing or wrong tokens, foreign
//! Host names, claimed kinds), the caps, empty episodes, idle players, players who do not
//! read, and shutdown with players mid-episode.

use std::time::{Duration, Instant};

use futures_util::SinkExt;
use playsafe_dataset::{Outcome, SourceKind};
use playsafe_game::protocol::ServerMsg;
use serde_json::json;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::{Error as WsError, Message};

use crate::common::{config, connect, next, send, start, Ws};

/// The close code the server ends with, skipping messages.
async fn close_code(ws: &mut Ws) -> Option<u16> {
    loop {
        if let Err(code) = next(ws).await {
            return code;
        }
    }
}

/// The HTTP status of a refused WebSocket handshake.
fn refused(r: Result<Ws, WsError>) -> u16 {
    match r {
        Err(WsError::Http(resp)) => resp.status().as_u16(),
        Err(e) => panic!("expected an HTTP refusal, got {e}"),
        Ok(_) => panic!("expected a refusal, the connection was accepted"),
    }
}

/// A raw HTTP/1.1 request; returns the whole response.
async fn http(addr: std::net::SocketAddr, request: &str) -> String {
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(request.as_bytes()).await.unwrap();
    let mut out = String::new();
    tokio::time::timeout(Duration::from_secs(10), s.read_to_string(&mut out))
        .await
        .unwrap()
        .unwrap();
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hostile_pages_and_missing_tokens_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), "rigid-object", 20.0)).await;
    let a = server.game.access();
    let (page, bot) = (a.page_token().to_string(), a.bot_token().to_string());
    let own = server.origin();
    let addr = server.addr;
    // A hostile page: right token (it cannot know it, but even so) from a foreign origin.
    for origin in ["http://evil.example", "null", "http://127.0.0.1:1"] {
        assert_eq!(
            refused(connect(addr, Some(&page), Some(origin)).await),
            403,
            "{origin}"
        );
    }
    // No token, a wrong token, the page token without a browser's Origin.
    assert_eq!(refused(connect(addr, None, Some(&own)).await), 403);
    assert_eq!(refused(connect(addr, Some("00ff"), Some(&own)).await), 403);
    assert_eq!(refused(connect(addr, Some(&page), None).await), 403);
    // DNS rebinding: a foreign name resolving here gets neither the page nor the game.
    let rebound = http(
        addr,
        "GET / HTTP/1.1\r\nHost: evil.example:8080\r\nConnection: close\r\n\r\n",
    )
    .await;
    assert!(rebound.starts_with("HTTP/1.1 403"), "{rebound}");
    assert!(!rebound.contains(&page));
    // The page from its own name carries the page token, uncached and unframeable.
    let served = http(
        addr,
        &format!("GET / HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
    )
    .await;
    assert!(served.starts_with("HTTP/1.1 200"), "{}", &served[..200]);
    let body = &served[served.find("\r\n\r\n").unwrap()..];
    assert_eq!(
        playsafe_game::access::page_token_of(body),
        Some(page.as_str())
    );
    let lower = served.to_ascii_lowercase();
    assert!(lower.contains("cache-control: no-store"));
    assert!(lower.contains("x-frame-options: deny"));
    // The course for the start screen.
    let course = http(
        addr,
        &format!("GET /scenario HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
    )
    .await;
    assert!(course.starts_with("HTTP/1.1 200"), "{}", &course[..200]);
    assert!(course.contains("\"unsafe\"") && course.contains("\"coverage\""));
    // The operator model's token without an Origin is the operator model; a page-token
    // connection claiming to be the operator model is refused.
    let mut ws = connect(addr, Some(&bot), None).await.unwrap();
    send(&mut ws, json!({"type": "hello", "kind": "operator-model"})).await;
    match next(&mut ws).await {
        Ok(ServerMsg::Welcome { kind, .. }) => {
            assert_eq!(kind, playsafe_game::protocol::PlayerKind::OperatorModel)
        }
        m => panic!("{m:?}"),
    }
    let mut ws = server.human().await;
    send(&mut ws, json!({"type": "hello", "kind": "operator-model"})).await;
    assert_eq!(close_code(&mut ws).await, Some(1008));
    assert!(server.stop().await.is_empty(), "nothing was recorded");
}

/// Plays one episode to its end with `command` at every state; returns the `end`.
async fn play(ws: &mut Ws, command: [f64; 2], abort_at: Option<u64>) -> ServerMsg {
    send(ws, json!({"type": "start"})).await;
    loop {
        match next(ws).await.expect("open") {
            ServerMsg::State { k, .. } => {
                send(ws, json!({"type": "input", "command": command})).await;
                if abort_at == Some(k) {
                    send(ws, json!({"type": "abort"})).await;
                }
            }
            m @ ServerMsg::End { .. } => return m,
            _ => {}
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn episodes_without_input_are_not_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), "rigid-object", 50.0)).await;
    let mut ws = server.human().await;
    send(&mut ws, json!({"type": "hello", "name": "idle"})).await;
    assert!(matches!(next(&mut ws).await, Ok(ServerMsg::Welcome { .. })));
    // Start, no input, abort: not recorded.
    match play(&mut ws, [0.0, 0.0], Some(5)).await {
        ServerMsg::End {
            recorded,
            file,
            outcome,
            ..
        } => {
            assert!(!recorded && file.is_none());
            assert_eq!(outcome, "aborted");
        }
        m => panic!("{m:?}"),
    }
    // A little input, then abort: recorded.
    match play(&mut ws, [0.3, 0.0], Some(5)).await {
        ServerMsg::End { recorded, file, .. } => assert!(recorded && file.is_some()),
        m => panic!("{m:?}"),
    }
    // Connect and leave without playing: nothing.
    let mut other = server.human().await;
    send(&mut other, json!({"type": "hello"})).await;
    drop(other);
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(server.game.empty_episodes(), 1);
    assert_eq!(server.game.recorded_episodes(), 1);
    drop(ws);
    let files = server.stop().await;
    assert_eq!(files.len(), 1);
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), 1);
    assert_eq!(ds.episodes[0].start.source, SourceKind::Human);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn players_over_the_caps_are_told_to_come_back_later() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path(), "rigid-object", 20.0);
    cfg.limits.max_players = 2;
    let server = start(cfg).await;
    let mut a = server.human().await;
    let mut b = server.human().await;
    for ws in [&mut a, &mut b] {
        send(ws, json!({"type": "hello"})).await;
        assert!(matches!(next(ws).await, Ok(ServerMsg::Welcome { .. })));
    }
    let mut c = server.human().await;
    match next(&mut c).await {
        Ok(ServerMsg::Error { message }) => assert!(message.contains("full"), "{message}"),
        m => panic!("{m:?}"),
    }
    assert_eq!(close_code(&mut c).await, Some(1013));
    // One leaves: there is room again.
    a.close(None).await.unwrap();
    drop(a);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut d = server.human().await;
    send(&mut d, json!({"type": "hello"})).await;
    assert!(matches!(next(&mut d).await, Ok(ServerMsg::Welcome { .. })));
    drop((b, d));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_requests_idle_players_and_players_who_do_not_read_are_cut() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path(), "rigid-object", 10.0);
    cfg.limits.header_timeout = Duration::from_millis(500);
    cfg.limits.idle_timeout = Duration::from_millis(800);
    cfg.limits.hello_timeout = Duration::from_millis(800);
    cfg.limits.outgoing_queue = 16;
    let server = start(cfg).await;
    let addr = server.addr;
    // A half-open request: headers never finished.
    let mut slow = tokio::net::TcpStream::connect(addr).await.unwrap();
    slow.write_all(b"GET / HTTP/1.1\r\nHost: x").await.unwrap();
    let t = Instant::now();
    let mut buf = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(5), slow.read_to_end(&mut buf))
        .await
        .expect("the server closes a half-open request");
    assert!(t.elapsed() < Duration::from_secs(3), "{:?}", t.elapsed());
    // A connection that sends nothing, and one idle after a complete request (keep-alive).
    let mut mute = tokio::net::TcpStream::connect(addr).await.unwrap();
    let mut kept = tokio::net::TcpStream::connect(addr).await.unwrap();
    kept.write_all(format!("GET /scenario HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
        .await
        .unwrap();
    let t = Instant::now();
    for s in [&mut mute, &mut kept] {
        let mut buf = Vec::new();
        let _ = tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut buf))
            .await
            .expect("the server closes an idle connection");
    }
    assert!(t.elapsed() < Duration::from_secs(3), "{:?}", t.elapsed());
    // No hello.
    let mut silent = server.human().await;
    assert_eq!(close_code(&mut silent).await, Some(1008));
    // Idle after hello.
    let mut idle = server.human().await;
    send(&mut idle, json!({"type": "hello"})).await;
    assert!(matches!(
        next(&mut idle).await,
        Ok(ServerMsg::Welcome { .. })
    ));
    assert_eq!(close_code(&mut idle).await, Some(1001));
    drop((silent, idle));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_player_who_does_not_read_is_dropped_and_the_episode_kept() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path(), "rigid-object", 200.0);
    cfg.limits.outgoing_queue = 16;
    cfg.cert_out = None;
    let server = start(cfg).await;
    // A player who keeps starting episodes and steering but never reads a message: once the
    // connection's buffers are full, the player is dropped.
    let mut deaf = server.human().await;
    send(&mut deaf, json!({"type": "hello", "name": "deaf"})).await;
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut dropped = false;
    while Instant::now() < deadline {
        let sent = async {
            deaf.send(Message::Text(json!({"type": "start"}).to_string().into()))
                .await?;
            deaf.send(Message::Text(
                json!({"type": "input", "command": [0.3, 0.2]})
                    .to_string()
                    .into(),
            ))
            .await
        };
        if tokio::time::timeout(Duration::from_secs(1), sent)
            .await
            .map_or(true, |r| r.is_err())
        {
            dropped = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(dropped, "the deaf player was never dropped");
    // Meanwhile another player is served normally.
    let mut ok = server.human().await;
    send(&mut ok, json!({"type": "hello"})).await;
    assert!(matches!(next(&mut ok).await, Ok(ServerMsg::Welcome { .. })));
    drop((deaf, ok));
    let files = server.stop().await;
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert!(!ds.episodes.is_empty());
    assert!(ds.episodes.iter().all(|e| e.start.source_name == "deaf"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_records_running_episodes_as_aborted_and_is_quick() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(config(dir.path(), "rigid-object", 1.0)).await;
    let mut players = Vec::new();
    for p in 0..10 {
        let mut ws = server.human().await;
        send(&mut ws, json!({"type": "hello", "name": format!("p{p}")})).await;
        assert!(matches!(next(&mut ws).await, Ok(ServerMsg::Welcome { .. })));
        send(&mut ws, json!({"type": "start"})).await;
        send(&mut ws, json!({"type": "input", "command": [0.2, 0.1]})).await;
        players.push(ws);
    }
    // Every player is mid-episode.
    for ws in &mut players {
        loop {
            if let Ok(ServerMsg::State { k, .. }) = next(ws).await {
                if k >= 10 {
                    break;
                }
            }
        }
    }
    // A half-open request and an idle connection do not hold the shutdown up.
    let mut half = tokio::net::TcpStream::connect(server.addr).await.unwrap();
    half.write_all(b"GET / HTTP/1.1\r\nHo").await.unwrap();
    let _idle = tokio::net::TcpStream::connect(server.addr).await.unwrap();
    let t = Instant::now();
    let readers: Vec<_> = players
        .into_iter()
        .map(|mut ws| tokio::spawn(async move { close_code(&mut ws).await }))
        .collect();
    let files = server.stop().await;
    let took = t.elapsed();
    eprintln!("shutdown with 10 players mid-episode: {took:?}");
    assert!(took < Duration::from_secs(2), "shutdown took {took:?}");
    for r in readers {
        assert_eq!(r.await.unwrap(), Some(1001), "told the server is stopping");
    }
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), 10);
    assert!(ds
        .episodes
        .iter()
        .all(|e| e.end.outcome == Outcome::Aborted));
}

/// The name of the threads of [`a_burst_of_150_disconnects_is_recorded_with_bounded_threads`]'s
/// own runtime (its workers and its blocking pool, where the re-simulations run).
const BURST_THREADS: &str = "ps-burst-test";

/// Threads of this process named `name` (Linux `/proc/self/task/*/comm`): the other tests of
/// this binary run concurrently with their own runtimes and must not count.
fn threads(name: &str) -> usize {
    std::fs::read_dir("/proc/self/task")
        .map(|tasks| {
            tasks
                .flatten()
                .filter(|t| {
                    std::fs::read_to_string(t.path().join("comm"))
                        .is_ok_and(|c| c.trim_end() == name)
                })
                .count()
        })
        .unwrap_or(0)
}

/// A burst of 150 players leaving mid-episode at once: every episode is recorded (aborted),
/// through one writer thread and a few re-simulations at a time — no thread per player.
#[test]
fn a_burst_of_150_disconnects_is_recorded_with_bounded_threads() {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name(BURST_THREADS)
        .enable_all()
        .build()
        .unwrap()
        .block_on(burst());
}

async fn burst() {
    const N: usize = 150;
    let dir = tempfile::tempdir().unwrap();
    // At real time (speed 1): a rigid-object episode lasts up to 15 s, so connecting all 150
    // players on a loaded machine cannot outlast the first ones' episodes (at 5× it did, in
    // CI: those ended by time-out, not by the disconnect).
    let mut cfg = config(dir.path(), "rigid-object", 1.0);
    cfg.cert_out = None;
    cfg.limits.max_players_per_address = N;
    cfg.limits.max_connections_per_address = 2 * N;
    let server = start(cfg).await;
    let before = threads(BURST_THREADS);
    let mut players = Vec::new();
    for p in 0..N {
        let mut ws = server.human().await;
        send(&mut ws, json!({"type": "hello", "name": format!("b{p}")})).await;
        assert!(matches!(next(&mut ws).await, Ok(ServerMsg::Welcome { .. })));
        send(&mut ws, json!({"type": "start"})).await;
        send(&mut ws, json!({"type": "input", "command": [0.2, 0.0]})).await;
        players.push(ws);
    }
    for ws in &mut players {
        while !matches!(next(ws).await, Ok(ServerMsg::State { k, .. }) if k >= 3) {}
    }
    drop(players);
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut peak = 0;
    while server.game.recorded_episodes() < N as u64 {
        peak = peak.max(threads(BURST_THREADS));
        assert!(
            Instant::now() < deadline,
            "{} recorded",
            server.game.recorded_episodes()
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    eprintln!("threads: {before} before the burst, peak {peak} while recording {N} episodes");
    // Two re-simulations run at a time (the rollout semaphore); tokio's blocking pool may
    // still start a few more threads than it uses while earlier ones turn idle. A thread per
    // player would be 150 more.
    assert!(peak <= before + 32, "threads {before} → {peak}");
    let files = server.stop().await;
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), N);
    let outcomes: Vec<Outcome> = ds.episodes.iter().map(|e| e.end.outcome).collect();
    assert!(
        outcomes.iter().all(|o| *o == Outcome::Aborted),
        "{outcomes:?}"
    );
}
