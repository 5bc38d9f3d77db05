//! Smoothing splines of sampled flat outputs, and exact nominals of the linear core that follow
//! them (DESIGN.md §2; §7: "spline fitting of flat outputs").
//!
//! Given only samples `y_i` of the outputs at times `t_i` (a motion-capture log, another
//! planner's trajectory), [`FlatSpline::fit`] fits one smoothing spline `s_j(t)` per output
//! axis, and [`follow`] turns the fit into a nominal `(q*_k, ω*_k)` on the grid
//! `t_k = t_0 + k h` that is an **exact** zero-order-hold trajectory of the linear core
//! (`q*_{k+1} = Zoh::apply(q*_k, ω*_k)`, so its one-step defects are rounding only) and starts
//! **exactly** at a given `q*_0`. [`import`] does both and measures the result ([`FitReport`]).
//!
//! # The spline
//!
//! Per axis, a quintic spline (degree [`DEGREE`] = 5, `C⁴`) in the uniform B-spline basis on
//! knots `t_0 + iΔ` spanning the data (`Δ` = [`SplineSettings::knot_spacing`], shrunk so that a
//! whole number of intervals spans `[t_0, t_last]`), minimising
//!
//! ```text
//!     Σ_i w_i (s(t_i) − y_i)²  +  λ ∫_{t_0}^{t_last} s'''(t)² dt,
//! ```
//!
//! with trapezoid weights `w_i` (half the time to the neighbouring samples), so the data term
//! approximates `∫ (s − y)² dt` whatever the (possibly non-uniform) sampling. A third-derivative
//! penalty is the classic choice whose exact minimiser over all functions is a quintic
//! natural smoothing spline (degree `2r − 1`, `r` = [`PENALTY_ORDER`] = 3); we solve it on a
//! coarser knot grid than one knot per sample (a penalised B-spline with the exact integral
//! penalty, "O'Sullivan splines"). On densely sampled data it acts like a low-pass filter of gain
//! `1 / (1 + λ ω⁶)`: `λ` (in s⁶) sets the cutoff `ω_c = λ^(−1/6)` rad/s (gain 1/2). The
//! default `λ = 1e−6 s⁶` puts it at 10 rad/s (1.6 Hz): the content of planned or played
//! trajectories (mostly below 2 rad/s, gain above 0.9999) is kept, sample-to-sample noise is
//! removed, and the core input `s^(ℓ+1)` stays of moderate size on noisy data (its noise grows
//! like `ω_c^(ℓ+1)`). Sharp corners of the data (a planner's input jumps) are rounded over about
//! `1/ω_c`, and so are the ends, where the minimiser has natural end conditions
//! (`s''' = s'''' = 0`); for noise-free data a smaller `λ` (1e−9 … 0) fits closer. Quadratics
//! (the penalty's null space) are reproduced exactly for any `λ`, and polynomials of degree ≤ 5
//! (the spline space) exactly at `λ = 0`. The normal equations are banded (half
//! bandwidth 5) and solved by a banded Cholesky factorisation, so thousands of samples cost
//! milliseconds. Derivatives up to order 5 and integrals are evaluated analytically, from each
//! interval's polynomial; outside `[t_0, t_last]` the end polynomials are extended.
//!
//! Degree 5 suits every plant: the core input is `s^(ℓ+1)` with `ℓ + 1` derivatives per axis in
//! the core (rigid object and point mass `ℓ = 1`, quadrotor `ℓ = 3`), and `5 ≥ ℓ + 2` keeps it
//! continuous.
//!
//! # The nominal
//!
//! The linear core must be one chain per output ([`CoreChains`]): `q` holds `s_j, s_j', …,
//! s_j^(ℓ_j)` for every output `j`, the rows of `A` above the last of a chain are pure
//! integrators, and the last row of chain `j` is `s_j^(ℓ_j+1) = A_{r_j} q + c_{r_j} + b_j ω_j`
//! (quadrotor: `A_{r_j} = 0`, `c = 0`, `b = 1`; rigid object per axis
//! `v' = 1 − p + 0.1 v + w`). Along the spline, the core input that makes the core follow it
//! exactly is `ω_s(t) = (s^(ℓ+1)(t) − A_r q_s(t) − c_r) / b`, with `q_s(t)` the spline's core
//! state. The held input is
//!
//! ```text
//!     ω*_k = ω̄_k + K (q_s(t_k) − q*_k),     q*_{k+1} = Φ(h) q*_k + Γ(h)(B ω*_k + c),
//! ```
//!
//! where `ω̄_k` is the exact average of `ω_s` over `[t_k, t_{k+1}]` (for the chain,
//! `(s^(ℓ)(t_{k+1}) − s^(ℓ)(t_k)) / h`; the drift terms by exact integrals of the spline), and
//! `K` is a tracking feedback by pole placement: it cancels the drift row `A_r` and gives each
//! chain the characteristic polynomial `Π (s + p_i)` with the `ℓ + 1` poles `−p_i` spread evenly
//! over `[−fastest, −slowest]` ([`Tracking`], default −4 … −6 rad/s: the nominal recovers from a
//! start that differs from the spline's, e.g. Init's exact velocity, within about a second,
//! without the large inputs of faster poles). `K` is designed in continuous time and the
//! sampled loop `Φ − Γ B K` is checked to be stable at the scenario's `h`.

