//! The checker's own plant models (DESIGN.md §3): the linear core `dq/dt = A q + c + B ω`,
//! `y = C q` of each plant kind (for the 4-state plants `q = x[0..4]`), and for the planar
//! quadrotor the outward-rounded enclosures of `Ξ⁻¹` (core state of a plant state and the
//! dynamic-extension state) and `Υ` (plant input of a core state and input), with interval
//! `sin` and `cos`.

use crate::format::Input;
use crate::interval::{up_mul, I};
use serde_json::{Map, Value};

type R<T> = Result<T, String>;

/// Every plant kind the checker knows, with the input bounds it checks for each:
/// `(plant.kind, norm bound, box bound)`. The synthesis side's seam (`playsafe_plants::kinds`)
/// must offer the same (a test compares them).
pub const KINDS: &[(&str, bool, bool)] = &[
    ("point-mass", true, true),
    ("rigid-object", true, false),
    ("quadrotor-2d", false, true),
];

/// The state coordinate names of a plant kind (`datasets/README.md`, DESIGN.md §3), as
/// scenario files' `init.vary` and `init.fixed` name them.
pub fn state_names(kind: &str) -> R<&'static [&'static str]> {
    Ok(match kind {
        "point-mass" => &["X", "Xdot", "Y", "Ydot"],
        "rigid-object" => &["X", "Xdot", "Y", "Ydot", "theta", "thetadot"],
        "quadrotor-2d" => &["X", "Y", "theta", "Xdot", "Ydot", "thetadot"],
        k => return Err(format!("plant.kind = {k:?}: unknown plant")),
    })
}

/// The input bound of a scenario, per plant kind (DESIGN.md §2 condition 3).
pub enum Bound {
    /// `‖ω‖ ≤ max`: the 4-state plants, whose input map is the identity (point mass) or
    /// orthogonal (the rigid object's `F = R(θ) ω`).
    Norm(f64),
    /// `lower ≤ ω ≤ upper` componentwise: the point mass, whose input is `u = ω`.
    Box([f64; 2], [f64; 2]),
    /// The quadrotor: `lower ≤ Υ(q, ω) ≤ upper` componentwise (thrust band, `u2` band).
    Band(Quad, [f64; 2], [f64; 2]),
}

/// The input bound the checker enforces for the scenario's `input` on this plant; an error
/// for a bound the plant kind does not support (see [`KINDS`]).
pub fn bound(core: &Core, input: &Input) -> R<Bound> {
    let pair = |v: &[f64]| match v {
        &[a, b] if a.is_finite() && b.is_finite() => Some([a, b]),
        _ => None,
    };
    match (core.kind, &core.quad, input) {
        ("quadrotor-2d", Some(quad), Input::Box { lower, upper }) => {
            match (pair(lower), pair(upper)) {
                (Some([l1, l2]), Some([h1, h2])) if 0.0 < l1 && l1 < h1 && l2 < h2 => {
                    Ok(Bound::Band(*quad, [l1, l2], [h1, h2]))
                }
                _ => Err(format!(
                    "input box lower {lower:?}, upper {upper:?}: need [l1, l2], [h1, h2] with 0 < l1 < h1 (thrust u1) and l2 < h2 (u2)"
                )),
            }
        }
        ("quadrotor-2d", _, Input::Norm { .. }) => Err(
            "input bound kind norm unsupported for quadrotor-2d: give the box of the thrust and u2 bands".into(),
        ),
        (_, _, Input::Norm { max }) if *max > 0.0 && max.is_finite() => Ok(Bound::Norm(*max)),
        (_, _, Input::Norm { max }) => Err(format!("input bound max = {max} must be positive")),
        ("point-mass", _, Input::Box { lower, upper }) => match (pair(lower), pair(upper)) {
            (Some(lo), Some(hi)) if lo[0] < hi[0] && lo[1] < hi[1] => Ok(Bound::Box(lo, hi)),
            _ => Err(format!(
                "input box lower {lower:?}, upper {upper:?}: need two finite pairs with lower < upper"
            )),
        },
        (kind, _, Input::Box { .. }) => {
            Err(format!("input bound kind box unsupported for {kind}"))
        }
    }
}

