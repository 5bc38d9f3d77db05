//! Certification beyond one machine (issue 10): `playsafe certify --shard I/N` writes partial
//! certificates, `playsafe merge` combines them and redoes the cover proof; sharded-then-merged
//! equals unsharded, bit for bit, and partials that do not belong together are refused.

use crate::common::{playsafe, playsafe_in, repo};

use std::path::PathBuf;
use std::time::Instant;

use playsafe_certify::{certify, CertifyOptions};
use playsafe_certify::{finalize, survey, Shard};
use playsafe_certify::{merge, read_partial, write_partial, PartialCertificate};
use playsafe_plants::Scenario;

fn scenario(name: &str) -> Scenario {
    Scenario::resolve(name, &repo().join("datasets")).unwrap()
}

/// The operator model's episodes on the wide Init, twice (two files): several trajectories
/// are chosen (the cover is incomplete with these), with exact ties between the copies, so
/// the merge has a real selection and tie-breaking to reproduce.
fn files() -> Vec<PathBuf> {
    vec![
        repo().join("datasets/rigid-object-wide/operator-model/operator-model.mcap"),
        repo().join("datasets/rigid-object-wide/operator-model/operator-model.mcap"),
    ]
}

fn names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("shard{i}.json")).collect()
}

#[test]
fn sharded_then_merged_equals_unsharded() {
    let s = scenario("rigid-object-wide");
    let opts = CertifyOptions::default();
    let whole = certify(&s, &files(), &opts).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for n in [1, 2, 3, 7, 40] {
        // Each shard's survey goes through its JSON file, as between machines.
        let partials: Vec<PartialCertificate> = (0..n)
            .rev() // the order of the partials does not matter
            .map(|i| {
                let part = survey(
                    &s,
                    &files(),
                    &opts,
                    Some(Shard { index: i, count: n }),
                    &|| {},
                )
                .unwrap();
                let path = dir.path().join(format!("{i}-of-{n}.json"));
                write_partial(&PartialCertificate::new(&s, &opts, part).unwrap(), &path).unwrap();
                read_partial(&path).unwrap()
            })
            .collect();
        let offered: usize = partials.iter().map(|p| p.survey.offered).sum();
        assert_eq!(offered, whole.offered, "{n} shards");
        let merged = merge(&s, &opts, &partials, &names(n)).unwrap();
        assert_eq!(merged, survey(&s, &files(), &opts, None, &|| {}).unwrap());
        let r = finalize(&s, &merged, &opts, Instant::now()).unwrap();
        assert_eq!(
            serde_json::to_string(&r.certificate).unwrap(),
            serde_json::to_string(&whole.certificate).unwrap(),
            "{n} shards"
        );
        assert_eq!(r.valid, whole.valid);
    }
    assert!(
        whole.certificate.trajectories.len() >= 3 && whole.valid == 16,
        "a real selection: {} used of {}",
        whole.certificate.trajectories.len(),
        whole.valid
    );
    // Ties go to the first file.
    assert!(whole
        .certificate
        .trajectories
        .iter()
        .all(|t| t.source.file == files()[0].display().to_string()));
}

#[test]
fn partials_that_do_not_belong_together_are_refused() {
    let s = scenario("rigid-object-wide");
    let opts = CertifyOptions::default();
    let part = |i, n| {
        let sv = survey(
            &s,
            &files(),
            &opts,
            Some(Shard { index: i, count: n }),
            &|| {},
        )
        .unwrap();
        PartialCertificate::new(&s, &opts, sv).unwrap()
    };
    let (a, b) = (part(0, 2), part(1, 2));
    let err = |ps: &[PartialCertificate]| {
        merge(&s, &opts, ps, &names(ps.len()))
            .unwrap_err()
            .to_string()
    };

    let e = err(std::slice::from_ref(&a));
    assert!(e.contains("missing shard(s) 1/2"), "{e}");
    let e = err(&[a.clone(), a.clone()]);
    assert!(e.contains("shard 0/2 is also in shard0.json"), "{e}");
    let e = err(&[a.clone(), part(1, 3)]);
    assert!(e.contains("shard 1/3 in a merge of 2 shards"), "{e}");
    let e = err(&[]);
    assert!(e.contains("no partial certificates"), "{e}");

    let mut other = b.clone();
    other.options = "alpha fixed".into();
    let e = err(&[a.clone(), other]);
    assert!(e.contains("made with options"), "{e}");

    let mut other = b.clone();
    other.scenario_sha256 = "0".repeat(64);
    let e = err(&[a.clone(), other]);
    assert!(e.contains("made for scenario"), "{e}");

    let mut other = b.clone();
    other.survey.files[0].sha256 = "f".repeat(64);
    let e = err(&[a.clone(), other]);
    assert!(e.contains("input files"), "{e}");

    // An episode that is not the shard's, or one given twice.
    let mut other = b.clone();
    let stolen = a.survey.tubes[0].clone();
    other.survey.tubes.push(stolen);
    let e = err(&[a.clone(), other]);
    assert!(e.contains("is not in shard 1/2"), "{e}");

    // A forged ellipse for a chosen tube: the re-derivation from the dataset catches it.
    let merged = merge(&s, &opts, &[a.clone(), b.clone()], &names(2)).unwrap();
    let whole = finalize(&s, &merged, &opts, Instant::now()).unwrap();
    let chosen = &whole.certificate.trajectories[0].source;
    let mut forged = [a.clone(), b.clone()];
    for p in forged.iter_mut() {
        for t in p.survey.tubes.iter_mut() {
            if t.source.file == chosen.file && t.source.episode == chosen.episode {
                t.ellipse.m[0][0] *= 0.5; // claims a larger ellipse
            }
        }
    }
    let merged = merge(&s, &opts, &forged, &names(2)).unwrap();
    let e = finalize(&s, &merged, &opts, Instant::now())
        .unwrap_err()
        .to_string();
    assert!(e.contains("differs from the surveyed one"), "{e}");

    // A partial survey cannot be finalised by itself.
    let e = finalize(&s, &a.survey, &opts, Instant::now())
        .unwrap_err()
        .to_string();
    assert!(e.contains("merge all 2 shards first"), "{e}");
}

