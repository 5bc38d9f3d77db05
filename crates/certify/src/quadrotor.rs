//! The planar quadrotor's nonlinear input constraints over a tube (DESIGN.md §2 conditions 3–4,
//! §3, Errata 5; issue 6).
//!
//! On the flat linear core the tube is an ellipsoid `‖e‖_P ≤ r_k` around the nominal `q̄_k(s)`,
//! and the core input is `ω = ω*_k + K e`. The plant input is `u = Υ(q, ω)`: the thrust
//! `u1 = m‖a(q)‖` and `u2 = θ''`. The scenario bounds them by a box, `l1 ≤ u1 ≤ h1` with
//! `l1 > 0` (which also keeps `Ξ` smooth along the whole tube, the paper's (C1)) and
//! `l2 ≤ u2 ≤ h2`.
//!
//! The synthesis treats them in two steps:
//!
//! 1. **In the SDP's input budget** ([`omega_budget`]): `Υ`'s only dependence on `ω` is through
//!    `u2`, and `∂u2/∂ω = (−a_y, a_x)/‖a‖²` has norm `1/‖a‖`. Half of each step's `u2` slack
//!    times `‖a‖` is given to the SDP as the budget `ρ_u` of `‖K e‖`.
//! 2. **Over the tube box** ([`tube_inputs`]): with per-coordinate gains `|e_i| ≤ r σ_q,i`
//!    ([`coordinate_gains`]) and `|(K e)_j| ≤ r σ_u`, the box enclosing the swept nominal
//!    grown by the tube is evaluated with interval arithmetic; the largest initial radius
//!    `r_0 ≤ 1` for which every step stays inside the (slightly shrunk) bands is found by
//!    bisection ([`largest_r0`]). The certificate then claims that `r_0`.
//!
//! These f64 intervals are the synthesis side's own (not rigorous, with safety factors); the
//! independent checker re-verifies the same conditions with outward rounding.

use nalgebra::{DMatrix, DVector};
use playsafe_flat::{LinearCore, Nominal, Zoh};
use playsafe_plants::{InputBound, Quadrotor2d};

/// Relative shrink of each input band (of its width) kept as room for the checker's wider,
/// outward-rounded enclosures.
pub const BAND_SAFETY: f64 = 1e-3;

/// Relative growth of the synthesis side's tube boxes, for the same reason.
pub const BOX_SAFETY: f64 = 1e-2;

/// The quadrotor's input box `lower ≤ (u1, u2) ≤ upper` (DESIGN.md §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputBand {
    /// `(l1, l2)`.
    pub lower: [f64; 2],
    /// `(h1, h2)`.
    pub upper: [f64; 2],
}

impl InputBand {
    /// The band of a scenario's input bound: a 2-D box with a positive thrust floor.
    pub fn of(bound: &InputBound) -> Result<Self, String> {
        match bound {
            InputBound::Box { lower, upper } if lower.len() == 2 && upper.len() == 2 => {
                if !(lower[0] > 0.0 && lower[0] < upper[0] && lower[1] < upper[1]) {
                    return Err(format!(
                        "the quadrotor's input box {lower:?}–{upper:?} needs 0 < l1 < h1 and l2 < h2 \
                         (a positive thrust floor keeps the flat maps smooth)"
                    ));
                }
                Ok(Self {
                    lower: [lower[0], lower[1]],
                    upper: [upper[0], upper[1]],
                })
            }
            _ => Err("the quadrotor needs a box input bound on (u1, u2)".into()),
        }
    }

    /// The band shrunk by [`BAND_SAFETY`] of its width on both sides.
    fn shrunk(&self) -> Self {
        let pad = |j: usize| BAND_SAFETY * (self.upper[j] - self.lower[j]);
        Self {
            lower: [self.lower[0] + pad(0), self.lower[1] + pad(1)],
            upper: [self.upper[0] - pad(0), self.upper[1] - pad(1)],
        }
    }
}