/// Largest `|θ|` the interval `sin`/`cos` accept.
pub const MAX_ANGLE: f64 = 4.0;
/// Number of Taylor terms of the interval `sin` and `cos` (degree `2·TERMS − 1`): for
/// `|θ| ≤ 4` the remainder is below `4^44/44! ≈ 1e-28`.
const TERMS: u32 = 22;

/// The linear core of a plant.
pub struct Core {
    /// The plant kind, for messages.
    pub kind: &'static str,
    /// `N`, the dimension of `q`.
    pub n: usize,
    /// `A` (`N × N`).
    pub a: Vec<Vec<f64>>,
    /// The constant drift `c` (`N`).
    pub c: Vec<f64>,
    /// `B = [e_{b[0]}, e_{b[1]}]`: the input `ω_j` enters row `b[j]`.
    pub b: [usize; 2],
    /// `C = [e_{out[0]}, e_{out[1]}]ᵀ`: the output is `y = (q[out[0]], q[out[1]])`.
    pub out: [usize; 2],
    /// Dimension of the plant state `x`.
    pub nx: usize,
    /// Dimension of the dynamic-extension state `z` (the controller's own state).
    pub nz: usize,
    /// The `(plant coordinate, q index)` pairs `init.vary` may name: varying that plant
    /// coordinate by `δ` moves exactly that coordinate of `q` by `δ` and no other.
    pub varyable: &'static [(usize, usize)],
    /// What `init.vary` must be, for messages.
    pub vary_rule: &'static str,
    /// The quadrotor's parameters; `None` for the 4-state plants, whose `q = x[0..4]`.
    pub quad: Option<Quad>,
}

/// The planar quadrotor's parameters (`mass > 0`, `gravity > 0`, `drag ≥ 0`).
#[derive(Clone, Copy, Debug)]
pub struct Quad {
    /// `m`.
    pub mass: f64,
    /// `g`.
    pub gravity: f64,
    /// `μ`.
    pub drag: f64,
    /// `(w_X, w_Y)`.
    pub wind: [f64; 2],
}

fn param(p: &Map<String, Value>, k: &str) -> R<f64> {
    p.get(k)
        .and_then(Value::as_f64)
        .ok_or_else(|| format!("plant parameter \"{k}\" missing or not a number"))
}

/// The relative cost of checking one sample of this plant kind, in units of a 4-state sample
/// (for `MAX_WORK`): the swept-set matrix products grow like `N²`, and the quadrotor also
/// evaluates `Υ` on every sub-interval.
pub fn sample_cost(p: &Map<String, Value>) -> usize {
    match p.get("kind").and_then(Value::as_str) {
        Some("quadrotor-2d") => 8 * 8 / 16 + 2,
        _ => 1,
    }
}

/// The work units (see `MAX_WORK`) of one trajectory's exact LMIs: measured ~1.1 ms on one
/// core for the 4-state plants (4×4 to 6×6 rational LDLᵀ), ~13 ms for the quadrotor (`P`, the
/// decay LMI, `σ_y`, `σ_u` and eight `σ_q` Schur complements, 8×8 to 10×10). A sampled
/// certificate with grid `J` (`grid`, capped at its limit: a larger one is refused before any
/// trajectory is checked) adds `J + 6` exact LMIs per trajectory (DESIGN.md §4.2) of
/// [`SAMPLED_LMI_UNITS`] each.
pub fn trajectory_units(p: &Map<String, Value>, grid: Option<u64>) -> usize {
    let lmis = match p.get("kind").and_then(Value::as_str) {
        Some("quadrotor-2d") => 50_000,
        _ => 4_000,
    };
    let sampled = grid.map_or(0, |j| {
        (j.min(crate::sampled::MAX_GRID) as usize + 6) * SAMPLED_LMI_UNITS
    });
    lmis + sampled
}

/// Work units of one of a sampled certificate's extra LMIs, with its share of the enclosures
/// and `tr P⁻¹`: measured 0.06–0.11 ms per grid point (a point enclosure of `e^{As}`,
/// `M_cᵀPM_c` and its fraction-free LDLᵀ) and ~1.3 ms for the six others together, against
/// ~1.9 ms for the 4 000 units of a continuous trajectory's LMIs, in the same (test) build: a
/// conservative count for `J ≥ 2`.
pub const SAMPLED_LMI_UNITS: usize = 500;