use nalgebra::DVector;

/// Degree of the fitted splines (quintic, `C⁴`).
pub const DEGREE: usize = 5;
/// Order `r` of the derivative whose square integral is penalised.
pub const PENALTY_ORDER: usize = 3;
/// The fewest samples a fit accepts (`DEGREE + 1`).
pub const MIN_SAMPLES: usize = DEGREE + 1;
/// Most knot intervals a fit accepts (bounds memory for absurd knot spacings).
pub const MAX_INTERVALS: usize = 1_000_000;

/// Number of B-splines active on one knot interval.
const NB: usize = DEGREE + 1;

/// Why samples could not be fitted or followed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SplineError {
    /// Too few samples for a spline of degree [`DEGREE`].
    #[error("{got} sample(s): a degree-5 spline needs at least {needed}")]
    TooFewSamples {
        /// Samples given.
        got: usize,
        /// Samples needed ([`MIN_SAMPLES`]).
        needed: usize,
    },
    /// The first sample has no output values.
    #[error("sample 0 has no output values")]
    NoOutputs,
    /// A sample has a different number of outputs than the first.
    #[error("sample {index}: {got} output value(s), sample 0 has {expected}")]
    Dimension {
        /// The sample.
        index: usize,
        /// Its number of values.
        got: usize,
        /// The first sample's.
        expected: usize,
    },
    /// A time or output value is NaN or infinite.
    #[error("sample {index}: {what} = {value} is not finite")]
    NotFinite {
        /// The sample.
        index: usize,
        /// `t` or `y[j]`.
        what: String,
        /// The value.
        value: f64,
    },
    /// Times do not increase strictly.
    #[error(
        "sample {index}: time t = {value} s is not after the previous sample's t = {previous} s \
         (times must increase strictly)"
    )]
    NotIncreasing {
        /// The sample.
        index: usize,
        /// Its time.
        value: f64,
        /// The previous sample's time.
        previous: f64,
    },
    /// A setting is out of range.
    #[error("{name} = {value}: {reason}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// The least-squares system is singular (λ = 0 and a knot interval without enough data).
    #[error(
        "the spline fit is singular near t = {t} s: too few samples for the knot grid; give a \
         positive smoothing or a coarser knot spacing"
    )]
    Singular {
        /// Where the factorisation broke down.
        t: f64,
    },
    /// The linear core is not one chain of integrators per output.
    #[error("the linear core is not one chain of integrators per output: {0}")]
    Core(String),
    /// The data span less than one step `h`.
    #[error("the samples span {span} s, less than one step h = {h} s")]
    TooShort {
        /// `t_last − t_0`.
        span: f64,
        /// The step.
        h: f64,
    },
    /// The start state has the wrong length.
    #[error("q0 has length {got}, the linear core needs {expected}")]
    StartDimension {
        /// Its length.
        got: usize,
        /// The core's `N`.
        expected: usize,
    },
    /// The nominal overflowed (inputs or states not finite).
    #[error("the nominal is not finite: {0}")]
    NotFiniteNominal(String),
    /// The sampled tracking loop is not stable.
    #[error(
        "the tracking feedback is not stable at h = {h} s (spectral radius {radius:.6}); use \
         slower poles"
    )]
    Unstable {
        /// The step.
        h: f64,
        /// Spectral radius of `Φ − Γ B K`.
        radius: f64,
    },
}

