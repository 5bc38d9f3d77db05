//! The caps on every size and count an argument can state (issue 18, item 5), checked before
//! any memory is allocated for it. Each is generous for real use (tens to hundreds of times
//! the defaults) and bounds what one command may take: memory where results are kept until
//! the end, time where the work is a product of the stated counts. Each refusal is an exit-2
//! error naming the argument, the value, the limit and how to proceed; the `--help` text of
//! each argument states its limit.
//!
//! simulate's input CSV needs no cap: the run stops at `T_max`, so only the first
//! `T_max / h + 1` steps of the stated durations are kept ([`crate::simulate::read_inputs`]).

use anyhow::anyhow;

use crate::display::num;
use crate::Failure;

/// Initial states of one `playsafe validate --samples` / `playsafe report --validate` of a
/// continuous certificate, and runs in all (states × families × settings) of a sampled one:
/// every run's result is kept for the summary (a few hundred bytes each, so ≤ ~0.3 GB), and a
/// million runs take hours.
pub const MAX_RUNS: usize = 1_000_000;

/// Least RK4 sub-steps per step h of `playsafe validate --substeps`: validation checks every
/// fine step, and its guarantee is stated for a fine step of at most h/10 (README, DESIGN.md
/// §4.2's runs).
pub const MIN_SUBSTEPS: usize = 10;

/// Most RK4 sub-steps per step h of `playsafe validate --substeps` (a fine step of h/1000; RK4
/// at h/10 is already accurate to ~1e-10, and the time grows with the sub-steps × runs).
pub const MAX_SUBSTEPS: usize = 1_000;

/// Most RK4 sub-steps per step h of one simulated run (`--rk4-step` ≥ h / 10,000: 20 µs for
/// h = 0.02 s; the default 1 ms is h/20).
pub const MAX_RK4_SUBSTEPS: f64 = 10_000.0;

/// Most full plans of one `playsafe plan` (`--count N`, `--grid N` → N², `--references R` →
/// R²): every plan is kept in memory until the dataset is written (~1 MB each).
pub const MAX_PLANS: usize = 1_000;

/// Most starts of `playsafe plan --sweep N` (written batch by batch; the starts themselves are
/// kept, and every one is an episode of the output file).
pub const MAX_SWEEP: usize = 1_000_000;

/// Most new trajectories of `playsafe certify --until-covered --budget N`.
pub const MAX_BUDGET: usize = 1_000;

/// Most sample rows `playsafe import` reads from one CSV file.
pub const MAX_IMPORT_SAMPLES: usize = 1_000_000;

/// Most steps h one imported track may span (the nominal and its nonlinear run are kept in
/// memory; 2,000 s at h = 0.02 s).
pub const MAX_IMPORT_STEPS: f64 = 100_000.0;

/// Most simulated players of `playsafe bot --players` (each one a WebSocket session the
/// server steps in real time).
pub const MAX_PLAYERS: usize = 64;

/// Most players one game server admits at once (`playsafe play --max-players`).
pub const MAX_GAME_PLAYERS: usize = 10_000;

/// Most episodes per player of `playsafe bot --episodes`.
pub const MAX_EPISODES: usize = 100_000;

/// Largest `--speed` of `playsafe play` / `playsafe bot` (one step h every h / 1000 s).
pub const MAX_SPEED: f64 = 1_000.0;

/// Longest `--countdown` of `playsafe play`, seconds.
pub const MAX_COUNTDOWN: f64 = 3_600.0;

/// The exit-2 error for `arg value` beyond `limit`: `what` says what the value amounts to,
/// `how` how to proceed.
pub fn over(arg: &str, value: impl std::fmt::Display, what: &str, how: &str) -> Failure {
    Failure::Input(anyhow!("{arg} {value}: {what}; {how}"))
}

/// Checks a count argument against `1..=limit`.
pub fn count(arg: &str, value: usize, limit: usize, unit: &str, how: &str) -> Result<(), Failure> {
    if value == 0 {
        return Err(Failure::Input(anyhow!("{arg} 0: must be positive")));
    }
    if value > limit {
        return Err(over(
            arg,
            value,
            &format!("more than the limit of {limit} {unit}"),
            how,
        ));
    }
    Ok(())
}

/// Checks `--rk4-step` against `[h / MAX_RK4_SUBSTEPS, h]`.
pub fn rk4_step(step: f64, h: f64) -> Result<(), Failure> {
    let least = h / MAX_RK4_SUBSTEPS;
    if !(step > 0.0 && step <= h) {
        return Err(Failure::Input(anyhow!(
            "--rk4-step {}: must be positive and at most h = {} s",
            num(step),
            num(h)
        )));
    }
    if step < least {
        return Err(over(
            "--rk4-step",
            num(step),
            &format!(
                "below the limit h / {} = {} s (at most {} RK4 sub-steps per step h = {} s)",
                MAX_RK4_SUBSTEPS,
                num(least),
                MAX_RK4_SUBSTEPS,
                num(h)
            ),
            "give a step of at least that (the default is 1 ms)",
        ));
    }
    Ok(())
}

/// The dataset reader's limits (`playsafe_dataset::ReadLimits`: bytes per record or chunk,
/// per episode, per file held), from `PLAYSAFE_MAX_RECORD_BYTES`, `PLAYSAFE_MAX_EPISODE_BYTES`
/// and `PLAYSAFE_MAX_FILE_BYTES` when set (crates/dataset/FORMAT.md); a malformed value is an
/// exit-2 error naming the variable.
pub fn read_limits() -> Result<playsafe_dataset::ReadLimits, Failure> {
    playsafe_dataset::ReadLimits::from_env().map_err(|e| Failure::Input(e.into()))
}