/// The ω-budget of one step (DESIGN.md §2.1's `ρ_u` for the quadrotor): `½ · slack(u2) · ‖a‖`,
/// the smaller over the step's two ends `(q*_k, ω*_k)` and `(q*_{k+1}, ω*_k)`; an error if the
/// nominal itself leaves the band there.
pub fn omega_budget(
    quad: &Quadrotor2d,
    band: &InputBand,
    ends: [&DVector<f64>; 2],
    omega: &DVector<f64>,
) -> Result<f64, String> {
    let mut budget = f64::INFINITY;
    for q in ends {
        let (u, _) = quad.upsilon(q, omega).map_err(|e| e.to_string())?;
        let u2_slack = (u[1] - band.lower[1]).min(band.upper[1] - u[1]);
        let u1_slack = (u[0] - band.lower[0]).min(band.upper[0] - u[0]);
        if !(u1_slack > 0.0) {
            return Err(format!(
                "thrust u1 = {:.4} N outside [{}, {}]",
                u[0], band.lower[0], band.upper[0]
            ));
        }
        if !(u2_slack > 0.0) {
            return Err(format!(
                "u2 = {:.4} outside [{}, {}]",
                u[1], band.lower[1], band.upper[1]
            ));
        }
        let a = quad.specific_force(q).a;
        budget = budget.min(0.5 * u2_slack * a[0].hypot(a[1]));
    }
    Ok(budget)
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

/// A closed f64 interval (the synthesis side's, rounding to nearest).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Iv {
    lo: f64,
    hi: f64,
}

impl Iv {
    fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }
    fn pt(x: f64) -> Self {
        Self::new(x, x)
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.lo + o.lo, self.hi + o.hi)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.lo - o.hi, self.hi - o.lo)
    }
    fn scale(self, c: f64) -> Self {
        self.mul(Self::pt(c))
    }
    fn mul(self, o: Self) -> Self {
        let p = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        Self::new(
            p.iter().copied().fold(f64::INFINITY, f64::min),
            p.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    }
    fn sq(self) -> Self {
        if self.lo >= 0.0 {
            Self::new(self.lo * self.lo, self.hi * self.hi)
        } else if self.hi <= 0.0 {
            Self::new(self.hi * self.hi, self.lo * self.lo)
        } else {
            Self::new(0.0, (self.lo * self.lo).max(self.hi * self.hi))
        }
    }
    /// `self / o` for `o > 0`.
    fn div_pos(self, o: Self) -> Self {
        self.mul(Self::new(1.0 / o.hi, 1.0 / o.lo))
    }
    fn sqrt(self) -> Self {
        Self::new(self.lo.max(0.0).sqrt(), self.hi.max(0.0).sqrt())
    }
}

/// `Υ` over a box of core states and core inputs: intervals of `(u1, u2)`, or `None` where the
/// enclosure of `‖a‖²` reaches 0 (the flat maps are singular there).
fn upsilon_box(quad: &Quadrotor2d, q: &[Iv; 8], w: &[Iv; 2]) -> Option<(Iv, Iv)> {
    let mu = quad.drag;
    let ax = q[4].sub(Iv::pt(mu * quad.wind[0]).sub(q[2].scale(mu)));
    let ay = q[5]
        .sub(Iv::pt(mu * quad.wind[1]).sub(q[3].scale(mu)))
        .add(Iv::pt(quad.gravity));
    let dax = q[6].add(q[4].scale(mu));
    let day = q[7].add(q[5].scale(mu));
    let ddax = w[0].add(q[6].scale(mu));
    let dday = w[1].add(q[7].scale(mu));
    let n2 = ax.sq().add(ay.sq());
    if !(n2.lo > 0.0) {
        return None;
    }
    let u1 = n2.sqrt().scale(quad.mass);
    let num = ax.mul(day).sub(dax.mul(ay));
    let dnum = ax.mul(dday).sub(ddax.mul(ay));
    let dn2 = ax.mul(dax).add(ay.mul(day)).scale(2.0);
    // The checker's form: (dnum − num·(dn2/n2))/n2, tighter than expanding over n2².
    let u2 = dnum.sub(num.mul(dn2.div_pos(n2))).div_pos(n2);
    Some((u1, u2))
}

