//! Tests of the recorder on realistic episodes (the game's own session on the rigid object).

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use playsafe_certify::format::sha256_hex;
use playsafe_dataset::{read_file, read_file_with, Episode, FileMeta, ReadOptions, SourceKind};
use playsafe_plants::Scenario;

use super::*;
use crate::session::Session;

fn scenario() -> Scenario {
    Scenario::resolve(
        "rigid-object",
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets"),
    )
    .unwrap()
}

/// One played episode (≈ 400 steps toward the goal), simulated once per test binary.
fn played() -> &'static Episode {
    static EPISODE: OnceLock<Episode> = OnceLock::new();
    EPISODE.get_or_init(|| {
        let s = scenario();
        let mut sess = Session::new(&s, &[0.0, 0.0], true, 0.6);
        let mut ended = false;
        for k in 0..400 {
            let c = [0.3 * (k as f64 * 0.02).cos(), 0.2 * (k as f64 * 0.03).sin()];
            if sess.step(c).ending.is_some() {
                ended = true;
                break;
            }
        }
        let e = sess.record(0, SourceKind::Human, "tester", !ended);
        assert!(e.samples.len() > 100, "a realistic episode");
        e
    })
}

/// The played episode as episode `id` of source `kind`.
fn episode(id: u64, kind: SourceKind) -> Episode {
    let mut e = played().clone();
    e.start.episode = id;
    e.end.episode = id;
    e.start.source = kind;
    e
}

fn meta() -> FileMeta {
    let s = scenario();
    FileMeta {
        scenario_name: s.name.clone(),
        scenario_toml: s.source_text.clone(),
        program: "playsafe play".into(),
        version: "test".into(),
    }
}

/// A configuration recording into `<root>/datasets/rigid-object`, the dataset root `root`.
fn config(root: &Path, rotate_bytes: u64, queue: usize) -> RecorderConfig {
    RecorderConfig {
        dataset_dir: root.join("datasets/rigid-object"),
        meta: meta(),
        data_root: root.to_path_buf(),
        rotate_bytes,
        queue,
    }
}

fn ids(path: &Path, recover: bool) -> Vec<u64> {
    let opts = ReadOptions {
        recover,
        ..Default::default()
    };
    read_file_with(path, &opts)
        .unwrap_or_else(|e| panic!("{e}"))
        .episodes
        .iter()
        .map(Episode::id)
        .collect()
}

/// [`CertSource::file`] as the certificate should name `path` under `root`.
fn relative(path: &Path, root: &Path) -> String {
    path.canonicalize()
        .unwrap()
        .strip_prefix(root.canonicalize().unwrap())
        .unwrap()
        .display()
        .to_string()
}

/// After every episode the reported hash is the file's on disk at that moment, the file
/// reads (recover mode) with exactly the episodes so far, and the source record names it.
#[test]
fn the_hash_is_the_files_after_every_episode() {
    let root = tempfile::tempdir().unwrap();
    let mut rec = Recordings::new(config(root.path(), DEFAULT_ROTATE_BYTES, DEFAULT_QUEUE));
    assert!(
        !root.path().join("datasets").exists(),
        "nothing is created before the first episode"
    );
    let mut first: Option<PathBuf> = None;
    let mut hashes = Vec::new();
    for id in 0..24u64 {
        let r = rec
            .record(SourceKind::Human, &episode(id, SourceKind::Human))
            .unwrap();
        let path = first.get_or_insert_with(|| r.path.clone()).clone();
        assert_eq!(r.path, path, "one file per kind");
        assert_eq!(r.source.sha256, sha256_hex(&std::fs::read(&path).unwrap()));
        assert_eq!(ids(&path, true), (0..=id).collect::<Vec<_>>());
        assert_eq!(r.source.file, relative(&path, root.path()));
        assert_eq!(r.source.episode, id);
        assert_eq!(r.source.kind, "human");
        assert_eq!(r.source.name, "tester");
        hashes.push(r.source.sha256);
    }
    hashes.dedup();
    assert_eq!(hashes.len(), 24, "every episode changes the hash");
    let path = first.unwrap();
    let name = path.file_name().unwrap().to_str().unwrap().to_string();
    assert!(
        name.starts_with("play-") && name.ends_with(&format!("-{}-0.mcap", std::process::id())),
        "{name}"
    );
    assert_eq!(
        path.parent().unwrap(),
        root.path().join("datasets/rigid-object/human")
    );
    assert_eq!(rec.finish(), vec![path.clone()]);
    // Finished: a strict read, the footer written.
    assert_eq!(ids(&path, false), (0..24).collect::<Vec<_>>());
}

