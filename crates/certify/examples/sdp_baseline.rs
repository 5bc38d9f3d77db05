//! Exports the exact normalised tube SDPs that playsafe hands to Clarabel (DESIGN.md §2.1,
//! `playsafe_lmi::sdp_data`) and times their solution, for the side-by-side baseline against
//! CVXPY + Clarabel in `benches/cvxpy_baseline.sh`.
//!
//! ```text
//! cargo run --release -p playsafe-certify --example sdp_baseline -- OUT.json [REPEATS]
//! ```
//!
//! The problems are built as in `benches/certify.rs`: the rigid object's planner dataset,
//! episode 4, budgets at `α = 0.3`; and the planar quadrotor's planner dataset, episode 0, at
//! `α = 0.3` (or the first α of the default grid with budgets and a tube). For each, the reduced
//! one-axis data (when the axis reduction applies) and the full data. Timings: `REPEATS`
//! (default 200) runs after 10 warm-up runs, wall time by `std::time::Instant`, of
//! `solve_sdp` (assembly into Clarabel's CSC form and the solve) and of `solve_tube_with` (which
//! adds the normalisation, the recovery of `P`, `K` and the f64 verification).

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::DMatrix;
use playsafe_certify::format::CertSource;
use playsafe_certify::validate::{offset_map, validate};
use playsafe_dataset::read_file;
use playsafe_flat::{LinearCore, Zoh};
use playsafe_lmi::{
    sdp_data, solve_sdp, solve_tube_with, AlphaSearch, SdpData, SolveOptions, TubeProblem,
};
use playsafe_plants::Scenario;
use serde_json::{json, Value};

const WARMUP: usize = 10;

fn datasets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
}

/// A core with its offset map and the budgets of one validated episode at one α.
struct Problem {
    scenario: &'static str,
    episode: usize,
    core: LinearCore,
    pi: DMatrix<f64>,
    alpha: f64,
    rho_y: f64,
    rho_u: f64,
}

impl Problem {
    fn tube_problem(&self) -> TubeProblem<'_> {
        TubeProblem {
            a: &self.core.a,
            b: &self.core.b,
            c: &self.core.cy,
            pi: &self.pi,
            alpha: self.alpha,
            rho_y: self.rho_y,
            rho_u: self.rho_u,
        }
    }
}

/// Validates `episode` of the scenario's planner dataset and takes the budgets at the first of
/// `alphas` that has budgets and a tube.
fn problem(scenario: &'static str, episode: usize, alphas: &[f64]) -> Problem {
    let s = Scenario::resolve(scenario, &datasets()).expect("scenario");
    let core = LinearCore::for_plant(&s.plant);
    let pi = offset_map(&s).expect("offset map");
    let file = datasets()
        .join(scenario)
        .join("planner")
        .join(format!("{scenario}.mcap"));
    let ds = read_file(&file).expect("dataset");
    let source = CertSource {
        file: file.display().to_string(),
        sha256: String::new(),
        episode: episode as u64,
        kind: "planner".into(),
        name: String::new(),
    };
    let zoh = Zoh::new(&core, s.h);
    let cand = validate(&s, &core, &zoh, &ds.episodes[episode], source).expect("valid episode");
    for &alpha in alphas {
        let Some((rho_y, rho_u, _)) = cand.budgets(alpha) else {
            continue;
        };
        let p = Problem {
            scenario,
            episode,
            core: core.clone(),
            pi: pi.clone(),
            alpha,
            rho_y,
            rho_u,
        };
        if solve_tube_with(&p.tube_problem(), &SolveOptions::default()).is_ok() {
            return p;
        }
    }
    panic!("{scenario}#{episode}: no α among {alphas:?} has budgets and a tube");
}

