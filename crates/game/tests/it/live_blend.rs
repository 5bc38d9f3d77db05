//! Live blending (`playsafe play --blend`, DESIGN.md §2.3): the shipped operator-model plays
//! of `rigid-object-wide` leave 1.5 % of Init uncovered on their own; certified live one by
//! one with blending, the blends fill it, the blends' dataset is written inside the dataset
//! root, and the live certificate citing plays and blends passes the independent checker.

use playsafe_certify::blend::{BlendOptions, BLEND_NAME};
use playsafe_certify::format::{sha256_hex, CertSource};
use playsafe_dataset::read_file;
use playsafe_game::live::{Live, LiveBlending};
use playsafe_plants::Scenario;

fn repo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn live_blends_fill_what_the_plays_leave_and_the_certificate_checks() {
    let name = "rigid-object-wide";
    let root = tempfile::tempdir().unwrap();
    let folder = root.path().join("datasets").join(name);
    std::fs::create_dir_all(folder.join("operator-model")).unwrap();
    std::fs::copy(
        repo().join("datasets").join(name).join("scenario.toml"),
        folder.join("scenario.toml"),
    )
    .unwrap();
    let plays = folder.join("operator-model/operator-model.mcap");
    std::fs::copy(
        repo()
            .join("datasets")
            .join(name)
            .join("operator-model/operator-model.mcap"),
        &plays,
    )
    .unwrap();
    let s = Scenario::load(&folder.join("scenario.toml")).unwrap();
    let sha256 = sha256_hex(&std::fs::read(&plays).unwrap());
    let cert = root.path().join("live.cert.json");
    let blends = folder.join("external/live-blends.mcap");
    let cited = format!("datasets/{name}/external/live-blends.mcap");
    let run = |blend: bool| {
        let mut live = Live::new(s.clone(), Some(cert.clone()));
        if blend {
            live = live.with_blending(LiveBlending {
                out: blends.clone(),
                cited: cited.clone(),
                options: BlendOptions {
                    budget: 24,
                    ..Default::default()
                },
            });
        }
        let mut last = None;
        for e in read_file(&plays).unwrap().episodes {
            let source = CertSource {
                file: format!("datasets/{name}/operator-model/operator-model.mcap"),
                sha256: sha256.clone(),
                episode: e.id(),
                kind: e.start.source.to_string(),
                name: e.start.source_name.clone(),
            };
            last = Some(live.add(1, &e, source).1);
        }
        last.unwrap()
    };
    let plain = run(false);
    assert!(!plain.complete && plain.blends == 0, "{plain:?}");
    let blended = run(true);
    assert!(blended.complete, "{blended:?}");
    assert!(blended.blends >= 1);
    assert!(plain.fraction < blended.fraction);
    let recorded = read_file(&blends).unwrap().episodes;
    assert!(recorded.len() >= blended.blends);
    // The scoreboard: the shares of the cover sum to 1, the blends' among them.
    let total: f64 = blended.shares.iter().map(|s| s.share).sum();
    assert!((total - 1.0).abs() < 1e-12, "{:?}", blended.shares);
    assert!(blended.shares.iter().any(|s| s.name == BLEND_NAME));
    assert!(plain.shares.iter().all(|s| s.name != BLEND_NAME));
    assert!(recorded.iter().all(|e| e.start.source_name == BLEND_NAME));
    // The live certificate cites the plays and the blends; the checker binds both.
    let text = std::fs::read_to_string(&cert).unwrap();
    let c: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(c["trajectories"]
        .as_array()
        .unwrap()
        .iter()
        .any(|t| t["source"]["file"] == cited.as_str()));
    let v = playsafe_check::check_str(
        &text,
        &playsafe_check::CheckOptions {
            data_root: Some(root.path().to_path_buf()),
            scenario: playsafe_check::ScenarioSource::File(folder.join("scenario.toml")),
        },
    );
    assert!(
        matches!(&v, playsafe_check::Verdict::Valid(b) if b.complete()),
        "{v:?}"
    );
}