/// With a small rotation size each kind spreads over several files, in its own folder; every
/// file is finished, each episode is in the file its record names, once and in order.
#[test]
fn files_rotate_past_the_size_and_kinds_keep_their_folders() {
    let root = tempfile::tempdir().unwrap();
    // About three episodes per file.
    let one = {
        let mut probe = Recordings::new(config(&root.path().join("probe"), u64::MAX, 1));
        let r = probe
            .record(SourceKind::Human, &episode(0, SourceKind::Human))
            .unwrap();
        let with_one = std::fs::metadata(&r.path).unwrap().len();
        probe.finish();
        with_one
    };
    let mut rec = Recordings::new(config(root.path(), 3 * one, 1));
    let mut recorded: Vec<(SourceKind, Recorded)> = Vec::new();
    for id in 0..20u64 {
        let kind = if id % 3 == 0 {
            SourceKind::OperatorModel
        } else {
            SourceKind::Human
        };
        let r = rec.record(kind, &episode(id, kind)).unwrap();
        // The hash is the file's at this moment, rotated or not.
        assert_eq!(
            r.source.sha256,
            sha256_hex(&std::fs::read(&r.path).unwrap())
        );
        if let Some((_, prev)) = recorded.iter().rev().find(|(k, _)| *k == kind) {
            if prev.path != r.path {
                // Rotated: the full file was finished before the new one started.
                assert!(std::fs::metadata(&prev.path).unwrap().len() >= 3 * one);
                read_file(&prev.path).unwrap_or_else(|e| panic!("{e}"));
            }
        }
        recorded.push((kind, r));
    }
    let files = rec.finish();
    let mut created: Vec<PathBuf> = Vec::new();
    for (_, r) in &recorded {
        if !created.contains(&r.path) {
            created.push(r.path.clone());
        }
    }
    assert_eq!(files, created, "every file, in creation order");
    for kind in [SourceKind::Human, SourceKind::OperatorModel] {
        let folder = root
            .path()
            .join("datasets/rigid-object")
            .join(kind.to_string());
        let mine: Vec<&PathBuf> = files.iter().filter(|f| f.starts_with(&folder)).collect();
        assert!(mine.len() >= 2, "{kind}: several files: {mine:?}");
        let mut all = Vec::new();
        for f in &mine {
            let ds = read_file(f).unwrap_or_else(|e| panic!("{e}"));
            assert!(ds.episodes.iter().all(|e| e.start.source == kind));
            all.extend(ds.episodes.iter().map(Episode::id));
        }
        let expected: Vec<u64> = recorded
            .iter()
            .filter(|(k, _)| *k == kind)
            .map(|(_, r)| r.source.episode)
            .collect();
        assert_eq!(all, expected, "{kind}: every episode once, in order");
    }
    assert_eq!(
        files.len(),
        files
            .iter()
            .filter(|f| f.parent().unwrap().ends_with("human"))
            .count()
            + files
                .iter()
                .filter(|f| f.parent().unwrap().ends_with("operator-model"))
                .count()
    );
    for (_, r) in &recorded {
        assert!(ids(&r.path, false).contains(&r.source.episode));
        assert_eq!(r.source.file, relative(&r.path, root.path()));
    }
}

