//! `playsafe simulate`: an open-loop run of the nonlinear plant from an input sequence, recorded
//! as a dataset episode (DESIGN.md §3, §6).

use std::path::Path;

use anyhow::{bail, Context, Result};
use nalgebra::DVector;
use playsafe_certify::record::{self, Provenance};
use playsafe_dataset::{Episode, SourceKind};
use playsafe_plants::rollout::{rollout, Drive, Rollout, StopAt};
use playsafe_plants::sim::substeps;
use playsafe_plants::Scenario;

use crate::display::{num, safe};

/// What the numbers in an input file are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum InputKind {
    /// Plant inputs `u` (rigid object: thrusts `F`; point mass: `w`), held for each row.
    Plant,
    /// Linear-core inputs `ω`, held for each row; the plant is driven through its exact
    /// transform (rigid object `F = R(θ) w`; quadrotor `u = Υ(q, ω)` with the dynamic
    /// extension), so the recorded `(q, ω)` is an exact nominal of the linear core.
    Core,
}

impl InputKind {
    fn as_str(self) -> &'static str {
        match self {
            InputKind::Plant => "plant",
            InputKind::Core => "core",
        }
    }
}

/// Reads an input CSV: a header row, then rows of `m` numbers (one step `h` each) or
/// `duration, v1 … vm` (held for `duration` seconds, a multiple of `h`). Only the first `keep`
/// steps are returned (a run stops at `T_max` anyway, so memory follows `min(stated, T_max)`,
/// not a stated `1e12` s); every row is still read and checked.
pub fn read_inputs(path: &Path, m: usize, h: f64, keep: usize) -> Result<Vec<DVector<f64>>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(
            playsafe_output::open_regular(path)
                .with_context(|| format!("{}: cannot open the input file", path.display()))?,
        );
    let headers = reader
        .headers()
        .with_context(|| format!("{}: cannot read the header row", path.display()))?
        .clone();
    let with_duration = match headers.len() {
        n if n == m => false,
        n if n == m + 1 && &headers[0] == "duration" => true,
        n => bail!(
            "{}: the header has {n} columns ({}); expected {m} input columns, or `duration` and {m} input columns",
            path.display(),
            safe(&headers.iter().collect::<Vec<_>>().join(", "))
        ),
    };
    let mut steps = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let line = row + 2;
        let record =
            record.with_context(|| format!("{}: line {line}: malformed CSV", path.display()))?;
        if record.len() != headers.len() {
            bail!(
                "{}: line {line}: {} columns, the header has {}",
                path.display(),
                record.len(),
                headers.len()
            );
        }
        let mut values = Vec::with_capacity(record.len());
        for (col, field) in record.iter().enumerate() {
            let v: f64 = field.parse().map_err(|_| {
                anyhow::anyhow!(
                    "{}: line {line}, column `{}`: `{}` is not a number",
                    path.display(),
                    safe(&headers[col]),
                    safe(field)
                )
            })?;
            if !v.is_finite() {
                bail!(
                    "{}: line {line}, column `{}`: {v} is not finite",
                    path.display(),
                    safe(&headers[col])
                );
            }
            values.push(v);
        }
        let (count, input) = if with_duration {
            let d = values[0];
            let n = (d / h).round();
            // n ≥ 1: a duration far below h (1e-300 s) is within the tolerance of 0 steps.
            if !(d > 0.0 && n >= 1.0) || (n * h - d).abs() > 1e-9 * d.max(1.0) {
                bail!(
                    "{}: line {line}, column `duration`: {} s is not a positive multiple of the step h = {} s",
                    path.display(),
                    num(d),
                    num(h)
                );
            }
            // `as` saturates: 1e300 s is usize::MAX steps, of which `keep` at most are kept.
            (n as usize, DVector::from_vec(values[1..].to_vec()))
        } else {
            (1, DVector::from_vec(values))
        };
        let room = keep.saturating_sub(steps.len());
        steps.extend(std::iter::repeat_n(input, count.min(room)));
    }
    if steps.is_empty() {
        bail!("{}: no input rows", path.display());
    }
    Ok(steps)
}

/// Simulates the scenario's plant from the Init offset `d` under `inputs` and records an
/// episode. Stops at the first sample in Goal (outcome `goal`), when the output enters an
/// Unsafe set at any RK4 substep (`unsafe`, recorded up to the next sample), at `T_max`
/// (`timeout`), or when the inputs run out (`aborted`). Returns the run with its episode.
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    scenario: &Scenario,
    episode: u64,
    d: &[f64],
    inputs: &[DVector<f64>],
    kind: InputKind,
    max_dt: f64,
    source: SourceKind,
    source_name: &str,
    input_file: &str,
) -> Result<(Rollout, Episode)> {
    if !scenario.init.contains(d) {
        bail!(
            "the initial offset {d:?} (coordinates {}) is outside Init",
            scenario.init.vary_names.join(", ")
        );
    }
    if kind == InputKind::Plant && scenario.transform().extension_dim() > 0 {
        bail!(
            "the {} has a dynamic extension: its linear-core state needs the thrust and its \
             derivatives, which a held plant input does not define; give core inputs ω with \
             --input-kind core",
            scenario.plant.plant().kind()
        );
    }
    let drive = match kind {
        InputKind::Plant => Drive::Plant(inputs),
        InputKind::Core => Drive::Core(inputs),
    };
    let run =
        rollout(scenario, d, drive, max_dt, StopAt::FirstGoalSample).map_err(anyhow::Error::msg)?;
    let settings = serde_json::json!({
        "program": "playsafe simulate",
        "input_file": input_file,
        "input_kind": kind.as_str(),
        "input_rows": inputs.len(),
        "rk4_step": scenario.h / substeps(scenario.h, max_dt) as f64,
    });
    let ep = record::episode(
        scenario,
        &run,
        episode,
        d,
        Provenance {
            source,
            name: source_name,
            settings,
        },
    );
    Ok((run, ep))
}