impl SplineError {
    /// The index of the offending sample, for errors about one sample.
    pub fn sample(&self) -> Option<usize> {
        match self {
            SplineError::Dimension { index, .. }
            | SplineError::NotFinite { index, .. }
            | SplineError::NotIncreasing { index, .. } => Some(*index),
            SplineError::NoOutputs => Some(0),
            _ => None,
        }
    }
}

/// Settings of a spline fit (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct SplineSettings {
    /// `λ ≥ 0` (s⁶), the weight of `∫ s'''² dt`; cutoff `λ^(−1/6)` rad/s. Default `1e−6`.
    pub smoothing: f64,
    /// Largest knot spacing `Δ` (s). Default 0.05 s.
    pub knot_spacing: f64,
}

impl Default for SplineSettings {
    fn default() -> Self {
        Self {
            smoothing: 1e-6,
            knot_spacing: 0.05,
        }
    }
}

/// The uniform B-spline basis matrix: on a knot interval with local coordinate `u ∈ [0, 1]`,
/// the `j`-th active B-spline is `Σ_m M[m][j] u^m`. From the cardinal B-spline
/// `N(x) = (1/p!) Σ_k (−1)^k C(p+1, k) (x − k)₊^p` at `x = u + p − j`.
fn basis_matrix() -> [[f64; NB]; NB] {
    let p = DEGREE as i64;
    let binom = |n: i64, k: i64| -> i64 { (0..k).fold(1, |acc, i| acc * (n - i) / (i + 1)) };
    let fact: i64 = (1..=p).product();
    let mut m = [[0.0; NB]; NB];
    for (mi, row) in m.iter_mut().enumerate() {
        for (j, entry) in row.iter_mut().enumerate() {
            let (mi, j) = (mi as i64, j as i64);
            let sum: i64 = (0..=p - j)
                .map(|k| {
                    let sign = if k % 2 == 0 { 1 } else { -1 };
                    sign * binom(p + 1, k) * (p - j - k).pow((p - mi) as u32)
                })
                .sum();
            *entry = (binom(p, mi) * sum) as f64 / fact as f64;
        }
    }
    m
}

/// `m (m−1) … (m−r+1)`.
fn falling(m: usize, r: usize) -> f64 {
    (0..r).map(|i| (m - i) as f64).product()
}

/// `G[j][k] = ∫₀¹ B_j^(r)(u) B_k^(r)(u) du` in the local coordinate (r = [`PENALTY_ORDER`]).
fn penalty_matrix(m: &[[f64; NB]; NB]) -> [[f64; NB]; NB] {
    let r = PENALTY_ORDER;
    let deriv = |j: usize| -> Vec<f64> { (r..NB).map(|e| m[e][j] * falling(e, r)).collect() };
    let d: Vec<Vec<f64>> = (0..NB).map(deriv).collect();
    let mut g = [[0.0; NB]; NB];
    for (row, dj) in g.iter_mut().zip(&d) {
        for (entry, dk) in row.iter_mut().zip(&d) {
            for (e, a) in dj.iter().enumerate() {
                for (f, b) in dk.iter().enumerate() {
                    *entry += a * b / (e + f + 1) as f64;
                }
            }
        }
    }
    g
}