/// A file that already has the next name is skipped, never replaced.
#[test]
fn a_taken_name_is_not_clobbered() {
    let root = tempfile::tempdir().unwrap();
    let cfg = config(root.path(), DEFAULT_ROTATE_BYTES, 1);
    let folder = cfg.dataset_dir.join("human");
    std::fs::create_dir_all(&folder).unwrap();
    let pid = std::process::id();
    let taken = folder.join(format!("play-1700000000000-{pid}-0.mcap"));
    std::fs::write(&taken, b"someone else's recording").unwrap();
    let mut rec = Recordings::new(cfg);
    rec.clock = || 1_700_000_000_000;
    let r = rec
        .record(SourceKind::Human, &episode(5, SourceKind::Human))
        .unwrap();
    assert_eq!(
        r.path,
        folder.join(format!("play-1700000000000-{pid}-1.mcap"))
    );
    assert_eq!(std::fs::read(&taken).unwrap(), b"someone else's recording");
    assert_eq!(rec.finish(), vec![r.path.clone()]);
    assert_eq!(ids(&r.path, false), vec![5]);
}

/// Errors name the file or folder concerned; a refused episode leaves the file usable.
#[test]
fn errors_name_the_file() {
    let root = tempfile::tempdir().unwrap();
    // The recording folder is a regular file.
    let mut cfg = config(root.path(), DEFAULT_ROTATE_BYTES, 1);
    std::fs::create_dir_all(cfg.dataset_dir.parent().unwrap()).unwrap();
    std::fs::write(&cfg.dataset_dir, b"not a folder").unwrap();
    let mut rec = Recordings::new(cfg.clone());
    let e = rec
        .record(SourceKind::Human, &episode(0, SourceKind::Human))
        .unwrap_err();
    assert!(e.contains(&cfg.dataset_dir.display().to_string()), "{e}");
    assert!(rec.finish().is_empty());

    // An invalid episode (another scenario) is refused naming the file; the next one records.
    cfg.dataset_dir = root.path().join("ok");
    let mut rec = Recordings::new(cfg);
    let good = rec
        .record(SourceKind::Human, &episode(0, SourceKind::Human))
        .unwrap();
    let mut bad = episode(1, SourceKind::Human);
    bad.start.scenario = "point-mass".into();
    let e = rec.record(SourceKind::Human, &bad).unwrap_err();
    assert!(e.starts_with(&good.path.display().to_string()), "{e}");
    assert!(e.contains("scenario"), "{e}");
    // An episode labelled with another source kind is refused too.
    let e = rec
        .record(SourceKind::Human, &episode(1, SourceKind::OperatorModel))
        .unwrap_err();
    assert!(e.contains("labelled operator-model, not human"), "{e}");
    let next = rec
        .record(SourceKind::Human, &episode(1, SourceKind::Human))
        .unwrap();
    assert_eq!(next.path, good.path);
    assert_eq!(
        next.source.sha256,
        sha256_hex(&std::fs::read(&next.path).unwrap())
    );
    assert_eq!(ids(&next.path, true), vec![0, 1]);
    rec.finish();
}

/// 200 episodes from 8 concurrent tasks through a queue of 4: all written, finish returns the
/// files quickly and is idempotent, records after it are refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_async_recorder_takes_concurrent_episodes() {
    let root = tempfile::tempdir().unwrap();
    let recorder = Arc::new(Recorder::start(config(
        root.path(),
        DEFAULT_ROTATE_BYTES,
        4,
    )));
    let mut tasks = Vec::new();
    for t in 0..8u64 {
        let recorder = recorder.clone();
        tasks.push(tokio::spawn(async move {
            let mut out = Vec::new();
            for i in 0..25u64 {
                let id = t * 1000 + i;
                let kind = if t % 2 == 0 {
                    SourceKind::Human
                } else {
                    SourceKind::OperatorModel
                };
                let r = recorder.record(kind, episode(id, kind)).await.unwrap();
                assert!(recorder.queued() <= 4);
                out.push(r);
            }
            out
        }));
    }
    let mut recorded = Vec::new();
    for t in tasks {
        recorded.extend(t.await.unwrap());
    }
    assert_eq!(recorded.len(), 200);
    assert_eq!(recorder.queued(), 0);
    let start = Instant::now();
    let files = recorder.finish().await;
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(files.len(), 2, "{files:?}");
    let mut all: Vec<u64> = files.iter().flat_map(|f| ids(f, false)).collect();
    all.sort_unstable();
    let mut expected: Vec<u64> = recorded.iter().map(|r| r.source.episode).collect();
    expected.sort_unstable();
    assert_eq!(all, expected);
    assert_eq!(all.len(), 200);
    for r in &recorded {
        assert!(files.contains(&r.path));
    }
    let e = recorder
        .record(SourceKind::Human, episode(99_999, SourceKind::Human))
        .await
        .unwrap_err();
    assert_eq!(e, "the recorder has finished");
    assert_eq!(recorder.finish().await, files, "idempotent");
    assert_eq!(recorder.queued(), 0);
}

