//! Benchmark of the game's recorder (issue 19): the cost of `Recordings::record` per episode on
//! a fresh file and on a file already at ~60 MB, against what the server paid before (the
//! episode's write plus a re-read and SHA-256 of the whole file).
//!
//! The episodes are the game's own: one rigid-object session of 400 steps, recorded once and
//! re-numbered. Each case prints the median, p99 and max over its measured episodes (the
//! numbers `BENCHMARKS.md` reports), then criterion measures the same calls (`iter_custom`,
//! short runs). Files go to a temporary folder under `target/tmp` (a real disk).
//!
//! ```sh
//! cargo bench -p playsafe-game --bench recording
//! ```
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use playsafe_certify::format::sha256_hex;
use playsafe_dataset::{Episode, FileMeta, SourceKind};
use playsafe_game::recorder::{RecorderConfig, Recordings, DEFAULT_QUEUE, DEFAULT_ROTATE_BYTES};
use playsafe_game::session::Session;
use playsafe_plants::Scenario;

/// Episodes measured per case.
const MEASURED: usize = 1000;
/// The pre-filled file's size, in MB (10⁶ bytes).
const PREFILL_MB: f64 = 60.0;
/// Rounds of the interleaved comparison (an episode to each recorder per round).
const INTERLEAVED: usize = 500;
/// Re-reads of the 60 MB file measured for the old approach.
const OLD_RUNS: usize = 20;

fn scenario() -> Scenario {
    Scenario::resolve(
        "rigid-object",
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets"),
    )
    .expect("the rigid-object scenario")
}

/// One played episode: 400 steps of a wavering command (the assist on), as a player gives.
fn played(s: &Scenario) -> Episode {
    let mut sess = Session::new(s, &[0.0, 0.0], true, 0.6);
    let mut ended = false;
    for k in 0..400 {
        let c = [0.3 * (k as f64 * 0.02).cos(), 0.2 * (k as f64 * 0.03).sin()];
        if sess.step(c).ending.is_some() {
            ended = true;
            break;
        }
    }
    sess.record(0, SourceKind::Human, "bench", !ended)
}

struct Episodes {
    base: Episode,
    next: u64,
}

impl Episodes {
    fn next(&mut self) -> Episode {
        let mut e = self.base.clone();
        e.start.episode = self.next;
        e.end.episode = self.next;
        self.next += 1;
        e
    }
}

fn config(dir: &Path, s: &Scenario, rotate_bytes: u64) -> RecorderConfig {
    RecorderConfig {
        dataset_dir: dir.join("datasets/rigid-object"),
        meta: FileMeta {
            scenario_name: s.name.clone(),
            scenario_toml: s.source_text.clone(),
            program: "playsafe play".into(),
            version: "bench".into(),
        },
        data_root: dir.to_path_buf(),
        rotate_bytes,
        queue: DEFAULT_QUEUE,
    }
}

/// Records `n` episodes, returning each one's time and the last file.
fn measure(rec: &mut Recordings, eps: &mut Episodes, n: usize) -> (Vec<Duration>, PathBuf) {
    let mut times = Vec::with_capacity(n);
    let mut path = PathBuf::new();
    for _ in 0..n {
        let e = eps.next();
        let t = Instant::now();
        let r = rec.record(SourceKind::Human, &e).expect("recorded");
        times.push(t.elapsed());
        path = r.path;
    }
    (times, path)
}

fn report(what: &str, mut times: Vec<Duration>) {
    times.sort_unstable();
    let q = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    println!(
        "{what:<44} n = {:>4}  median {:>9.3?}  p99 {:>9.3?}  max {:>9.3?}",
        times.len(),
        q(0.5),
        q(0.99),
        times[times.len() - 1]
    );
}

fn size_mb(path: &Path) -> f64 {
    std::fs::metadata(path).map_or(0.0, |m| m.len() as f64 / 1e6)
}

