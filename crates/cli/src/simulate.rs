//! `playsafe simulate`: an open-loop run of the nonlinear plant from an input sequence, recorded
//! as a dataset episode (DESIGN.md §3, §6).

use std::path::Path;

use anyhow::{bail, Context, Result};
use nalgebra::DVector;
use playsafe_dataset::{Dims, Episode, EpisodeEnd, EpisodeStart, Outcome, Sample, SourceKind};
use playsafe_plants::sim::{substeps, try_rk4_step};
use playsafe_plants::{Scenario, TransformError};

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
/// `duration, v1 … vm` (held for `duration` seconds, a multiple of `h`).
pub fn read_inputs(path: &Path, m: usize, h: f64) -> Result<Vec<DVector<f64>>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .with_context(|| format!("{}: cannot open the input file", path.display()))?;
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
            headers.iter().collect::<Vec<_>>().join(", ")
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
                    "{}: line {line}, column `{}`: `{field}` is not a number",
                    path.display(),
                    &headers[col]
                )
            })?;
            if !v.is_finite() {
                bail!(
                    "{}: line {line}, column `{}`: {v} is not finite",
                    path.display(),
                    &headers[col]
                );
            }
            values.push(v);
        }
        let (count, input) = if with_duration {
            let d = values[0];
            let n = (d / h).round();
            if !(d > 0.0) || (n * h - d).abs() > 1e-9 * d.max(1.0) {
                bail!(
                    "{}: line {line}, column `duration`: {d} s is not a positive multiple of the step h = {h} s",
                    path.display()
                );
            }
            (n as usize, DVector::from_vec(values[1..].to_vec()))
        } else {
            (1, DVector::from_vec(values))
        };
        steps.extend(std::iter::repeat_n(input, count));
    }
    if steps.is_empty() {
        bail!("{}: no input rows", path.display());
    }
    Ok(steps)
}

/// The result of one simulated run.
pub struct Run {
    /// The recorded episode.
    pub episode: Episode,
    /// Why the run stopped early, if the plant left the transform's domain.
    pub failure: Option<TransformError>,
}

/// Simulates the scenario's plant from the Init offset `d` under `inputs` and records an
/// episode. Stops at the first sample in Goal (outcome `goal`), when the output enters an
/// Unsafe set at any RK4 substep (`unsafe`, recorded up to the next sample), at `T_max`
/// (`timeout`), or when the inputs run out (`aborted`).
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
) -> Result<Run> {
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
    let plant = scenario.plant.plant();
    let transform = scenario.transform();
    let (n, m) = (plant.state_dim(), plant.input_dim());
    let h = scenario.h;
    let sub = substeps(h, max_dt);
    let dt = h / sub as f64;
    let out = plant.output_coords();
    let y_of = |x: &DVector<f64>| [x[out[0]], x[out[1]]];
    let in_unsafe = |y: [f64; 2]| scenario.unsafe_sets.iter().any(|u| u.contains(y));

    let x0 = scenario.init.state(d);
    let mut state = DVector::zeros(n + transform.extension_dim());
    state.rows_mut(0, n).copy_from(&x0);
    state
        .rows_mut(n, transform.extension_dim())
        .copy_from(&scenario.init.extension);
    let split = |s: &DVector<f64>| {
        (
            s.rows(0, n).into_owned(),
            s.rows(n, s.len() - n).into_owned(),
        )
    };

    let mut samples: Vec<Sample> = Vec::new();
    let mut failure = None;
    let mut hit_unsafe = false;
    let outcome = loop {
        let k = samples.len();
        let (x, z) = split(&state);
        let q = match transform.core_state(&x, &z) {
            Ok(q) => q,
            Err(e) => {
                failure = Some(e);
                break Outcome::Aborted;
            }
        };
        let y = y_of(&x);
        samples.push(Sample {
            k: k as u64,
            t: k as f64 * h,
            x: x.as_slice().to_vec(),
            q: q.as_slice().to_vec(),
            y: y.to_vec(),
            u: None,
            omega: None,
        });
        if hit_unsafe || in_unsafe(y) {
            break Outcome::Unsafe;
        }
        if scenario.goal.contains(y) {
            break Outcome::Goal;
        }
        if k >= scenario.max_steps() {
            break Outcome::Timeout;
        }
        let Some(input) = inputs.get(k) else {
            break Outcome::Aborted;
        };
        if input.len() != m {
            bail!(
                "input row {} has {} values, the plant has {m} inputs",
                k + 1,
                input.len()
            );
        }
        // The inputs applied on [t_k, t_{k+1}), as recorded.
        let (u, omega) = match kind {
            InputKind::Plant => match transform.core_input(&x, &z, input) {
                Ok(w) => (input.clone(), w),
                Err(e) => {
                    failure = Some(e);
                    break Outcome::Aborted;
                }
            },
            InputKind::Core => match transform.plant_input(&x, &z, input) {
                Ok((u, _)) => (u, input.clone()),
                Err(e) => {
                    failure = Some(e);
                    break Outcome::Aborted;
                }
            },
        };
        let last = samples.last_mut().expect("pushed above");
        last.u = Some(u.as_slice().to_vec());
        last.omega = Some(omega.as_slice().to_vec());
        for _ in 0..sub {
            let next = try_rk4_step(
                |s: &DVector<f64>| {
                    let (x, z) = split(s);
                    let (u, zdot) = match kind {
                        InputKind::Plant => (input.clone(), DVector::zeros(0)),
                        InputKind::Core => transform.plant_input(&x, &z, input)?,
                    };
                    let mut d = DVector::zeros(s.len());
                    d.rows_mut(0, n).copy_from(&plant.dynamics(&x, &u));
                    d.rows_mut(n, zdot.len()).copy_from(&zdot);
                    Ok::<_, TransformError>(d)
                },
                &state,
                dt,
            );
            match next {
                Ok(s) => state = s,
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
            hit_unsafe |= in_unsafe(y_of(&split(&state).0));
        }
        if failure.is_some() {
            // The last sample's inputs were never completed: drop them, end there.
            let last = samples.last_mut().expect("pushed above");
            last.u = None;
            last.omega = None;
            break Outcome::Aborted;
        }
    };
    // An episode ends on a sample without inputs.
    if let Some(last) = samples.last_mut() {
        last.u = None;
        last.omega = None;
    }
    let steps = samples.len() as u64 - 1;
    let start = EpisodeStart {
        episode,
        scenario: scenario.name.clone(),
        source,
        source_name: source_name.to_string(),
        settings: serde_json::json!({
            "program": "playsafe simulate",
            "input_file": input_file,
            "input_kind": kind.as_str(),
            "input_rows": inputs.len(),
            "rk4_step": dt,
        }),
        h,
        dims: Dims {
            n,
            nq: transform.core_dim(),
            m,
        },
        x0: x0.as_slice().to_vec(),
        init_offset: Some(d.to_vec()),
    };
    Ok(Run {
        episode: Episode {
            start,
            samples,
            end: EpisodeEnd {
                episode,
                outcome,
                steps,
            },
        },
        failure,
    })
}
