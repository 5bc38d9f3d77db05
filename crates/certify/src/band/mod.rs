//! A flat plant's nonlinear input band over the tube (DESIGN.md §2 conditions 3–4, §2.1
//! "Quadrotor", §3, Errata 5; issues 6, 21).
//!
//! On the flat linear core the tube is an ellipsoid `‖e‖_P ≤ r_k` around the nominal `q̄_k(s)`,
//! and the core input is `ω = ω*_k + K e`. A flat plant's input `u = Υ(q, ω)` is nonlinear, so
//! its bound is stated as a *band*: a few smooth components `f_c(q, ω)`, each kept in an
//! interval `[l_c, h_c]` — the quadrotor's thrust and `u2` (`quadrotor`), the car's speed,
//! acceleration and `tan δ` (`car`). A band whose regularity component has a positive floor
//! (the thrust, the speed) also keeps the flat maps smooth along the whole tube (the paper's
//! (C1)).
//!
//! A plant is one [`FlatBand`] implementor: its components written once over [`Num`]; the rest
//! is generic:
//!
//! 1. **In the SDP's input budget** ([`FlatBand::omega_budget`]): at the step's two ends, each
//!    component's slack in its band divided by `‖∂f_c/∂ω‖`, halved, bounds the `‖K e‖` the SDP
//!    may use (`ρ_u`). The quadrotor's `u1` and the car's speed do not depend on `ω`; they
//!    bind only through the tube box below.
//! 2. **Over the tube box** ([`tube_inputs`]): with per-coordinate gains `|e_i| ≤ r σ_q,i`
//!    ([`coordinate_gains`]) and `|(K e)_j| ≤ r σ_u`, each component is enclosed over each
//!    step's box ([`enclose`]) by the intersection of the naive interval evaluation and the
//!    mean-value form composed through the feedback `ω = ω*_k + K e` (interval gradients by
//!    forward-mode differentiation, [`Dual`]); the largest initial radius `r_0 ≤ 1` for which
//!    every step stays inside the (slightly shrunk) bands is found by bisection
//!    ([`largest_r0`]). The certificate then claims that `r_0`.
//!
//! A plant may add its own form ([`FlatBand::polar`]), intersected in too: the car's polar
//! form of `a` and `tan δ` (module `car`), which sees that the feedback moves `ω` in a disk
//! and that `a` depends only on the direction of the velocity.
//!
//! Where these still leave a band, the **conditioned slices** (module `slices`,
//! [`enclose_sliced`]): the ellipsoid cut along one coordinate `e_i` into [`SLICES`] parts, on
//! each of which every other coordinate and `K e` lie within their conditional spread around
//! `β t` — the correlation that the box `|e_i| ≤ r σ_q,i` forgets. Each coordinate is tried
//! (the one that worked at the previous step first) and the enclosures intersected until the
//! band holds.
//!
//! On the shipped tubes the box's mean-value form is the looser of the two at the steps that
//! bind (it bounds `K e` coordinate by coordinate and its gradients are evaluated over a box
//! that is not small); the slices are what grows each shipped quadrotor episode's covered
//! radius 1.6–1.7× (32 slices; 128 add another 3 %). The intersection never loses.
//!
//! [`Band`] is the one dispatch point from an [`InputRule`] to its implementor.
//!
//! These f64 intervals are the synthesis side's own (not rigorous, with safety factors); the
//! independent checker re-verifies the same conditions with outward rounding.

mod car;
mod interval;
mod quadrotor;
mod slices;

/// Fixtures shared by the band modules' tests.
#[cfg(test)]
pub(crate) mod fixtures {
    use playsafe_plants::Quadrotor2d;

    /// The shipped quadrotor's parameters (DESIGN.md §3).
    pub fn quad() -> Quadrotor2d {
        Quadrotor2d {
            mass: 1.0,
            gravity: 9.81,
            drag: 0.1,
            wind: [2.0, 0.0],
        }
    }

    /// A deterministic generator of numbers in `[−1, 1)` (an LCG seeded by `seed`).
    pub fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }
}

pub use car::CarBand;
pub use interval::{Dual, Iv, Num};
pub use quadrotor::QuadrotorBand;
pub use slices::{enclose_sliced, Conditioning, SLICES};