/// One fitted axis: a quintic spline on uniform knots, stored as one polynomial per knot
/// interval in the local coordinate `u = (t − t_i) / Δ`.
#[derive(Clone, Debug, PartialEq)]
pub struct Spline {
    start: f64,
    spacing: f64,
    /// Monomial coefficients in `u` per interval.
    pieces: Vec<[f64; NB]>,
    /// `∫_{start}^{knot i} s dt`, one more than `pieces`.
    cumulative: Vec<f64>,
}

impl Spline {
    fn from_coefficients(start: f64, spacing: f64, intervals: usize, coef: &[f64]) -> Self {
        let m = basis_matrix();
        let pieces: Vec<[f64; NB]> = (0..intervals)
            .map(|i| {
                let mut piece = [0.0; NB];
                for (e, p) in piece.iter_mut().enumerate() {
                    *p = (0..NB).map(|j| m[e][j] * coef[i + j]).sum();
                }
                piece
            })
            .collect();
        let mut cumulative = Vec::with_capacity(intervals + 1);
        cumulative.push(0.0);
        for piece in &pieces {
            let area: f64 = piece
                .iter()
                .enumerate()
                .map(|(e, c)| c / (e + 1) as f64)
                .sum();
            let last = *cumulative.last().expect("pushed");
            cumulative.push(last + spacing * area);
        }
        Self {
            start,
            spacing,
            pieces,
            cumulative,
        }
    }

    /// First knot (the first sample's time).
    pub fn start(&self) -> f64 {
        self.start
    }

    /// Last knot (the last sample's time, up to rounding).
    pub fn end(&self) -> f64 {
        self.start + self.spacing * self.pieces.len() as f64
    }

    /// The knot spacing `Δ` used.
    pub fn knot_spacing(&self) -> f64 {
        self.spacing
    }

    /// Number of knot intervals.
    pub fn intervals(&self) -> usize {
        self.pieces.len()
    }

    /// The interval of `t` (clamped to the end intervals) and the local coordinate.
    fn locate(&self, t: f64) -> (usize, f64) {
        let x = (t - self.start) / self.spacing;
        let last = self.pieces.len() - 1;
        let i = if x <= 0.0 {
            0
        } else {
            (x.floor() as usize).min(last)
        };
        (i, x - i as f64)
    }

    /// The derivative of order `order` at `t` (`order = 0`: the value); 0 for orders above 5.
    pub fn eval(&self, t: f64, order: usize) -> f64 {
        if order > DEGREE {
            return 0.0;
        }
        let (i, u) = self.locate(t);
        let piece = &self.pieces[i];
        let mut acc = 0.0;
        for e in (order..NB).rev() {
            acc = acc * u + piece[e] * falling(e, order);
        }
        acc / self.spacing.powi(order as i32)
    }

    /// `∫_{start}^{t} s dt`.
    fn antiderivative(&self, t: f64) -> f64 {
        let (i, u) = self.locate(t);
        let piece = &self.pieces[i];
        let mut acc = 0.0;
        for e in (0..NB).rev() {
            acc = acc * u + piece[e] / (e + 1) as f64;
        }
        self.cumulative[i] + self.spacing * acc * u
    }

    /// `∫_a^b s(t) dt`, exact up to rounding.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        self.antiderivative(b) - self.antiderivative(a)
    }
}

