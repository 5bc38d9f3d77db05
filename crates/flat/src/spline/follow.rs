//! From a fitted [`FlatSpline`] to an exact nominal of the linear core that follows it, and
//! the fit's report (see the parent module's docs, "The nominal").

use nalgebra::{DMatrix, DVector};

use super::{FlatSpline, SplineError, SplineSettings, DEGREE};
use crate::core::LinearCore;
use crate::nominal::Nominal;
use crate::zoh::Zoh;

/// The linear core seen as one chain of integrators per output (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct CoreChains {
    /// `index[j][i]`: the position in `q` of the `i`-th derivative of output `j`,
    /// `i = 0..=ℓ_j`.
    pub index: Vec<Vec<usize>>,
    /// The core's state dimension `N`.
    pub state_dim: usize,
}

impl CoreChains {
    /// Reads the chains off `(A, B, c, C)`: row `j` of `C` selects `s_j`; a row of `A` with no
    /// input is a pure integrator (`q_i' = q_next`, `c_i = 0`); the row where `B` has column
    /// `j`'s input ends chain `j`. Every state must be in exactly one chain, and `ℓ_j ≤ 3` so
    /// that a quintic keeps the core input continuous.
    pub fn of(core: &LinearCore) -> Result<Self, SplineError> {
        let n = core.state_dim();
        let m = core.output_dim();
        if core.input_dim() != m {
            return Err(SplineError::Core(format!(
                "{} inputs for {m} outputs",
                core.input_dim()
            )));
        }
        let only_one = |row: Vec<f64>, what: &str| -> Result<usize, SplineError> {
            let nz: Vec<usize> = (0..row.len()).filter(|&i| row[i] != 0.0).collect();
            match nz.as_slice() {
                [i] if row[*i] == 1.0 => Ok(*i),
                _ => Err(SplineError::Core(format!(
                    "{what} is not a single 1 ({row:?})"
                ))),
            }
        };
        let mut used = vec![false; n];
        let mut index = Vec::with_capacity(m);
        for j in 0..m {
            let mut at = only_one(
                (0..n).map(|i| core.cy[(j, i)]).collect(),
                &format!("row {j} of C"),
            )?;
            let mut chain = Vec::new();
            loop {
                if used[at] {
                    return Err(SplineError::Core(format!(
                        "state {at} is in two chains or a loop"
                    )));
                }
                used[at] = true;
                chain.push(at);
                let inputs: Vec<usize> = (0..m).filter(|&c| core.b[(at, c)] != 0.0).collect();
                match inputs.as_slice() {
                    [] => {}
                    [c] if *c == j => break,
                    _ => {
                        let why = format!("row {at} of B drives inputs {inputs:?}, not {j} alone");
                        return Err(SplineError::Core(why));
                    }
                }
                if core.c[at] != 0.0 {
                    return Err(SplineError::Core(format!(
                        "state {at} has drift c = {} but is not the end of its chain",
                        core.c[at]
                    )));
                }
                at = only_one(
                    (0..n).map(|i| core.a[(at, i)]).collect(),
                    &format!("row {at} of A"),
                )?;
            }
            if chain.len() > DEGREE - 1 {
                return Err(SplineError::Core(format!(
                    "output {j} has {} derivatives in the core; a quintic spline supports at most {}",
                    chain.len(),
                    DEGREE - 1
                )));
            }
            index.push(chain);
        }
        if let Some(i) = used.iter().position(|u| !u) {
            return Err(SplineError::Core(format!(
                "state {i} is not a derivative of any output"
            )));
        }
        Ok(Self {
            index,
            state_dim: n,
        })
    }

    /// `ℓ_j`: the highest derivative of output `j` in `q`.
    pub fn order(&self, j: usize) -> usize {
        self.index[j].len() - 1
    }

    /// The core state along the spline, `q_s(t)` (`q_s[index[j][i]] = s_j^(i)(t)`).
    pub fn state(&self, spline: &FlatSpline, t: f64) -> DVector<f64> {
        let mut q = DVector::zeros(self.state_dim);
        for (j, chain) in self.index.iter().enumerate() {
            for (i, &at) in chain.iter().enumerate() {
                q[at] = spline.axes[j].eval(t, i);
            }
        }
        q
    }