use nalgebra::{DMatrix, DVector};
use playsafe_flat::{LinearCore, Nominal, Zoh};
use playsafe_plants::InputRule;

/// Relative shrink of each input band (of its width) kept as room for the checker's wider,
/// outward-rounded enclosures.
pub const BAND_SAFETY: f64 = 1e-3;

/// Relative growth of the synthesis side's tube boxes, for the same reason.
pub const BOX_SAFETY: f64 = 1e-2;

/// One component `f_c(q, ω)` of a band and the interval it must stay in.
#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    /// Its name in errors, e.g. `"thrust u1"`.
    pub name: &'static str,
    /// Its unit in errors (`""` for none).
    pub unit: &'static str,
    /// `[l_c, h_c]`.
    pub band: Iv,
    /// The band as errors state it, in the scenario's terms, e.g. `"[1.962, 19.62] N"`.
    pub stated: String,
}

impl Component {
    /// The band shrunk by [`BAND_SAFETY`] of its width on both sides.
    fn shrunk(&self) -> Iv {
        let pad = BAND_SAFETY * self.band.width();
        Iv::new(self.band.lo + pad, self.band.hi - pad)
    }
}

/// A flat plant's input band. `V = N + m`, the variables of the forward-mode differentiation:
/// `q` (`N` of them) then `ω`.
pub trait FlatBand<const V: usize> {
    /// `N`, the core dimension.
    const N: usize;
    /// What the flat maps' singularity is called in errors, e.g. `"zero thrust"`.
    const SINGULAR: &'static str;

    /// The components, in the order [`FlatBand::eval`] returns them.
    fn components(&self) -> &[Component];

    /// The components at `(q, ω)` (`q` of length `N`, `ω` of length `V − N`), or `None` where
    /// they are not smooth throughout (the flat maps are singular there).
    fn eval<T: Num>(&self, q: &[T], w: &[T]) -> Option<Vec<T>>;

    /// The ω-budget of one step (DESIGN.md §2.1's `ρ_u` for a flat band): the smaller over the
    /// step's two ends `(q*_k, ω*_k)`, `(q*_{k+1}, ω*_k)` and over the components of
    /// `½ · slack_c / ‖∂f_c/∂ω‖` (components that do not depend on `ω` do not bound it); an
    /// error naming the component if the nominal itself leaves its band there.
    fn omega_budget(&self, ends: [&DVector<f64>; 2], omega: &DVector<f64>) -> Result<f64, String> {
        let mut budget = f64::INFINITY;
        for q in ends {
            let qd: Vec<Dual<V>> = (0..Self::N).map(|i| Dual::var(Iv::pt(q[i]), i)).collect();
            let wd: Vec<Dual<V>> = (Self::N..V)
                .map(|j| Dual::var(Iv::pt(omega[j - Self::N]), j))
                .collect();
            let f = self
                .eval(&qd, &wd)
                .ok_or_else(|| format!("the nominal reaches {}", Self::SINGULAR))?;
            for (c, f) in self.components().iter().zip(f) {
                let v = f.v.mid();
                let slack = (v - c.band.lo).min(c.band.hi - v);
                if !(slack > 0.0) {
                    return Err(format!(
                        "{} = {v:.4}{} outside {}",
                        c.name,
                        unit(c.unit),
                        c.stated
                    ));
                }
                let gain = f.g[Self::N..]
                    .iter()
                    .map(|g| g.mid().powi(2))
                    .sum::<f64>()
                    .sqrt();
                if gain > 0.0 {
                    budget = budget.min(0.5 * slack / gain);
                }
            }
        }
        Ok(budget)
    }

    /// A plant's own further enclosure of each component over the tube box — `q` in the grown
    /// box `b`, `ω = w + d` with `‖d‖₂ ≤ g` (the disk that the `σ_u` Schur test proves, not
    /// the box `w ± g`) — which [`enclose`] intersects with the naive and centred ones; `None`
    /// for a component without one. By default there is none.
    fn polar(&self, b: &[Iv], w: &[f64], g: f64) -> Vec<Option<Iv>> {
        let _ = (b, w, g);
        vec![None; self.components().len()]
    }
}

fn unit(u: &str) -> String {
    if u.is_empty() {
        String::new()
    } else {
        format!(" {u}")
    }
}