/// The size `k (k + 1) / 2` of a `k × k` PSD triangle cone.
fn tri(k: usize) -> usize {
    k * (k + 1) / 2
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// Median and minimum of `REPEATS` wall times (seconds) of `f`, after `WARMUP` calls.
fn time<T>(repeats: usize, mut f: impl FnMut() -> T) -> Value {
    for _ in 0..WARMUP {
        std::hint::black_box(f());
    }
    let mut t: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            std::hint::black_box(f());
            start.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    json!({ "median_s": median(&t), "min_s": t[0], "runs": repeats })
}

fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

/// One problem variant: its data, Rust's optimum and the timings.
fn variant(p: &Problem, reduce_axes: bool, repeats: usize) -> Value {
    let options = SolveOptions { reduce_axes };
    let tp = p.tube_problem();
    let data: SdpData = sdp_data(&tp, &options).expect("SDP data");
    let opt = solve_sdp(&data).expect("SDP solved");
    let tube = solve_tube_with(&tp, &options).expect("tube");
    let mut clarabel_times = Vec::with_capacity(repeats);
    let sdp_timing = time(repeats, || {
        let o = solve_sdp(&data).expect("SDP solved");
        clarabel_times.push(o.solve_time);
        o
    });
    // The closure also ran for the warm-up calls; keep the timed ones.
    let mut clarabel_times = clarabel_times.split_off(WARMUP);
    clarabel_times.sort_by(f64::total_cmp);
    let mut tube_clarabel_times = Vec::with_capacity(repeats);
    let tube_timing = time(repeats, || {
        let t = solve_tube_with(&tp, &options).expect("tube");
        tube_clarabel_times.push(t.solve_time);
        t
    });
    let mut tube_clarabel_times = tube_clarabel_times.split_off(WARMUP);
    tube_clarabel_times.sort_by(f64::total_cmp);
    let (n, m, ny) = (data.a.nrows(), data.b.ncols(), data.c.nrows());
    let name = format!(
        "{}#{} α={} {}",
        p.scenario,
        p.episode,
        p.alpha,
        if data.reduced { "reduced" } else { "full" }
    );
    eprintln!(
        "{name}: n = {n}, τ̃ = {:.12e}, {} iterations, solve_sdp median {:.3} ms",
        opt.tau,
        opt.iterations,
        sdp_timing["median_s"].as_f64().unwrap_or(f64::NAN) * 1e3
    );
    json!({
        "name": name,
        "scenario": p.scenario,
        "episode": p.episode,
        "alpha_requested": p.alpha,
        "rho_y": p.rho_y,
        "rho_u": p.rho_u,
        "reduced": data.reduced,
        "n": n,
        "m": m,
        "ny": ny,
        "p": data.pi.ncols(),
        "psd_blocks": [n, ny, m + n, n],
        // Clarabel's `A` as `playsafe_lmi::solve_sdp` assembles it: the four PSD triangles and
        // `τ̃ ≥ 0` by the upper triangle of `Q̃`, `Ỹ` and `τ̃`.
        "clarabel_rows": 2 * tri(n) + tri(ny) + tri(m + n) + 1,
        "clarabel_cols": tri(n) + m * n + 1,
        "a": rows(&data.a),
        "b": rows(&data.b),
        "c": rows(&data.c),
        "pi": rows(&data.pi),
        "alpha": data.alpha,
        "delta": data.delta,
        "epsilon": data.epsilon,
        "budget_y": data.budget_y,
        "budget_u": data.budget_u,
        "tau": opt.tau,
        "iterations": opt.iterations,
        "tube_tau": tube.tau,
        "tube_iterations": tube.iterations,
        "timings": {
            "solve_sdp": sdp_timing,
            "solve_tube_with": tube_timing,
            "clarabel_solve_time": {
                "median_s": median(&clarabel_times),
                "min_s": clarabel_times[0],
                "runs": clarabel_times.len(),
            },
            "tube_clarabel_solve_time": {
                "median_s": median(&tube_clarabel_times),
                "min_s": tube_clarabel_times[0],
                "runs": tube_clarabel_times.len(),
            },
        },
    })
}

/// The locked version of the `clarabel` crate, read from the workspace's Cargo.lock.
fn clarabel_version() -> String {
    let lock = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../Cargo.lock");
    let text = std::fs::read_to_string(lock).unwrap_or_default();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if line.trim() == "name = \"clarabel\"" {
            if let Some(v) = lines
                .next()
                .and_then(|l| l.trim().strip_prefix("version = "))
            {
                return v.trim_matches('"').to_string();
            }
        }
    }
    "unknown".into()
}

/// `/proc/loadavg` (other processes' load distorts the timings; recorded, not corrected for).
fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

/// The machine's `nproc`, without the `OMP_NUM_THREADS`/`OMP_THREAD_LIMIT` that GNU `nproc`
/// honours (the baseline script pins them to 1 for the solvers).
fn nproc() -> usize {
    std::process::Command::new("nproc")
        .env_remove("OMP_NUM_THREADS")
        .env_remove("OMP_THREAD_LIMIT")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(0, |n| n.get()))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().expect("usage: sdp_baseline OUT.json [REPEATS]"));
    let repeats: usize = args.next().map_or(200, |r| r.parse().expect("REPEATS"));
    assert!(repeats >= 1, "REPEATS must be at least 1");
    let loadavg_before = loadavg();
    let mut alphas = vec![0.3];
    alphas.extend(AlphaSearch::default().grid);
    let problems = [
        problem("rigid-object", 4, &[0.3]),
        problem("quadrotor-2d", 0, &alphas),
    ];
    let mut variants = Vec::new();
    for p in &problems {
        let reduced = sdp_data(&p.tube_problem(), &SolveOptions::default())
            .expect("SDP data")
            .reduced;
        if reduced {
            variants.push(variant(p, true, repeats));
        }
        variants.push(variant(p, false, repeats));
    }
    let doc = json!({
        "loadavg_before": loadavg_before,
        "loadavg_after": loadavg(),
        "clarabel_crate": clarabel_version(),
        "nproc": nproc(),
        "repeats": repeats,
        "warmup": WARMUP,
        "blas": "OpenBLAS (system), single-threaded by playsafe-lmi",
        "problems": variants,
    });
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).expect("output folder");
    }
    std::fs::write(
        &out,
        serde_json::to_string_pretty(&doc).expect("JSON") + "\n",
    )
    .expect("write output");
    eprintln!("wrote {}", out.display());
}
