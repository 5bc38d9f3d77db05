//! The operator model against the real game server, in process on a loopback port.

use std::path::{Path, PathBuf};

use playsafe_game::bot::{play, BotReport, BotSettings};

use crate::common::{config, start};

/// Serves `scenario` on 127.0.0.1 at `speed` times real time, plays `settings` against it,
/// stops the server and returns the report and the dataset files it finished.
async fn play_against_server(
    scenario: &str,
    speed: f64,
    settings: &BotSettings,
    dir: &Path,
) -> (BotReport, Vec<PathBuf>) {
    let mut cfg = config(dir, scenario, speed);
    cfg.cert_out = None;
    let server = start(cfg).await;
    let report = play(&server.bot_url(), settings)
        .await
        .unwrap_or_else(|e| panic!("{scenario}: {e:#}"));
    let files = server.stop().await;
    (report, files)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bot_plays_two_rigid_object_episodes_to_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let settings = BotSettings {
        name: "test-bot".into(),
        episodes: 2,
        seed: 1,
        ..BotSettings::default()
    };
    let (report, files) = play_against_server("rigid-object", 10.0, &settings, dir.path()).await;
    assert_eq!(report.episodes, 2);
    assert_eq!(report.outcomes, ["goal", "goal"], "{report:?}");
    assert_eq!(report.dropped_steps, 0);
    assert_eq!(report.steps_received, report.steps_ended);
    assert!(report.steps_ended > 100, "{report:?}");
    // Both episodes were recorded as the operator model's.
    assert_eq!(files.len(), 1);
    assert!(files[0].starts_with(dir.path().join("operator-model")));
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), 2);
    for e in &ds.episodes {
        assert_eq!(e.start.source, playsafe_dataset::SourceKind::OperatorModel);
        assert_eq!(e.start.source_name, "test-bot");
    }
    // The bot waited for the first episode's live certification, so the second starts where
    // the updated cover says (not at Init's centre again, the first suggestion).
    let offset = |i: usize| ds.episodes[i].start.init_offset.clone().unwrap();
    assert_eq!(offset(0), [0.0, 0.0]);
    assert_ne!(offset(1), offset(0));
}

/// The operator model drives the car through car-sbend's S-bend to the goal, against the real
/// server (its episodes recorded whether or not they can be certified live yet).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bot_drives_the_car_through_the_s_bend() {
    let dir = tempfile::tempdir().unwrap();
    let settings = BotSettings {
        name: "test-bot".into(),
        episodes: 2,
        seed: 1,
        ..BotSettings::default()
    };
    let (report, files) = play_against_server("car-sbend", 10.0, &settings, dir.path()).await;
    assert_eq!(report.outcomes, ["goal", "goal"], "{report:?}");
    assert_eq!(report.dropped_steps, 0);
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), 2);
    for e in &ds.episodes {
        assert_eq!(e.end.outcome, playsafe_dataset::Outcome::Goal);
        // x = (X, Y, θ, v): never outside the assist's speeds.
        assert!(e.samples.iter().all(|s| 0.69 < s.x[3] && s.x[3] < 1.51));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unreachable_server_is_a_clear_error() {
    // A port that was just free: nothing listens there any more.
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let err = play(
        &format!("ws://127.0.0.1:{port}/ws"),
        &BotSettings::default(),
    )
    .await
    .unwrap_err();
    assert!(
        format!("{err:#}").contains("connecting to the game server"),
        "{err:#}"
    );
}

/// Success rates of the operator model on every scenario against the server (run with
/// `--ignored --nocapture`; `BOT_EPISODES` episodes each, default 20, at `BOT_SPEED` times
/// real time, default 10).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore]
async fn success_rates_against_the_server() {
    let episodes = std::env::var("BOT_EPISODES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let speed = std::env::var("BOT_SPEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    for scenario in [
        "rigid-object",
        "rigid-object-wide",
        "point-mass",
        "rigid-object-maze",
        "quadrotor-2d",
        "car-sbend",
        "car-wide",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let settings = BotSettings {
            episodes,
            seed: 7,
            ..BotSettings::default()
        };
        let (r, _) = play_against_server(scenario, speed, &settings, dir.path()).await;
        let goals = r.outcomes.iter().filter(|o| *o == "goal").count();
        eprintln!(
            "{scenario}: {goals}/{} goal, outcomes {:?}, {} steps, {} dropped, {:.1} s",
            r.episodes, r.outcomes, r.steps_ended, r.dropped_steps, r.seconds
        );
    }
}