/// The linear core of the plant described by `p` (DESIGN.md §3); rejects unknown kinds and
/// unknown, missing or out-of-range parameters.
pub fn core(p: &Map<String, Value>) -> R<Core> {
    let kind = p.get("kind").and_then(|v| v.as_str()).unwrap_or("");
    let keys: &[&str] = match kind {
        "point-mass" => &["kind", "bias", "stiffness", "damping"],
        "rigid-object" => &["kind", "a", "b", "inertia", "bias", "stiffness", "damping"],
        "quadrotor-2d" => &["kind", "mass", "gravity", "drag", "wind"],
        k => return Err(format!("unknown plant kind \"{k}\"")),
    };
    if let Some(k) = p.keys().find(|k| !keys.contains(&k.as_str())) {
        return Err(format!("unknown plant parameter \"{k}\""));
    }
    if kind == "quadrotor-2d" {
        return quad_core(p);
    }
    for k in &keys[1..] {
        param(p, k)?;
    }
    // Per axis `p' = v, v' = bias − stiffness·p + damping·v + w`; `q = (X, Ẋ, Y, Ẏ) = x[0..4]`.
    let (s, d, bias) = (
        param(p, "stiffness")?,
        param(p, "damping")?,
        param(p, "bias")?,
    );
    let mut a = vec![vec![0.0; 4]; 4];
    for o in [0, 2] {
        a[o][o + 1] = 1.0;
        a[o + 1][o] = -s;
        a[o + 1][o + 1] = d;
    }
    let (kind, nx) = if kind == "point-mass" {
        ("point-mass", 4)
    } else {
        ("rigid-object", 6)
    };
    Ok(Core {
        kind,
        n: 4,
        a,
        c: vec![0.0, bias, 0.0, bias],
        b: [1, 3],
        out: [0, 2],
        nx,
        nz: 0,
        varyable: &[(0, 0), (1, 1), (2, 2), (3, 3)],
        vary_rule: "two distinct q coordinates (0..3)",
        quad: None,
    })
}

/// The quadrotor: `q = (X, Y, Ẋ, Ẏ, Ẍ, Ÿ, X⃛, Y⃛)` (interleaved), `ω = η''''`, the chain
/// `q[i]' = q[i+2]`, `ω_j` entering row `6 + j`, `c = 0`, `y = (q0, q1)`.
fn quad_core(p: &Map<String, Value>) -> R<Core> {
    let (mass, gravity, drag) = (param(p, "mass")?, param(p, "gravity")?, param(p, "drag")?);
    let wind = match p.get("wind").and_then(Value::as_array).map(Vec::as_slice) {
        Some([wx, wy]) => match (wx.as_f64(), wy.as_f64()) {
            (Some(wx), Some(wy)) => [wx, wy],
            _ => return Err("plant parameter \"wind\" must be two numbers".into()),
        },
        _ => return Err("plant parameter \"wind\" missing or not two numbers".into()),
    };
    let finite = [mass, gravity, drag, wind[0], wind[1]]
        .iter()
        .all(|x| x.is_finite());
    if !(finite && mass > 0.0 && gravity > 0.0 && drag >= 0.0) {
        return Err(format!(
            "quadrotor-2d needs mass > 0, gravity > 0, drag ≥ 0 (finite): mass = {mass}, gravity = {gravity}, drag = {drag}, wind = {wind:?}"
        ));
    }
    let mut a = vec![vec![0.0; 8]; 8];
    for (i, row) in a.iter_mut().enumerate().take(6) {
        row[i + 2] = 1.0;
    }
    Ok(Core {
        kind: "quadrotor-2d",
        n: 8,
        a,
        c: vec![0.0; 8],
        b: [6, 7],
        out: [0, 1],
        nx: 6,
        nz: 2,
        varyable: &[(0, 0), (1, 1)],
        vary_rule: "two distinct plant coordinates among {0, 1} (the positions X, Y)",
        quad: Some(Quad {
            mass,
            gravity,
            drag,
            wind,
        }),
    })
}

impl Core {
    /// The `q` index that the plant coordinate `i` of `init.vary` moves, if it may be varied.
    pub fn vary_index(&self, i: usize) -> Option<usize> {
        self.varyable.iter().find(|v| v.0 == i).map(|v| v.1)
    }
}