/// Per-coordinate gains `σ_q,i ≥ sqrt((P⁻¹)_ii)`, the largest `|e_i|` on `{eᵀ P e ≤ 1}`,
/// claimed with the same inflation as `σ_y`, `σ_u` ([`playsafe_lmi::claimed_gain`]).
pub fn coordinate_gains(p: &DMatrix<f64>) -> Result<Vec<f64>, String> {
    let inv = p
        .clone()
        .cholesky()
        .ok_or("P is not positive definite")?
        .inverse();
    Ok((0..p.nrows())
        .map(|i| playsafe_lmi::claimed_gain(inv[(i, i)].max(0.0).sqrt()))
        .collect())
}

/// The tube data [`tube_inputs`] needs.
#[derive(Clone, Copy, Debug)]
pub struct TubeBounds<'a> {
    /// The decay rate `α`.
    pub alpha: f64,
    /// The feedback gain `K` (`m × N`, `ω = ω*_k + K e`), through which the centred form
    /// couples the core input to the state error.
    pub k: &'a DMatrix<f64>,
    /// Per-coordinate gains `σ_q`.
    pub sigma_q: &'a [f64],
    /// The input gain `σ_u` (`‖K e‖ ≤ r σ_u`).
    pub sigma_u: f64,
    /// The goal step `k_g`: steps `0..k_g` are checked.
    pub goal_step: usize,
    /// The tube ellipsoid conditioned on each coordinate ([`Conditioning::all`]), for the
    /// sliced enclosure where the box one leaves a band; empty: the box only.
    pub conditioning: &'a [Conditioning],
}

/// The enclosures of one component over a tube box ([`enclose`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Enclosure {
    /// The naive interval evaluation over the grown box `(B, W)`.
    pub naive: Iv,
    /// The mean-value form composed through the feedback `ω = ω*_k + K e`.
    pub centred: Iv,
    /// The plant's own form ([`FlatBand::polar`]), if it has one for this component.
    pub polar: Option<Iv>,
}

impl Enclosure {
    /// `naive ∩ centred` (`∩ polar`), what the band is checked with.
    pub fn tight(&self) -> Iv {
        let t = self.naive.meet(self.centred);
        self.polar.map_or(t, |p| t.meet(p))
    }
}

/// The enclosures of each component over one tube box (DESIGN.md §2.1 "Quadrotor"): `q = q̄ + e`
/// with `q̄` in the nominal's swept box `qb` and `|e_i| ≤ e[i]`, `ω = w + K e` with
/// `|(K e)_j| ≤ g`. `None` where the grown box reaches the flat maps' singularity.
///
/// * naive: `f(B, W)` with `B = qb ± e`, `W = w ± g`;
/// * centred: with `c = (mid(qb), w)` and the interval gradients `Gq`, `Gω` over `(B, W)` (one
///   forward-mode evaluation, which also gives the naive enclosure),
///   `f(c) + Σ_i Gq_i · (qb_i − c_i) + Σ_i (Gq_i + (Kᵀ Gω)_i) · [−e_i, e_i]` — the mean value
///   theorem on the segment from `c` to `(q̄ + e, w + K e)`, which stays in the convex box
///   `(B, W)`. Its excess over the true range is second order in the box size, the naive
///   one's first order; and it sees that the feedback moves `ω` together with `e`;
/// * polar: the plant's own form over `(B, w ⊕ disk of radius g)`, if any
///   ([`FlatBand::polar`]: the car's `a` and `tan δ`).
pub fn enclose<const V: usize, B: FlatBand<V>>(
    band: &B,
    qb: &[Iv],
    e: &[f64],
    w: &[f64],
    g: f64,
    k: &DMatrix<f64>,
) -> Option<Vec<Enclosure>> {
    let (n, m) = (B::N, V - B::N);
    debug_assert!(qb.len() == n && e.len() == n && w.len() == m);
    debug_assert!(k.nrows() == m && k.ncols() == n);
    let qd: Vec<Dual<V>> = (0..n)
        .map(|i| Dual::var(Iv::new(qb[i].lo - e[i], qb[i].hi + e[i]), i))
        .collect();
    let wd: Vec<Dual<V>> = (0..m)
        .map(|j| Dual::var(Iv::around(w[j], g), n + j))
        .collect();
    let f = band.eval(&qd, &wd)?;
    let c: Vec<Iv> = qb.iter().map(|b| Iv::pt(b.mid())).collect();
    let wc: Vec<Iv> = w.iter().map(|&w| Iv::pt(w)).collect();
    let fc = band.eval(&c, &wc)?;
    let grown: Vec<Iv> = qd.iter().map(|d| d.v).collect();
    let polar = band.polar(&grown, w, g);
    Some(
        f.iter()
            .zip(fc)
            .zip(polar)
            .map(|((f, fc), polar)| {
                let centred = (0..n).fold(fc, |acc, i| {
                    let gq = f.g[i];
                    let kg = (0..m).fold(Iv::pt(0.0), |s, j| s + f.g[n + j].scale(k[(j, i)]));
                    acc + gq * (qb[i] - c[i]) + (gq + kg) * Iv::sym(e[i])
                });
                Enclosure {
                    naive: f.v,
                    centred,
                    polar,
                }
            })
            .collect(),
    )
}