#[test]
fn shard_and_merge_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().display().to_string();
    let files = [
        "datasets/rigid-object-wide/operator-model/operator-model.mcap",
        "datasets/rigid-object-wide/planner/rigid-object-wide.mcap",
    ];
    let run = |extra: &[&str]| {
        let mut args = vec!["certify", "--scenario", "rigid-object-wide"];
        args.extend_from_slice(&files);
        args.extend_from_slice(extra);
        playsafe(&args)
    };
    let whole_path = format!("{d}/whole.cert.json");
    let whole = run(&["--out", &whole_path]);
    let text = String::from_utf8_lossy(&whole.stdout);
    assert!(text.contains("episodes/s on"), "{text}");
    assert!(text.contains("peak memory"), "{text}");
    let mut partials = Vec::new();
    for i in 0..3 {
        let p = format!("{d}/part{i}.json");
        let o = run(&["--shard", &format!("{i}/3"), "--out", &p]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("shard {i}/3")));
        partials.push(p);
    }
    let merged_path = format!("{d}/merged.cert.json");
    let mut args = vec![
        "merge",
        "--scenario",
        "rigid-object-wide",
        "--out",
        &merged_path,
    ];
    args.extend(partials.iter().map(String::as_str));
    let merged = playsafe(&args);
    assert_eq!(merged.status.code(), whole.status.code());
    assert!(String::from_utf8_lossy(&merged.stdout).contains("merged 3 shards"));
    assert_eq!(
        std::fs::read(&merged_path).unwrap(),
        std::fs::read(&whole_path).unwrap(),
        "sharded-then-merged certificate differs from the unsharded one"
    );
    // And the checker accepts it.
    let o = playsafe(&["check", &merged_path, "--data-root", "."]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));

    // Bad shards are usage errors naming the problem.
    for bad in ["3/3", "1", "a/2", "0/0"] {
        let o = run(&["--shard", bad, "--out", &format!("{d}/x.json")]);
        assert_eq!(o.status.code(), Some(2), "{bad}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains("expected I/N"), "{bad}: {e}");
    }
    // A merge that misses a shard, or a file that is no partial certificate.
    let o = playsafe(&[
        "merge",
        "--scenario",
        "rigid-object-wide",
        &partials[0],
        &partials[1],
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing shard(s) 2/3"));
    let o = playsafe(&["merge", "--scenario", "rigid-object-wide", &whole_path]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("whole.cert.json"));
}

#[test]
fn a_dataset_changed_between_survey_and_merge_is_refused() {
    let s = scenario("rigid-object-wide");
    let opts = CertifyOptions::default();
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy.mcap");
    std::fs::copy(&files()[0], &copy).unwrap();
    let sv = survey(&s, std::slice::from_ref(&copy), &opts, None, &|| {}).unwrap();
    // Same episodes, different bytes: the SHA-256 of the file no longer matches.
    let mut bytes = std::fs::read(&copy).unwrap();
    bytes.extend_from_slice(b"trailing");
    std::fs::write(&copy, &bytes).unwrap();
    let e = finalize(&s, &sv, &opts, Instant::now())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("copy.mcap: the file changed since it was surveyed"),
        "{e}"
    );
    std::fs::remove_file(&copy).unwrap();
    let e = finalize(&s, &sv, &opts, Instant::now())
        .unwrap_err()
        .to_string();
    assert!(e.contains("copy.mcap"), "{e}");
}

#[test]
fn a_planner_sweep_is_recorded_and_certifies() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep.mcap");
    let out_s = out.display().to_string();
    let o = playsafe(&[
        "plan",
        "--scenario",
        "rigid-object-wide",
        "--sweep",
        "6",
        "--references",
        "2",
        "--seed",
        "3",
        // The old fixed arrival: one of these long, shrinking tubes covers Init alone (the
        // near-shortest ones cover 81 % with six).
        "--arrival",
        "12",
        "--out",
        &out_s,
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains("planned 4 of 4 references"), "{text}");
    assert!(text.contains("sweep: 6 of 6 start(s) valid"), "{text}");
    let ds = playsafe_dataset::read_file(&out).unwrap();
    assert_eq!(ds.episodes.len(), 6);
    for e in &ds.episodes {
        assert_eq!(e.start.source.to_string(), "planner");
        assert_eq!(e.start.source_name, "playsafe-planner/sweep-retarget");
    }
    let cert = dir.path().join("sweep.cert.json").display().to_string();
    // Certified where the data are: the certificate names them relative to that folder.
    let o = playsafe_in(
        dir.path(),
        &[
            "certify",
            "--scenario",
            "rigid-object-wide",
            &out_s,
            "--out",
            &cert,
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(String::from_utf8_lossy(&o.stdout).contains("6 episodes in"));
    // Usage errors.
    let o = playsafe(&[
        "plan",
        "--scenario",
        "rigid-object-wide",
        "--sweep",
        "0",
        "--out",
        &out_s,
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = playsafe(&[
        "plan",
        "--scenario",
        "rigid-object-wide",
        "--references",
        "3",
        "--out",
        &out_s,
    ]);
    assert_eq!(o.status.code(), Some(2), "--references needs --sweep");
}