impl Quad {
    /// The specific force `a` and its derivative `a'` of a core-state box `q` (8 entries).
    fn force(&self, q: &[I]) -> ([I; 2], [I; 2]) {
        let mu = I::pt(self.drag);
        let w = self.wind.map(I::pt);
        let a = [
            q[4].sub(mu.mul(w[0].sub(q[2]))),
            q[5].sub(mu.mul(w[1].sub(q[3]))).add(I::pt(self.gravity)),
        ];
        let da = [q[6].add(mu.mul(q[4])), q[7].add(mu.mul(q[5]))];
        (a, da)
    }

    /// `Υ`: an enclosure of the plant input `(u1, u2)` over the core-state box `q` (8 entries)
    /// and the input box `omega`: `u1 = m‖a‖`, `u2 = θ'' = (dnum − num·dn2/n2)/n2` with
    /// `n2 = a·a`, `num = a_x a'_y − a'_x a_y`, `dnum = a_x a''_y − a''_x a_y`, `dn2 = 2 a·a'`,
    /// `a'' = ω + μ (X⃛, Y⃛)`. NaN bounds where the box reaches `a = 0`.
    pub fn input(&self, q: &[I], omega: [I; 2]) -> [I; 2] {
        let (a, da) = self.force(q);
        let mu = I::pt(self.drag);
        let dda = [omega[0].add(mu.mul(q[6])), omega[1].add(mu.mul(q[7]))];
        let n2 = a[0].sq().add(a[1].sq());
        let u1 = I::pt(self.mass).mul(n2.sqrt());
        let num = a[0].mul(da[1]).sub(da[0].mul(a[1]));
        let dnum = a[0].mul(dda[1]).sub(dda[0].mul(a[1]));
        let dn2 = I::pt(2.0).mul(a[0].mul(da[0]).add(a[1].mul(da[1])));
        let u2 = dnum.sub(num.mul(dn2.div(n2))).div(n2);
        [u1, u2]
    }

    /// `Ξ⁻¹(x, z)` for `x = (X, Y, θ, Ẋ, Ẏ, θ̇)`, `z = (u1, u1')`: with `e = (−sin θ, cos θ)`,
    /// `e' = (−cos θ, −sin θ)`, `a = (u1/m) e`, `a' = (u1'/m) e + (u1/m) θ̇ e'`,
    /// `Ẍ = a_x + μ(w_X − Ẋ)`, `Ÿ = a_y + μ(w_Y − Ẏ) − g`, `X⃛ = a'_x − μẌ`, `Y⃛ = a'_y − μŸ`.
    /// Requires `u1 > 0` and `|θ| ≤ 4`.
    pub fn core_state(&self, x: &[f64], z: &[f64]) -> R<Vec<I>> {
        if !(z[0] > 0.0) {
            return Err(format!(
                "init: extension u1 = {} must be positive (the flat map needs thrust)",
                z[0]
            ));
        }
        let (s, c) = sin_cos(I::pt(x[2])).ok_or_else(|| {
            format!(
                "init: θ = {} outside |θ| ≤ {MAX_ANGLE} (interval sin/cos)",
                x[2]
            )
        })?;
        let m = I::pt(self.mass);
        let e = [s.neg(), c];
        let de = [c.neg(), s.neg()];
        let u1m = I::pt(z[0]).div(m);
        let du1m = I::pt(z[1]).div(m);
        let spin = u1m.mul(I::pt(x[5]));
        let a = [u1m.mul(e[0]), u1m.mul(e[1])];
        let da = [
            du1m.mul(e[0]).add(spin.mul(de[0])),
            du1m.mul(e[1]).add(spin.mul(de[1])),
        ];
        let mu = I::pt(self.drag);
        let ddx = a[0].add(mu.mul(I::pt(self.wind[0]).sub(I::pt(x[3]))));
        let ddy = a[1]
            .add(mu.mul(I::pt(self.wind[1]).sub(I::pt(x[4]))))
            .sub(I::pt(self.gravity));
        Ok(vec![
            I::pt(x[0]),
            I::pt(x[1]),
            I::pt(x[3]),
            I::pt(x[4]),
            ddx,
            ddy,
            da[0].sub(mu.mul(ddx)),
            da[1].sub(mu.mul(ddy)),
        ])
    }
}