/// The swept nominal box of each step, `[min, max]` per coordinate over 9 points of the exact
/// flow, grown by [`BOX_SAFETY`] of its width on both sides.
fn swept_boxes(core: &LinearCore, nominal: &Nominal, steps: usize) -> Vec<Vec<Iv>> {
    const POINTS: usize = 8;
    let parts: Vec<Zoh> = (1..POINTS)
        .map(|j| Zoh::new(core, nominal.h * j as f64 / POINTS as f64))
        .collect();
    (0..steps)
        .map(|k| {
            let (q, w) = (&nominal.q[k], &nominal.omega[k]);
            let (mut lo, mut hi) = (q.clone(), q.clone());
            for p in parts
                .iter()
                .map(|z| z.apply(q, w))
                .chain([nominal.q[k + 1].clone()])
            {
                lo = lo.inf(&p);
                hi = hi.sup(&p);
            }
            (0..q.len())
                .map(|i| {
                    let pad = BOX_SAFETY * (hi[i] - lo[i]);
                    Iv::new(lo[i] - pad, hi[i] + pad)
                })
                .collect()
        })
        .collect()
}

/// The band over the tube of initial radius `r0` on every step of the precomputed boxes.
fn check_boxes<const V: usize, B: FlatBand<V>>(
    band: &B,
    nominal: &Nominal,
    boxes: &[Vec<Iv>],
    tube: &TubeBounds,
    r0: f64,
) -> Result<(), String> {
    let h = nominal.h;
    let mut first = 0;
    for (k, qb) in boxes.iter().enumerate() {
        // The radius at the step's start (the tube does not grow within a step); the recorded
        // defects are ~1e-12 and covered by the box growth.
        let r = r0 * (-tube.alpha * k as f64 * h).exp() * (1.0 + BOX_SAFETY);
        let e: Vec<f64> = tube.sigma_q.iter().map(|s| r * s).collect();
        let t = k as f64 * h;
        let w = nominal.omega[k].as_slice();
        let singular = || {
            format!(
                "the tube reaches {} at step {k} (t = {t:.2} s)",
                B::SINGULAR
            )
        };
        let g = r * tube.sigma_u;
        let mut f: Vec<Iv> = enclose(band, qb, &e, w, g, tube.k)
            .ok_or_else(singular)?
            .iter()
            .map(Enclosure::tight)
            .collect();
        let comps = band.components();
        let fits = |f: &[Iv]| comps.iter().zip(f).all(|(c, f)| f.within(c.shrunk()));
        // Where the box leaves a band, the conditioned slices, the coordinate that worked
        // last first; each is an enclosure, so their intersection is one too.
        let count = tube.conditioning.len();
        let mut tried = 0;
        while !fits(&f) && tried < count {
            let cond = &tube.conditioning[(first + tried) % count];
            if let Some(s) = enclose_sliced(band, cond, qb, r, &e, w, g) {
                f = f.iter().zip(s).map(|(a, b)| a.meet(b)).collect();
                if fits(&f) {
                    first = (first + tried) % count;
                }
            }
            tried += 1;
        }
        for (c, f) in comps.iter().zip(f) {
            if !f.within(c.shrunk()) {
                return Err(format!(
                    "{} ∈ [{:.4}, {:.4}]{} leaves {} inside the tube at step {k} (t = {t:.2} s)",
                    c.name,
                    f.lo,
                    f.hi,
                    unit(c.unit),
                    c.stated
                ));
            }
        }
    }
    Ok(())
}