    /// The exact average of `q_s` over `[a, b]`.
    fn average_state(&self, spline: &FlatSpline, a: f64, b: f64) -> DVector<f64> {
        let mut q = DVector::zeros(self.state_dim);
        for (j, chain) in self.index.iter().enumerate() {
            let s = &spline.axes[j];
            for (i, &at) in chain.iter().enumerate() {
                q[at] = if i == 0 {
                    s.integral(a, b)
                } else {
                    s.eval(b, i - 1) - s.eval(a, i - 1)
                } / (b - a);
            }
        }
        q
    }
}

/// The tracking feedback's poles (rad/s): `ℓ + 1` poles per chain spread evenly over
/// `[−fastest, −slowest]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Tracking {
    /// Slowest pole magnitude (default 4 rad/s).
    pub slowest: f64,
    /// Fastest pole magnitude (default 6 rad/s).
    pub fastest: f64,
}

impl Default for Tracking {
    fn default() -> Self {
        Self {
            slowest: 4.0,
            fastest: 6.0,
        }
    }
}

impl Tracking {
    pub(super) fn poles(&self, count: usize) -> Vec<f64> {
        if count == 1 {
            return vec![self.slowest];
        }
        (0..count)
            .map(|i| self.slowest + (self.fastest - self.slowest) * i as f64 / (count - 1) as f64)
            .collect()
    }
}

/// The tracking gain `K` (`m × N`): with `ω = ω̄ + K (q_s − q*)` the error `e = q_s − q*`
/// obeys `e' = (A − B K) e + B (ω_s − ω̄)`, and `A − B K` is block companion with each chain's
/// characteristic polynomial `Π (s + p_i)` over the poles of `tracking`.
pub fn tracking_gain(
    core: &LinearCore,
    chains: &CoreChains,
    tracking: &Tracking,
) -> Result<DMatrix<f64>, SplineError> {
    for (name, v) in [
        ("slowest pole", tracking.slowest),
        ("fastest pole", tracking.fastest),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(SplineError::Setting {
                name,
                value: v,
                reason: "must be a positive finite rate (rad/s)",
            });
        }
    }
    if !(tracking.fastest >= tracking.slowest) {
        return Err(SplineError::Setting {
            name: "fastest pole",
            value: tracking.fastest,
            reason: "must be at least the slowest pole",
        });
    }
    let (m, n) = (core.input_dim(), core.state_dim());
    let mut k = DMatrix::zeros(m, n);
    for (j, chain) in chains.index.iter().enumerate() {
        let last = *chain.last().expect("chains are not empty");
        let b = core.b[(last, j)];
        // Coefficients of Π (s + p_i), lowest order first; the leading 1 is dropped.
        let mut poly = vec![1.0];
        for p in tracking.poles(chain.len()) {
            let mut next = vec![0.0; poly.len() + 1];
            for (i, c) in poly.iter().enumerate() {
                next[i] += p * c;
                next[i + 1] += c;
            }
            poly = next;
        }
        for col in 0..n {
            k[(j, col)] = core.a[(last, col)] / b;
        }
        for (i, &at) in chain.iter().enumerate() {
            k[(j, at)] += poly[i] / b;
        }
    }
    Ok(k)
}

/// The nominal that follows `spline` from exactly `q0` on the grid `t_k = start + k h`,
/// `k = 0..=K`, `K = ⌊(end − start) / h⌋` (see the module docs). `q*_{k+1}` is computed by
/// [`Zoh::apply`], so the nominal is an exact ZOH trajectory of `core`.
pub fn follow(
    core: &LinearCore,
    spline: &FlatSpline,
    q0: &DVector<f64>,
    h: f64,
    tracking: &Tracking,
) -> Result<Nominal, SplineError> {
    if !(h.is_finite() && h > 0.0) {
        return Err(SplineError::Setting {
            name: "h",
            value: h,
            reason: "must be a positive finite step",
        });
    }
    if q0.len() != core.state_dim() {
        return Err(SplineError::StartDimension {
            got: q0.len(),
            expected: core.state_dim(),
        });
    }
    let chains = CoreChains::of(core)?;
    if spline.dim() != core.output_dim() {
        return Err(SplineError::Core(format!(
            "the spline has {} outputs, the core {}",
            spline.dim(),
            core.output_dim()
        )));
    }
    let gain = tracking_gain(core, &chains, tracking)?;
    let zoh = Zoh::new(core, h);
    let closed = &zoh.phi - &zoh.gamma_b * &gain;
    let radius = closed
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    if !(radius < 1.0) {
        return Err(SplineError::Unstable { h, radius });
    }
    let span = spline.end() - spline.start();
    let steps = (span / h + 1e-9).floor();
    if !(steps >= 1.0) {
        return Err(SplineError::TooShort { span, h });
    }
    let steps = steps as usize;
    let lasts: Vec<usize> = chains
        .index
        .iter()
        .map(|c| *c.last().expect("not empty"))
        .collect();
    let time = |k: usize| spline.start() + k as f64 * h;
    let mut q = Vec::with_capacity(steps + 1);
    let mut omega = Vec::with_capacity(steps);
    q.push(q0.clone());
    for k in 0..steps {
        let (a, b) = (time(k), time(k + 1));
        let avg = chains.average_state(spline, a, b);
        let drift = &core.a * &avg + &core.c;
        let feed = DVector::from_iterator(
            lasts.len(),
            lasts.iter().enumerate().map(|(j, &last)| {
                let s = &spline.axes[j];
                let top = chains.order(j);
                let avg_top = (s.eval(b, top) - s.eval(a, top)) / (b - a);
                (avg_top - drift[last]) / core.b[(last, j)]
            }),
        );
        let error = chains.state(spline, a) - &q[k];
        let w = feed + &gain * error;
        let next = zoh.apply(&q[k], &w);
        omega.push(w);
        q.push(next);
    }
    Nominal::new(core, h, q, omega).map_err(|e| SplineError::NotFiniteNominal(e.to_string()))
}

