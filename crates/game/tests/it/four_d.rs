//! The game on an Init over start velocities as well as positions (issue 23, DESIGN.md §2.2
//! "Suggestions in p dimensions"): three operator models against the real server on
//! `point-mass-velocity` start at 4-D offsets the cover suggests, players starting at once get
//! different ones, and the coverage carries the 4-D map and suggestions.

use playsafe_game::bot::{play, BotSettings};
use playsafe_game::live::MAP_SIDE;

use crate::common::{config, start};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn operator_models_fill_a_four_dimensional_init_from_the_suggested_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path(), "point-mass-velocity", 50.0);
    cfg.cert_out = None;
    let s = cfg.scenario.clone();
    let server = start(cfg).await;
    let url = server.bot_url();
    let bots: Vec<_> = (0..3)
        .map(|p| {
            let url = url.clone();
            tokio::spawn(async move {
                let settings = BotSettings {
                    name: format!("operator-model-{p}"),
                    episodes: 4,
                    seed: p,
                    until_covered: true,
                    ..BotSettings::default()
                };
                play(&url, &settings).await
            })
        })
        .collect();
    let mut reports = Vec::new();
    for b in bots {
        reports.push(b.await.unwrap().unwrap());
    }
    let files = server.stop().await;
    let episodes: Vec<_> = files
        .iter()
        .flat_map(|f| playsafe_dataset::read_file(f).unwrap().episodes)
        .collect();
    assert_eq!(episodes.len(), 12);
    // Every start is a 4-D offset inside Init; the first is Init's centre, and the cover's
    // suggestions spread the others: at least 6 distinct starts among 12.
    let starts: Vec<Vec<f64>> = episodes
        .iter()
        .map(|e| e.start.init_offset.clone().unwrap())
        .collect();
    assert!(starts.iter().all(|d| d.len() == 4 && s.init.contains(d)));
    assert!(starts.contains(&s.init.center()));
    let mut distinct = starts.clone();
    distinct.sort_by(|a, b| a.partial_cmp(b).unwrap());
    distinct.dedup();
    assert!(distinct.len() >= 6, "{starts:?}");
    // The last coverage a player saw: the 4-D map over (X, Y), shares in [0, 1], a part of
    // Init certified, and 4-D suggestions inside Init.
    let cov = reports
        .iter()
        .filter_map(|r| r.coverage.clone())
        .max_by_key(|c| c.episodes)
        .unwrap();
    assert_eq!(cov.dim, 4);
    assert!(cov.ellipses.is_empty());
    let map = cov.map.clone().unwrap();
    assert_eq!(map.axes, ["X".to_string(), "Y".to_string()]);
    assert_eq!(map.covered.len(), MAP_SIDE * MAP_SIDE);
    assert!(map.covered.iter().all(|v| (0.0..=1.0).contains(v)));
    assert!(cov.valid_episodes >= 1 && cov.fraction > 0.0, "{cov:?}");
    assert!(map.covered.iter().any(|v| *v > 0.0));
    // The map's mean is the covered share (each pixel's share is rounded down to 1e-3).
    let mean = map.covered.iter().sum::<f64>() / map.covered.len() as f64;
    assert!(
        mean <= cov.fraction + 1e-9 && cov.fraction - mean < 2e-3,
        "{mean} vs {}",
        cov.fraction
    );
    assert!(!cov.complete);
    assert!(!cov.gaps.is_empty());
    assert_eq!(cov.next.as_ref(), cov.gaps.first());
    assert!(cov.gaps.iter().all(|d| d.len() == 4 && s.init.contains(d)));
}
