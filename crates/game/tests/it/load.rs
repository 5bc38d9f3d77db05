//! Load test (issues 8 and 19): 50 concurrent operator-model players on one loopback server
//! for 60 s of real time (`PLAYSAFE_LOAD_SECONDS` to change), each playing episode after
//! episode; every player must receive every step of every episode, in order, every episode
//! must be recorded (source `operator-model`) in readable files, and the memory of the
//! process (server and players) must stay bounded.

use std::time::{Duration, Instant};

use playsafe_game::bot::{play, BotSettings};

use crate::common::{config, start};

const PLAYERS: usize = 50;

/// Resident memory of this process, MiB (Linux `/proc/self/status`).
fn rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(0.0, |kb| kb / 1024.0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fifty_players_for_a_minute_drop_no_steps_and_stay_bounded() {
    let seconds: u64 = std::env::var("PLAYSAFE_LOAD_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path(), "rigid-object", 1.0);
    cfg.cert_out = None;
    // Every player comes from 127.0.0.1 (and reconnects for each episode, before the server
    // has seen its last connection close).
    cfg.limits.max_players_per_address = 2 * PLAYERS;
    let server = start(cfg).await;
    let url = server.bot_url();
    let started = Instant::now();
    let until = started + Duration::from_secs(seconds);
    let players: Vec<_> = (0..PLAYERS)
        .map(|p| {
            let url = url.clone();
            tokio::spawn(async move {
                let mut total = (0usize, 0u64, 0u64, 0u64);
                let mut round = 0u64;
                while Instant::now() < until {
                    let settings = BotSettings {
                        name: format!("load-{p}"),
                        episodes: 1,
                        seed: p as u64 * 1000 + round,
                        ..BotSettings::default()
                    };
                    let r = play(&url, &settings).await?;
                    total.0 += r.episodes;
                    total.1 += r.dropped_steps;
                    total.2 += r.steps_received;
                    total.3 += r.steps_ended;
                    round += 1;
                }
                anyhow::Ok(total)
            })
        })
        .collect();
    // Memory, sampled every second while they play.
    let peak = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let sampler = tokio::spawn({
        let peak = peak.clone();
        async move {
            loop {
                peak.fetch_max(rss_mib() as u64, std::sync::atomic::Ordering::Relaxed);
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        }
    });
    let (mut episodes, mut steps) = (0, 0);
    for (p, h) in players.into_iter().enumerate() {
        let (e, dropped, received, ended) =
            tokio::time::timeout(Duration::from_secs(seconds + 120), h)
                .await
                .expect("bounded in time")
                .unwrap()
                .unwrap_or_else(|e| panic!("player {p}: {e:#}"));
        assert!(e >= 1, "player {p} finished no episode");
        assert_eq!(dropped, 0, "player {p}: dropped steps");
        assert_eq!(received, ended, "player {p}");
        episodes += e;
        steps += received;
    }
    let secs = started.elapsed().as_secs_f64();
    sampler.abort();
    let peak = peak.load(std::sync::atomic::Ordering::Relaxed);
    eprintln!(
        "{PLAYERS} players, {episodes} episodes, {steps} steps in {secs:.1} s ({:.0} steps/s); peak RSS {peak} MiB",
        steps as f64 / secs
    );
    // Bounded: the process (server and the 50 players) stays well under 1 GiB.
    assert!(peak < 1024, "peak RSS {peak} MiB");
    let recorded = server.game.recorded_episodes();
    let files = server.stop().await;
    let mut read = 0;
    for f in &files {
        let ds = playsafe_dataset::read_file(f).unwrap();
        assert!(ds
            .episodes
            .iter()
            .all(|e| e.start.source == playsafe_dataset::SourceKind::OperatorModel));
        read += ds.episodes.len();
    }
    assert_eq!(read as u64, recorded);
    assert_eq!(read, episodes, "every episode played is recorded");
}