/// Every episode queued before finish is written, even while the queue is full.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn finish_writes_what_was_queued_before_it() {
    let root = tempfile::tempdir().unwrap();
    let recorder = Arc::new(Recorder::start(config(
        root.path(),
        DEFAULT_ROTATE_BYTES,
        1,
    )));
    let mut tasks = Vec::new();
    for id in 0..6u64 {
        let recorder = recorder.clone();
        tasks.push(tokio::spawn(async move {
            recorder
                .record(SourceKind::Human, episode(id, SourceKind::Human))
                .await
        }));
        // Let the task reach the queue before the next one (and before finish).
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let files = recorder.finish().await;
    for t in tasks {
        t.await.unwrap().unwrap();
    }
    assert_eq!(files.len(), 1);
    assert_eq!(ids(&files[0], false), (0..6).collect::<Vec<_>>());
}

/// Dropped without finish, the recorder still writes what was queued and finishes the files:
/// each `record` here is polled once (its episode queued) and then abandoned, and the
/// recorder is dropped at once, with episodes still in its queue.
#[test]
fn a_dropped_recorder_finishes_its_files() {
    use futures_util::FutureExt;
    let root = tempfile::tempdir().unwrap();
    let recorder = Recorder::start(config(root.path(), DEFAULT_ROTATE_BYTES, 8));
    for id in 0..6u64 {
        // Polled once: queued (there is room), then abandoned (usually before it is written;
        // the writer thread takes about a millisecond per episode).
        let _ = recorder
            .record(
                SourceKind::OperatorModel,
                episode(id, SourceKind::OperatorModel),
            )
            .now_or_never();
    }
    drop(recorder);
    let folder = root.path().join("datasets/rigid-object/operator-model");
    let files: Vec<PathBuf> = std::fs::read_dir(&folder)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    assert_eq!(
        ids(&files[0], false),
        (0..6).collect::<Vec<_>>(),
        "finished: reads strictly"
    );
}

/// Every file finished this run — rotated ones and the last — is reported with the SHA-256 of
/// its finished bytes, which is what a certificate citing it must state (DESIGN.md §4.1).
#[test]
fn finished_files_are_reported_with_their_final_hashes() {
    let root = tempfile::tempdir().unwrap();
    let mut rec = Recordings::new(config(root.path(), 150_000, 4));
    let mut last = None;
    for id in 0..8u64 {
        last = Some(
            rec.record(SourceKind::Human, &episode(id, SourceKind::Human))
                .unwrap(),
        );
    }
    let last = last.unwrap();
    let (files, finished) = rec.finish_bound();
    assert!(files.len() >= 2, "rotated: {files:?}");
    assert_eq!(
        finished.iter().map(|f| f.path.clone()).collect::<Vec<_>>(),
        files
    );
    for f in &finished {
        let bytes = std::fs::read(&f.path).unwrap();
        assert_eq!(f.sha256, sha256_hex(&bytes), "{}", f.path.display());
        assert_eq!(f.file, relative(&f.path, root.path()));
        read_file(&f.path).unwrap();
    }
    // The footer changed the last file's hash from the one its last episode was reported with.
    let final_last = finished.iter().find(|f| f.path == last.path).unwrap();
    assert_ne!(final_last.sha256, last.source.sha256);
}