fn benches(c: &mut Criterion) {
    let s = scenario();
    let mut eps = Episodes {
        base: played(&s),
        next: 0,
    };
    let tmp = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).expect("temp dir");

    // Fresh: a new recorder, its first MEASURED episodes (the file grows from 0).
    let mut fresh = Recordings::new(config(&tmp.path().join("fresh"), &s, DEFAULT_ROTATE_BYTES));
    let (times, path) = measure(&mut fresh, &mut eps, MEASURED);
    println!(
        "episode: {} samples, {:.1} kB in the file; the first file grew 0 → {:.1} MB \
         (its first episode, creating the file: {:.3?})",
        eps.base.samples.len(),
        size_mb(&path) / MEASURED as f64 * 1e3,
        size_mb(&path),
        times[0]
    );
    report_run("new: record, fresh file", &times, size_mb(&path));

    // At 60 MB: pre-filled by the recorder itself (no rotation).
    let mut big = Recordings::new(config(&tmp.path().join("big"), &s, 1 << 30));
    let mut path = PathBuf::new();
    while size_mb(&path) < PREFILL_MB {
        path = measure(&mut big, &mut eps, 10).1;
    }

    // The old way at 60 MB: the same record, then the whole file read back and hashed.
    let at = size_mb(&path);
    let mut old = Vec::with_capacity(OLD_RUNS);
    for _ in 0..OLD_RUNS {
        let e = eps.next();
        let t = Instant::now();
        let r = big.record(SourceKind::Human, &e).expect("recorded");
        let bytes = std::fs::read(&r.path).expect("read back");
        let sha = sha256_hex(&bytes);
        old.push(t.elapsed());
        assert_eq!(sha, r.source.sha256, "the incremental hash is the file's");
    }
    report(
        &format!(
            "old: record + re-read + SHA-256, {at:.1} → {:.1} MB",
            size_mb(&path)
        ),
        old,
    );

    let mut g = c.benchmark_group("recording");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    // Criterion on the old way's extra work alone, at this size.
    g.bench_function("old/reread+sha256/60MB", |b| {
        b.iter(|| sha256_hex(&std::fs::read(&path).expect("read back")))
    });

    // The new way from 60 MB on: MEASURED more episodes.
    let at = size_mb(&path);
    let (times, path) = measure(&mut big, &mut eps, MEASURED);
    report_run(
        &format!("new: record, file from {at:.1} MB"),
        &times,
        size_mb(&path),
    );

    // Interleaved, so that the machine's load hits both alike: one episode to a small file
    // (rotated at 4 MiB), one to the big one, in turn.
    let mut small = Recordings::new(config(&tmp.path().join("small"), &s, 4 << 20));
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let at = size_mb(&path);
    for i in 0..INTERLEAVED {
        let (first, second) = if i % 2 == 0 {
            (&mut small, &mut big)
        } else {
            (&mut big, &mut small)
        };
        let t1 = measure(first, &mut eps, 1).0[0];
        let t2 = measure(second, &mut eps, 1).0[0];
        let (ts, tb) = if i % 2 == 0 { (t1, t2) } else { (t2, t1) };
        a.push(ts);
        b.push(tb);
    }
    report("interleaved: record, file 0-4 MiB (rotating)", a);
    report(&format!("interleaved: record, file from {at:.1} MB"), b);

    // The same through criterion (short runs; the files keep growing).
    let mut per_episode = |name: &str, rec: &mut Recordings, eps: &mut Episodes| {
        g.bench_function(name, |b| {
            b.iter_custom(|iters| measure(rec, eps, iters as usize).0.into_iter().sum())
        });
    };
    // Files of at most 4 MiB (rotation included) stand for "fresh" here.
    per_episode("record/0-4MB", &mut small, &mut eps);
    per_episode("record/150MB+", &mut big, &mut eps);
    g.finish();
    fresh.finish();
    small.finish();
    big.finish();
}

/// [`report`] for a whole run, and for its first and last 100 episodes (same conditions,
/// the file 10 % of the run apart in size).
fn report_run(what: &str, times: &[Duration], end_mb: f64) {
    report(&format!("{what} (→ {end_mb:.1} MB)"), times.to_vec());
    report("  its first 100 episodes", times[..100].to_vec());
    report(
        "  its last 100 episodes",
        times[times.len() - 100..].to_vec(),
    );
}

criterion_group!(recording, benches);
criterion_main!(recording);