/// The tube data [`tube_inputs`] needs.
#[derive(Clone, Copy, Debug)]
pub struct TubeBounds<'a> {
    /// The decay rate `α`.
    pub alpha: f64,
    /// Per-coordinate gains `σ_q`.
    pub sigma_q: &'a [f64],
    /// The input gain `σ_u` (`‖K e‖ ≤ r σ_u`).
    pub sigma_u: f64,
    /// The goal step `k_g`: steps `0..k_g` are checked.
    pub goal_step: usize,
}

/// Checks the input band over the tube of initial radius `r0` on every step before the goal
/// step; the error names the first failing step and the enclosure.
pub fn tube_inputs(
    quad: &Quadrotor2d,
    band: &InputBand,
    core: &LinearCore,
    nominal: &Nominal,
    tube: &TubeBounds,
    r0: f64,
) -> Result<(), String> {
    const POINTS: usize = 8;
    let band = band.shrunk();
    let h = nominal.h;
    let parts: Vec<Zoh> = (1..POINTS)
        .map(|j| Zoh::new(core, h * j as f64 / POINTS as f64))
        .collect();
    for k in 0..tube.goal_step.min(nominal.steps()) {
        let w = &nominal.omega[k];
        // The radius at the step's start (the tube does not grow within a step); the
        // recorded defects are ~1e-12 and covered by the box growth.
        let r = r0 * (-tube.alpha * k as f64 * h).exp() * (1.0 + BOX_SAFETY);
        let mut lo = nominal.q[k].clone();
        let mut hi = nominal.q[k].clone();
        for q in parts
            .iter()
            .map(|z| z.apply(&nominal.q[k], w))
            .chain([nominal.q[k + 1].clone()])
        {
            lo = lo.inf(&q);
            hi = hi.sup(&q);
        }
        let qb: [Iv; 8] = std::array::from_fn(|i| {
            let pad = BOX_SAFETY * (hi[i] - lo[i]) + r * tube.sigma_q[i];
            Iv::new(lo[i] - pad, hi[i] + pad)
        });
        let g = r * tube.sigma_u;
        let wb = [Iv::new(w[0] - g, w[0] + g), Iv::new(w[1] - g, w[1] + g)];
        let t = k as f64 * h;
        let (u1, u2) = upsilon_box(quad, &qb, &wb)
            .ok_or_else(|| format!("the tube reaches zero thrust at step {k} (t = {t:.2} s)"))?;
        if !(band.lower[0] <= u1.lo && u1.hi <= band.upper[0]) {
            return Err(format!(
                "thrust u1 ∈ [{:.4}, {:.4}] leaves [{}, {}] inside the tube at step {k} (t = {t:.2} s)",
                u1.lo, u1.hi, band.lower[0], band.upper[0]
            ));
        }
        if !(band.lower[1] <= u2.lo && u2.hi <= band.upper[1]) {
            return Err(format!(
                "u2 ∈ [{:.4}, {:.4}] leaves [{}, {}] inside the tube at step {k} (t = {t:.2} s)",
                u2.lo, u2.hi, band.lower[1], band.upper[1]
            ));
        }
    }
    Ok(())
}