/// Checks samples for a fit: at least [`MIN_SAMPLES`], all outputs of one length `m ≥ 1`, all
/// numbers finite, times strictly increasing. Returns `m`.
pub fn check_samples(times: &[f64], outputs: &[DVector<f64>]) -> Result<usize, SplineError> {
    if times.len() != outputs.len() {
        return Err(SplineError::Dimension {
            index: times.len().min(outputs.len()),
            got: 0,
            expected: outputs.first().map_or(0, |y| y.len()),
        });
    }
    let m = match outputs.first() {
        None => 0,
        Some(y) if y.is_empty() => return Err(SplineError::NoOutputs),
        Some(y) => y.len(),
    };
    for (index, (&t, y)) in times.iter().zip(outputs).enumerate() {
        if !t.is_finite() {
            return Err(SplineError::NotFinite {
                index,
                what: "t".into(),
                value: t,
            });
        }
        if y.len() != m {
            return Err(SplineError::Dimension {
                index,
                got: y.len(),
                expected: m,
            });
        }
        if let Some(j) = y.iter().position(|v| !v.is_finite()) {
            return Err(SplineError::NotFinite {
                index,
                what: format!("y[{j}]"),
                value: y[j],
            });
        }
        if index > 0 && !(t > times[index - 1]) {
            return Err(SplineError::NotIncreasing {
                index,
                value: t,
                previous: times[index - 1],
            });
        }
    }
    if times.len() < MIN_SAMPLES {
        return Err(SplineError::TooFewSamples {
            got: times.len(),
            needed: MIN_SAMPLES,
        });
    }
    Ok(m)
}

/// Smoothing splines of all output axes, on one knot grid.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatSpline {
    axes: Vec<Spline>,
    smoothing: f64,
}

impl FlatSpline {
    /// Fits one smoothing spline per output axis to `outputs[i]` at `times[i]` (see the module
    /// docs); the samples are checked by [`check_samples`] first.
    pub fn fit(
        times: &[f64],
        outputs: &[DVector<f64>],
        settings: &SplineSettings,
    ) -> Result<Self, SplineError> {
        let m = check_samples(times, outputs)?;
        let lambda = settings.smoothing;
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(SplineError::Setting {
                name: "smoothing",
                value: lambda,
                reason: "must be a finite number ≥ 0",
            });
        }
        let delta = settings.knot_spacing;
        if !(delta.is_finite() && delta > 0.0) {
            return Err(SplineError::Setting {
                name: "knot spacing",
                value: delta,
                reason: "must be a positive finite number of seconds",
            });
        }
        let n = times.len();
        let start = times[0];
        let span = times[n - 1] - start;
        let ratio = (span / delta - 1e-9).ceil();
        if !(ratio <= MAX_INTERVALS as f64) {
            return Err(SplineError::Setting {
                name: "knot spacing",
                value: delta,
                reason: "makes more than 1e6 knot intervals over the samples",
            });
        }
        let intervals = (ratio as usize).max(1);
        let spacing = span / intervals as f64;
        let ncoef = intervals + DEGREE;
        let bm = basis_matrix();

