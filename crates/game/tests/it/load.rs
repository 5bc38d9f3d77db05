//! Load test (issue 8): 20 concurrent operator-model players on one loopback server, bounded in
//! time; every player must receive every step of every episode, in order, and every episode
//! must be recorded (source `operator-model`) in one readable file.

use std::path::Path;
use std::time::{Duration, Instant};

use playsafe_game::bot::{play, BotSettings};
use playsafe_game::{serve, Game, GameConfig};
use playsafe_plants::Scenario;

const PLAYERS: usize = 20;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn twenty_concurrent_players_drop_no_steps() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = Scenario::resolve(
        "rigid-object",
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets"),
    )
    .unwrap();
    let cfg = GameConfig {
        scenario,
        dataset_dir: dir.path().to_path_buf(),
        cert_out: None,
        data_root: dir.path().to_path_buf(),
        // Twice real time: 20 players × 100 steps/s.
        speed: 2.0,
        cap: 0.6,
        countdown: 0.0,
    };
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("ws://{}/ws", listener.local_addr().unwrap());
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(serve(listener, Game::new(cfg), async {
        let _ = rx.await;
    }));
    let started = Instant::now();
    let players: Vec<_> = (0..PLAYERS)
        .map(|p| {
            let url = url.clone();
            tokio::spawn(async move {
                let settings = BotSettings {
                    name: format!("load-{p}"),
                    episodes: 1,
                    seed: p as u64,
                    ..BotSettings::default()
                };
                play(&url, &settings).await
            })
        })
        .collect();
    let mut steps = 0;
    for (p, h) in players.into_iter().enumerate() {
        let r = tokio::time::timeout(Duration::from_secs(120), h)
            .await
            .expect("bounded in time")
            .unwrap()
            .unwrap_or_else(|e| panic!("player {p}: {e:#}"));
        assert_eq!(r.episodes, 1, "player {p}");
        assert_eq!(r.dropped_steps, 0, "player {p}: dropped steps");
        assert_eq!(r.steps_received, r.steps_ended, "player {p}");
        steps += r.steps_received;
    }
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "{PLAYERS} players, {steps} steps in {secs:.1} s ({:.0} steps/s)",
        steps as f64 / secs
    );
    let _ = stop.send(());
    let files = server.await.unwrap().unwrap();
    assert_eq!(files.len(), 1);
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), PLAYERS);
    assert!(ds
        .episodes
        .iter()
        .all(|e| e.start.source == playsafe_dataset::SourceKind::OperatorModel));
}