/// Enclosures of `sin θ` and `cos θ` over the interval `θ` with `|θ| ≤ 4`: the Taylor
/// polynomials with `TERMS` terms (summed smallest term first), plus the Lagrange remainder
/// bound `|θ|^{2n+1}/(2n+1)!` (sin) and `|θ|^{2n}/(2n)!` (cos), `n = TERMS`, intersected
/// with `[−1, 1]`. `None` for a larger or NaN `|θ|`.
pub fn sin_cos(th: I) -> Option<(I, I)> {
    let big = th.lo.abs().max(th.hi.abs());
    if th.lo.is_nan() || th.hi.is_nan() || !(big <= MAX_ANGLE) {
        return None;
    }
    let th2 = th.sq();
    let (mut s, mut c) = (th, I::pt(1.0)); // θ^{2k+1}/(2k+1)!, θ^{2k}/(2k)!
    let (mut sins, mut coss) = (Vec::new(), Vec::new());
    for k in 0..TERMS {
        sins.push(s);
        coss.push(c);
        s = s.mul(th2).div_n((2 * k + 2) * (2 * k + 3));
        c = c.mul(th2).div_n((2 * k + 1) * (2 * k + 2));
    }
    let sum = |terms: &[I]| {
        terms
            .iter()
            .enumerate()
            .rev()
            .fold(I::pt(0.0), |acc, (k, t)| {
                if k % 2 == 0 {
                    acc.add(*t)
                } else {
                    acc.sub(*t)
                }
            })
    };
    // rem_k = big^k / k!, rounded up.
    let mut rem = 1.0f64;
    let mut rem_cos = 1.0;
    for k in 1..=2 * TERMS + 1 {
        rem = (up_mul(rem, big) / f64::from(k)).next_up();
        if k == 2 * TERMS {
            rem_cos = rem;
        }
    }
    let widen = |x: I, r: f64| {
        let y = x.add(I::new(-r, r));
        I::new(y.lo.max(-1.0), y.hi.min(1.0))
    };
    Some((widen(sum(&sins), rem), widen(sum(&coss), rem_cos)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn contains(x: I, v: f64) -> bool {
        x.lo <= v && v <= x.hi
    }

    #[test]
    fn interval_sin_cos_contain_f64_and_are_narrow() {
        for i in -4000..=4000 {
            let t = f64::from(i) * 1e-3;
            let (s, c) = sin_cos(I::pt(t)).unwrap();
            assert!(
                contains(s, t.sin()) && contains(c, t.cos()),
                "{t}: {s:?} {c:?}"
            );
            let w = if t.abs() <= 1.0 { 1e-14 } else { 1e-12 };
            assert!(s.hi - s.lo < w && c.hi - c.lo < w, "{t}: {s:?} {c:?}");
        }
        // Awkward points: tiny, the range end, near the zeros of sin and cos.
        for t in [
            1e-300,
            -1e-30,
            4.0,
            -4.0,
            std::f64::consts::PI,
            std::f64::consts::FRAC_PI_2,
        ] {
            let (s, c) = sin_cos(I::pt(t)).unwrap();
            assert!(contains(s, t.sin()) && contains(c, t.cos()), "{t}");
        }
        // An interval argument contains the values at its points.
        let (s, c) = sin_cos(I::new(0.5, 0.6)).unwrap();
        for t in [0.5f64, 0.55, 0.6] {
            assert!(contains(s, t.sin()) && contains(c, t.cos()));
        }
        assert!(sin_cos(I::pt(4.000001)).is_none());
        assert!(sin_cos(I::pt(100.0)).is_none());
        assert!(sin_cos(I::pt(f64::NAN)).is_none());
        assert!(sin_cos(I::new(0.0, f64::INFINITY)).is_none());
    }

    fn quad() -> Quad {
        Quad {
            mass: 1.0,
            gravity: 9.81,
            drag: 0.1,
            wind: [2.0, 0.0],
        }
    }

    #[test]
    fn upsilon_of_hover_contains_the_hand_computed_input() {
        // q = 0, ω = 0: a = (−μ w_X, g − μ w_Y) = (−0.2, 9.81), u1 = m‖a‖, a' = a'' = 0, u2 = 0.
        let q = [I::pt(0.0); 8];
        let [u1, u2] = quad().input(&q, [I::pt(0.0); 2]);
        let hover = 9.812038524180386;
        assert!(contains(u1, hover) && u1.hi - u1.lo < 1e-13, "{u1:?}");
        assert!(contains(u2, 0.0) && u2.hi - u2.lo < 1e-13, "{u2:?}");
        // A point off hover, by hand: q4 = 1, q7 = 2, ω = (0.5, 0):
        // a = (1 − 0.2, 9.81) = (0.8, 9.81), a' = (0.1, 2), a'' = (0.5, 0.2),
        // n2 = 96.8761, num = 0.8·2 − 0.1·9.81 = 0.619, dnum = 0.8·0.2 − 0.5·9.81 = −4.745,
        // dn2 = 2(0.08 + 19.62) = 39.4, u2 = (dnum·n2 − num·dn2)/n2².
        let mut q = [I::pt(0.0); 8];
        q[4] = I::pt(1.0);
        q[7] = I::pt(2.0);
        let [u1, u2] = quad().input(&q, [I::pt(0.5), I::pt(0.0)]);
        let n2: f64 = 0.8 * 0.8 + 9.81 * 9.81;
        let want = (-4.745 * n2 - 0.619 * 39.4) / (n2 * n2);
        assert!((u1.lo - n2.sqrt()).abs() < 1e-12 && (u1.hi - n2.sqrt()).abs() < 1e-12);
        assert!(
            u2.lo <= want + 1e-14 && want - 1e-14 <= u2.hi && u2.hi - u2.lo < 1e-13,
            "{u2:?} vs {want}"
        );
        // A box reaching a = 0 gives NaN (every test on it fails).
        let mut q = [I::pt(0.0); 8];
        q[5] = I::new(-20.0, 0.0);
        q[4] = I::new(-1.0, 1.0);
        let [u1, u2] = quad().input(&q, [I::pt(0.0); 2]);
        assert!(!(u1.lo > 0.0), "{u1:?}");
        assert!(u2.lo.is_nan() && u2.hi.is_nan());
    }

    #[test]
    fn xi_inverse_of_hover_is_rest() {
        let theta = 0.020384535910188902; // atan2(0.2, 9.81)
        let x = [0.3, -0.2, theta, 0.0, 0.0, 0.0];
        let q = quad().core_state(&x, &[9.812038524180386, 0.0]).unwrap();
        assert_eq!(
            (q[0], q[1], q[2], q[3]),
            (I::pt(0.3), I::pt(-0.2), I::pt(0.0), I::pt(0.0))
        );
        for (i, v) in q.iter().enumerate().skip(4) {
            assert!(contains(*v, 0.0) || v.hi.abs() < 1e-14, "q[{i}] = {v:?}");
            assert!(
                v.lo.abs() < 1e-13 && v.hi.abs() < 1e-13 && v.hi - v.lo < 1e-12,
                "q[{i}] = {v:?}"
            );
        }
        // Ξ⁻¹ by hand off hover: θ = 0.1, θ̇ = 0.5, u1 = 10, u1' = 1, Ẋ = 1, Ẏ = −1.
        let x = [0.0, 0.0, 0.1, 1.0, -1.0, 0.5];
        let q = quad().core_state(&x, &[10.0, 1.0]).unwrap();
        let (s, c) = 0.1f64.sin_cos();
        let a = [-10.0 * s, 10.0 * c];
        let da = [-s + 10.0 * 0.5 * -c, c + 10.0 * 0.5 * -s];
        let ddx = a[0] + 0.1 * (2.0 - 1.0);
        let ddy = a[1] + 0.1 * (0.0 + 1.0) - 9.81;
        let want = [
            0.0,
            0.0,
            1.0,
            -1.0,
            ddx,
            ddy,
            da[0] - 0.1 * ddx,
            da[1] - 0.1 * ddy,
        ];
        for i in 0..8 {
            assert!(
                q[i].lo - 1e-13 <= want[i]
                    && want[i] <= q[i].hi + 1e-13
                    && q[i].hi - q[i].lo < 1e-12,
                "q[{i}] = {:?} vs {}",
                q[i],
                want[i]
            );
        }
        // Υ(Ξ⁻¹(x, z), ·) gives back u1.
        let [u1, _] = quad().input(&q, [I::pt(0.0); 2]);
        assert!(u1.lo <= 10.0 + 1e-12 && 10.0 - 1e-12 <= u1.hi, "{u1:?}");
        assert!(quad().core_state(&x, &[0.0, 1.0]).is_err());
        assert!(quad().core_state(&x, &[-1.0, 1.0]).is_err());
        let x = [0.0, 0.0, 100.0, 0.0, 0.0, 0.0];
        assert!(quad().core_state(&x, &[10.0, 0.0]).is_err());
    }

    /// `Υ` in plain f64, as the design states it.
    fn upsilon_f64(q: &[f64; 8], w: [f64; 2]) -> [f64; 2] {
        let p = quad();
        let a = [
            q[4] - p.drag * (p.wind[0] - q[2]),
            q[5] - p.drag * (p.wind[1] - q[3]) + p.gravity,
        ];
        let da = [q[6] + p.drag * q[4], q[7] + p.drag * q[5]];
        let dda = [w[0] + p.drag * q[6], w[1] + p.drag * q[7]];
        let n2 = a[0] * a[0] + a[1] * a[1];
        let num = a[0] * da[1] - da[0] * a[1];
        let dnum = a[0] * dda[1] - dda[0] * a[1];
        let dn2 = 2.0 * (a[0] * da[0] + a[1] * da[1]);
        [p.mass * n2.sqrt(), (dnum * n2 - num * dn2) / (n2 * n2)]
    }

    proptest! {
        #[test]
        fn upsilon_box_contains_its_points(
            c in proptest::collection::vec(-3.0..3.0f64, 10),
            wid in proptest::collection::vec(0.0..0.3f64, 10),
            t in proptest::collection::vec(0.0..=1.0f64, 10),
        ) {
            let bx: Vec<I> = (0..8).map(|i| I::new(c[i], c[i] + wid[i])).collect();
            let wb = [I::new(c[8], c[8] + wid[8]), I::new(c[9], c[9] + wid[9])];
            let [u1, u2] = quad().input(&bx, wb);
            let pt: Vec<f64> = (0..10).map(|i| c[i] + t[i] * wid[i]).collect();
            let q: [f64; 8] = std::array::from_fn(|i| pt[i]);
            let [v1, v2] = upsilon_f64(&q, [pt[8], pt[9]]);
            // f64 rounding of the plain formula: a relative 1e-12 of the terms.
            let tol = |v: f64| 1e-12 * (1.0 + v.abs());
            prop_assert!(u1.lo - tol(v1) <= v1 && v1 <= u1.hi + tol(v1), "{:?} {}", u1, v1);
            if u2.lo.is_nan() {
                // Only where the box reaches a = 0 (impossible here: a_y ≥ 9.81 − 3.9).
                prop_assert!(false, "NaN u2 at {:?}", bx);
            }
            prop_assert!(u2.lo - tol(v2) <= v2 && v2 <= u2.hi + tol(v2), "{:?} {}", u2, v2);
            // A point box is narrow and contains the plain value.
            let [p1, p2] = quad().input(&q.map(I::pt), [I::pt(pt[8]), I::pt(pt[9])]);
            prop_assert!(p1.hi - p1.lo < 1e-12 && p2.hi - p2.lo < 1e-12);
            prop_assert!(p1.lo - tol(v1) <= v1 && v1 <= p1.hi + tol(v1), "{:?} {}", p1, v1);
            prop_assert!(p2.lo - tol(v2) <= v2 && v2 <= p2.hi + tol(v2), "{:?} {}", p2, v2);
        }

        #[test]
        fn xi_inverse_matches_f64(x in proptest::collection::vec(-4.0..4.0f64, 6), u1 in 0.1..30.0f64, du1 in -10.0..10.0f64) {
            let q = quad().core_state(&x, &[u1, du1]).unwrap();
            let (s, c) = x[2].sin_cos();
            let a = [-u1 * s, u1 * c];
            let da = [-du1 * s - u1 * x[5] * c, du1 * c - u1 * x[5] * s];
            let ddx = a[0] + 0.1 * (2.0 - x[3]);
            let ddy = a[1] + 0.1 * (0.0 - x[4]) - 9.81;
            let want = [x[0], x[1], x[3], x[4], ddx, ddy, da[0] - 0.1 * ddx, da[1] - 0.1 * ddy];
            for i in 0..8 {
                let tol = 1e-12 * (1.0 + want[i].abs());
                prop_assert!(q[i].lo - tol <= want[i] && want[i] <= q[i].hi + tol, "{} {:?} {}", i, q[i], want[i]);
                prop_assert!(q[i].hi - q[i].lo < 1e-11, "{} {:?}", i, q[i]);
            }
        }
    }
}