/// How close a fit and its nominal are to the data (all in output units, Euclidean norms).
#[derive(Clone, Debug, PartialEq)]
pub struct FitReport {
    /// Number of samples fitted.
    pub samples: usize,
    /// Steps `K` of the nominal.
    pub steps: usize,
    /// `max_i ‖s(t_i) − y_i‖`.
    pub max_residual: f64,
    /// `sqrt(mean_i ‖s(t_i) − y_i‖²)`.
    pub rms_residual: f64,
    /// `max_k ‖C q*_k − s(t_k)‖`: the nominal's deviation from the spline.
    pub max_nominal_vs_spline: f64,
    /// `max_k ‖C q*_k − y_i‖` with `t_i` the sample nearest in time to `t_k`.
    pub max_nominal_vs_data: f64,
}

/// Measures `spline` and `nominal` against the samples.
pub fn report(
    core: &LinearCore,
    spline: &FlatSpline,
    nominal: &Nominal,
    times: &[f64],
    outputs: &[DVector<f64>],
) -> FitReport {
    let (max_residual, rms_residual) = spline.residuals(times, outputs);
    let mut vs_spline: f64 = 0.0;
    let mut vs_data: f64 = 0.0;
    for (k, q) in nominal.q.iter().enumerate() {
        let t = spline.start() + nominal.time(k);
        let y = core.output(q);
        vs_spline = vs_spline.max((&y - spline.eval(t, 0)).norm());
        let after = times.partition_point(|&s| s < t);
        let nearest = match (after.checked_sub(1), times.get(after)) {
            (Some(i), Some(&next)) if t - times[i] <= next - t => i,
            (Some(i), None) => i,
            _ => after,
        };
        if let Some(d) = outputs.get(nearest) {
            vs_data = vs_data.max((&y - d).norm());
        }
    }
    FitReport {
        samples: times.len(),
        steps: nominal.steps(),
        max_residual,
        rms_residual,
        max_nominal_vs_spline: vs_spline,
        max_nominal_vs_data: vs_data,
    }
}

/// Settings of [`import`].
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ImportSettings {
    /// The spline fit.
    pub spline: SplineSettings,
    /// The tracking feedback.
    pub tracking: Tracking,
}

/// A fit of sampled outputs with the nominal that follows it.
#[derive(Clone, Debug, PartialEq)]
pub struct Imported {
    /// The smoothing splines.
    pub spline: FlatSpline,
    /// The exact nominal from `q0`; its `t = 0` is the first sample's time.
    pub nominal: Nominal,
    /// Fit and tracking errors.
    pub report: FitReport,
}

/// Fits `outputs` at `times` and builds the nominal of `core` that follows the fit from
/// exactly `q0` with step `h` ([`FlatSpline::fit`], [`follow`], [`report`]).
pub fn import(
    core: &LinearCore,
    times: &[f64],
    outputs: &[DVector<f64>],
    q0: &DVector<f64>,
    h: f64,
    settings: &ImportSettings,
) -> Result<Imported, SplineError> {
    let spline = FlatSpline::fit(times, outputs, &settings.spline)?;
    let nominal = follow(core, &spline, q0, h, &settings.tracking)?;
    let report = report(core, &spline, &nominal, times, outputs);
    Ok(Imported {
        spline,
        nominal,
        report,
    })
}