/// The largest initial radius `r_0 ∈ (0, r_max]` whose tube keeps the input band
/// ([`tube_inputs`]), to a relative `10⁻³` (bisection; the condition is monotone in `r_0`
/// because the boxes grow with it). An error if even a vanishing tube fails, i.e. the nominal
/// itself leaves the band.
pub fn largest_r0(
    quad: &Quadrotor2d,
    band: &InputBand,
    core: &LinearCore,
    nominal: &Nominal,
    tube: &TubeBounds,
    r_max: f64,
) -> Result<f64, String> {
    let ok = |r: f64| tube_inputs(quad, band, core, nominal, tube, r);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> Quadrotor2d {
        Quadrotor2d {
            mass: 1.0,
            gravity: 9.81,
            drag: 0.1,
            wind: [2.0, 0.0],
        }
    }

    fn band() -> InputBand {
        InputBand {
            lower: [1.962, -10.0],
            upper: [19.62, 10.0],
        }
    }

    /// The interval `Υ` contains the point `Υ` at random points of its box.
    #[test]
    fn upsilon_box_encloses_upsilon() {
        let p = quad();
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..200 {
            let c: Vec<f64> = (0..8).map(|_| rnd()).collect();
            let wc = [3.0 * rnd(), 3.0 * rnd()];
            let qb: [Iv; 8] = std::array::from_fn(|i| Iv::new(c[i] - 0.05, c[i] + 0.05));
            let wb = [
                Iv::new(wc[0] - 0.5, wc[0] + 0.5),
                Iv::new(wc[1] - 0.5, wc[1] + 0.5),
            ];
            let (u1, u2) = upsilon_box(&p, &qb, &wb).unwrap();
            for _ in 0..20 {
                let q = DVector::from_iterator(8, c.iter().map(|v| v + 0.05 * rnd()));
                let w = DVector::from_vec(vec![wc[0] + 0.5 * rnd(), wc[1] + 0.5 * rnd()]);
                let (u, _) = p.upsilon(&q, &w).unwrap();
                assert!(u1.lo - 1e-12 <= u[0] && u[0] <= u1.hi + 1e-12);
                assert!(u2.lo - 1e-12 <= u[1] && u[1] <= u2.hi + 1e-12);
            }
        }
    }

    /// A hover nominal: the budget is half the u2 slack times ‖a‖, and the tube check finds
    /// the radius where the thrust band binds.
    #[test]
    fn hover_budget_and_radius() {
        let p = quad();
        let core = LinearCore::for_plant(&playsafe_plants::PlantModel::Quadrotor2d(p));
        let zoh = Zoh::new(&core, 0.02);
        let q0 = DVector::zeros(8);
        let w0 = DVector::zeros(2);
        let nominal = Nominal::propagate(&zoh, q0.clone(), vec![w0.clone(); 10]);
        let b = omega_budget(&p, &band(), [&q0, &q0], &w0).unwrap();
        let a = (0.2f64).hypot(9.81);
        assert!((b - 0.5 * 10.0 * a).abs() < 1e-12, "{b}");
        // A tube only in Ÿ (σ_q = e_5) moves a_y = g + Ÿ + …: the thrust floor 1.962 (shrunk by
        // 0.1 % of the band) binds at 1.01 r = 9.81 − 1.9797, r ≈ 7.75.
        let mut sigma_q = vec![0.0; 8];
        sigma_q[5] = 1.0;
        let tube = TubeBounds {
            alpha: 0.0,
            sigma_q: &sigma_q,
            sigma_u: 0.0,
            goal_step: 10,
        };
        let r = largest_r0(&p, &band(), &core, &nominal, &tube, 100.0).unwrap();
        assert!(r > 7.70 && r < 7.80, "{r}");
        assert!(tube_inputs(&p, &band(), &core, &nominal, &tube, r * 1.01)
            .unwrap_err()
            .contains("thrust"));
        // The u2 band binds first when the ω box is wide.
        let tube = TubeBounds {
            sigma_u: 1000.0,
            ..tube
        };
        let err = tube_inputs(&p, &band(), &core, &nominal, &tube, 1.0).unwrap_err();
        assert!(err.contains("u2 ∈"), "{err}");
    }

    #[test]
    fn bands_must_have_a_thrust_floor() {
        let bad = InputBound::Box {
            lower: vec![0.0, -10.0],
            upper: vec![19.62, 10.0],
        };
        assert!(InputBand::of(&bad).unwrap_err().contains("0 < l1"));
        assert!(InputBand::of(&InputBound::Norm { max: 2.0 }).is_err());
    }
}