        // Normal equations, lower band: band[i][d] = N[i][i − d].
        let mut band = vec![[0.0; NB]; ncoef];
        let mut rhs = vec![vec![0.0; ncoef]; m];
        let locate = |t: f64| {
            let x = (t - start) / spacing;
            let i = if x <= 0.0 {
                0
            } else {
                (x.floor() as usize).min(intervals - 1)
            };
            (i, x - i as f64)
        };
        for idx in 0..n {
            let w = 0.5 * (times[(idx + 1).min(n - 1)] - times[idx.saturating_sub(1)]);
            let (iv, u) = locate(times[idx]);
            let mut b = [0.0; NB];
            for (j, bj) in b.iter_mut().enumerate() {
                let mut acc = 0.0;
                for e in (0..NB).rev() {
                    acc = acc * u + bm[e][j];
                }
                *bj = acc;
            }
            for j in 0..NB {
                for k in 0..=j {
                    band[iv + j][j - k] += w * b[j] * b[k];
                }
                for (axis, r) in rhs.iter_mut().enumerate() {
                    r[iv + j] += w * b[j] * outputs[idx][axis];
                }
            }
        }
        if lambda > 0.0 {
            let g = penalty_matrix(&bm);
            let scale = lambda / spacing.powi(2 * PENALTY_ORDER as i32 - 1);
            for iv in 0..intervals {
                for j in 0..NB {
                    for k in 0..=j {
                        band[iv + j][j - k] += scale * g[j][k];
                    }
                }
            }
        }
        let chol = band_cholesky(band).map_err(|i| SplineError::Singular {
            t: start + spacing * (i.saturating_sub(DEGREE / 2)).min(intervals) as f64,
        })?;
        let axes = rhs
            .into_iter()
            .map(|r| {
                let coef = band_solve(&chol, r);
                Spline::from_coefficients(start, spacing, intervals, &coef)
            })
            .collect();
        Ok(Self {
            axes,
            smoothing: lambda,
        })
    }

    /// The fitted axes.
    pub fn axes(&self) -> &[Spline] {
        &self.axes
    }

    /// Number of output axes.
    pub fn dim(&self) -> usize {
        self.axes.len()
    }

    /// The smoothing `λ` used.
    pub fn smoothing(&self) -> f64 {
        self.smoothing
    }

    /// The knot spacing used (s).
    pub fn knot_spacing(&self) -> f64 {
        self.axes[0].knot_spacing()
    }

    /// Time of the first sample.
    pub fn start(&self) -> f64 {
        self.axes[0].start()
    }

    /// Time of the last sample.
    pub fn end(&self) -> f64 {
        self.axes[0].end()
    }

    /// All axes' derivative of order `order` at `t`.
    pub fn eval(&self, t: f64, order: usize) -> DVector<f64> {
        DVector::from_iterator(self.dim(), self.axes.iter().map(|s| s.eval(t, order)))
    }

    /// Largest and RMS Euclidean distance `‖s(t_i) − y_i‖` over the samples.
    pub fn residuals(&self, times: &[f64], outputs: &[DVector<f64>]) -> (f64, f64) {
        let mut max: f64 = 0.0;
        let mut sum = 0.0;
        for (&t, y) in times.iter().zip(outputs) {
            let r = (self.eval(t, 0) - y).norm();
            max = max.max(r);
            sum += r * r;
        }
        (max, (sum / times.len().max(1) as f64).sqrt())
    }
}

/// In-place banded Cholesky `N = L Lᵀ` of a symmetric positive definite matrix stored as its
/// lower band (`band[i][d] = N[i][i − d]`, half bandwidth `NB − 1`). Fails with the row whose
/// pivot is not positive (relative to the largest diagonal entry).
fn band_cholesky(mut band: Vec<[f64; NB]>) -> Result<Vec<[f64; NB]>, usize> {
    let n = band.len();
    let scale = band.iter().map(|r| r[0]).fold(0.0, f64::max);
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(0);
    }
    for j in 0..n {
        let lo = j.saturating_sub(NB - 1);
        let mut s = band[j][0];
        for k in lo..j {
            s -= band[j][j - k] * band[j][j - k];
        }
        if !(s > 1e-13 * scale) {
            return Err(j);
        }
        let d = s.sqrt();
        band[j][0] = d;
        for i in j + 1..(j + NB).min(n) {
            let lo = i.saturating_sub(NB - 1);
            let mut v = band[i][i - j];
            for k in lo..j {
                v -= band[i][i - k] * band[j][j - k];
            }
            band[i][i - j] = v / d;
        }
    }
    Ok(band)
}

/// Solves `L Lᵀ x = b` with the factor of [`band_cholesky`].
fn band_solve(l: &[[f64; NB]], mut b: Vec<f64>) -> Vec<f64> {
    let n = l.len();
    for i in 0..n {
        let lo = i.saturating_sub(NB - 1);
        let mut v = b[i];
        for k in lo..i {
            v -= l[i][i - k] * b[k];
        }
        b[i] = v / l[i][0];
    }
    for i in (0..n).rev() {
        let mut v = b[i];
        for k in i + 1..(i + NB).min(n) {
            v -= l[k][k - i] * b[k];
        }
        b[i] = v / l[i][0];
    }
    b
}

mod follow;
pub use follow::{
    follow, import, report, tracking_gain, CoreChains, FitReport, ImportSettings, Imported,
    Tracking,
};

#[cfg(test)]
mod tests;