/// Checks the input band over the tube of initial radius `r0` on every step before the goal
/// step; the error names the first failing step, the component and its enclosure.
pub fn tube_inputs<const V: usize, B: FlatBand<V>>(
    band: &B,
    core: &LinearCore,
    nominal: &Nominal,
    tube: &TubeBounds,
    r0: f64,
) -> Result<(), String> {
    let boxes = swept_boxes(core, nominal, tube.goal_step.min(nominal.steps()));
    check_boxes(band, nominal, &boxes, tube, r0)
}

/// The largest initial radius `r_0 ∈ (0, r_max]` whose tube keeps the input band
/// ([`tube_inputs`]), to a relative `10⁻³` (bisection; the condition is monotone in `r_0`
/// because the boxes grow with it). An error if even a vanishing tube fails, i.e. the nominal
/// itself leaves the band.
pub fn largest_r0<const V: usize, B: FlatBand<V>>(
    band: &B,
    core: &LinearCore,
    nominal: &Nominal,
    tube: &TubeBounds,
    r_max: f64,
) -> Result<f64, String> {
    let boxes = swept_boxes(core, nominal, tube.goal_step.min(nominal.steps()));
    let ok = |r: f64| check_boxes(band, nominal, &boxes, tube, r);
    if ok(r_max).is_ok() {
        return Ok(r_max);
    }
    let floor = r_max * 1e-6;
    ok(floor).map_err(|e| format!("even a vanishing tube fails: {e}"))?;
    let (mut good, mut bad) = (floor, r_max);
    while bad - good > 1e-3 * good {
        let mid = 0.5 * (good + bad);
        if ok(mid).is_ok() {
            good = mid;
        } else {
            bad = mid;
        }
    }
    Ok(good)
}

/// The input band of a flat plant's [`InputRule`]: the one place that maps a rule to its
/// [`FlatBand`] implementor.
#[derive(Clone, Debug, PartialEq)]
pub enum Band {
    /// The planar quadrotor's thrust and `u2` ([`InputRule::FlatBand`]).
    Quadrotor(QuadrotorBand),
    /// The car's speed, acceleration and steering ([`InputRule::CarBand`]).
    Car(CarBand),
}

/// Runs `$body` with `$b` bound to the implementor inside `$band`.
macro_rules! dispatch {
    ($band:expr, $b:ident => $body:expr) => {
        match $band {
            Band::Quadrotor($b) => $body,
            Band::Car($b) => $body,
        }
    };
}

impl Band {
    /// The band of `rule`; `None` for the rules that bound `ω` directly (point mass, rigid
    /// object), an error for an unusable band.
    pub fn of(rule: &InputRule) -> Option<Result<Self, String>> {
        match rule {
            InputRule::FlatBand { quad, lower, upper } => {
                Some(QuadrotorBand::new(*quad, lower, upper).map(Self::Quadrotor))
            }
            InputRule::CarBand { car, lower, upper } => {
                Some(CarBand::new(*car, *lower, *upper).map(Self::Car))
            }
            InputRule::CoreNorm { .. }
            | InputRule::CoreBox { .. }
            | InputRule::InscribedBall { .. } => None,
        }
    }

    /// [`FlatBand::omega_budget`].
    pub fn omega_budget(
        &self,
        ends: [&DVector<f64>; 2],
        omega: &DVector<f64>,
    ) -> Result<f64, String> {
        dispatch!(self, b => b.omega_budget(ends, omega))
    }

    /// [`tube_inputs`].
    pub fn tube_inputs(
        &self,
        core: &LinearCore,
        nominal: &Nominal,
        tube: &TubeBounds,
        r0: f64,
    ) -> Result<(), String> {
        dispatch!(self, b => tube_inputs(b, core, nominal, tube, r0))
    }

    /// [`largest_r0`].
    pub fn largest_r0(
        &self,
        core: &LinearCore,
        nominal: &Nominal,
        tube: &TubeBounds,
        r_max: f64,
    ) -> Result<f64, String> {
        dispatch!(self, b => largest_r0(b, core, nominal, tube, r_max))
    }
}
