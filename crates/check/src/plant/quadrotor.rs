//! The planar quadrotor (DESIGN.md §3, §2 conditions 3–4): its linear core (the 4-chain per
//! axis, interleaved), its parameters and input bands, and the outward-rounded enclosures of
//! `Ξ⁻¹` (core state of a plant state and the dynamic-extension state, with interval `sin`
//! and `cos`) and `Υ` (plant input of a core state and input, written over [`Num`] so that the
//! tube gets both its naive enclosure and its gradient).

use super::{pair, param, Band, Core, Flat, R};
use crate::dual::Num;
use crate::exact::D;
use crate::interval::{sin_cos, I, MAX_ANGLE};
use crate::offsets::Column;
use serde_json::{Map, Value};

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

/// The quadrotor: `q = (X, Y, Ẋ, Ẏ, Ẍ, Ÿ, X⃛, Y⃛)` (interleaved), `ω = η''''`, the chain
/// `q[i]' = q[i+2]`, `ω_j` entering row `6 + j`, `c = 0`, `y = (q0, q1)`.
pub fn core(p: &Map<String, Value>) -> R<Core> {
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
        varyable: columns(drag),
        vary_rule: "two, three or four distinct plant coordinates among {0, 1, 3, 4} (the positions X, Y and the velocities Xdot, Ydot; more than two over a box)",
        flat: Some(Flat::Quad(Quad {
            mass,
            gravity,
            drag,
            wind,
        })),
    })
}

/// The columns of `Π` (module `offsets`) for `x = (X, Y, θ, Ẋ, Ẏ, θ̇)`: `Ξ⁻¹` (see
/// [`Quad::core_state`]) copies `X, Y` into `q[0], q[1]` and `Ẋ, Ẏ` into `q[2], q[3]`, and
/// `Ẋ` enters no other coordinate but `Ẍ = a_x + μ(w_X − Ẋ)` and `X⃛ = a'_x − μẌ`, where
/// `a, a'` depend on `θ, θ̇, z` only: so `∂q/∂Ẋ = e_2 − μ e_4 + μ² e_6` for every state, and
/// `q` is affine in `Ẋ` with that slope (likewise `Ẏ` with `e_3 − μ e_5 + μ² e_7`). `θ` and
/// `θ̇` enter through `sin`/`cos` and products: they have no column.
fn columns(mu: f64) -> Vec<Column> {
    let velocity = |coord: usize, axis: usize| Column {
        coord,
        entries: vec![
            (2 + axis, D::of(1.0)),
            (4 + axis, D::of(-mu)),
            (6 + axis, D::of(mu).mul(&D::of(mu))),
        ],
    };
    vec![
        Column::unit(0, 0),
        Column::unit(1, 1),
        velocity(3, 0),
        velocity(4, 1),
    ]
}

/// The bands of the input box `lower = [l1, l2]`, `upper = [h1, h2]`: the thrust
/// `0 < l1 ≤ u1 ≤ h1` (its positive lower end keeps the flat map regular along the tube,
/// condition (C1)) and `l2 ≤ u2 ≤ h2`.
pub fn bands(lower: &[f64], upper: &[f64]) -> R<Vec<Band>> {
    match (pair(lower), pair(upper)) {
        (Some([l1, l2]), Some([h1, h2])) if 0.0 < l1 && l1 < h1 && l2 < h2 => Ok(vec![
            Band::new("thrust u1", l1, h1),
            Band::new("u2", l2, h2),
        ]),
        _ => Err(format!(
            "input box lower {lower:?}, upper {upper:?}: need [l1, l2], [h1, h2] with 0 < l1 < h1 (thrust u1) and l2 < h2 (u2)"
        )),
    }
}

impl Quad {
    /// The specific force `a` and its derivative `a'` of a core state `q` (8 entries).
    fn force<T: Num>(&self, q: &[T]) -> ([T; 2], [T; 2]) {
        let mu = T::cst(self.drag);
        let w = self.wind.map(T::cst);
        let a = [
            q[4] - mu * (w[0] - q[2]),
            q[5] - mu * (w[1] - q[3]) + T::cst(self.gravity),
        ];
        let da = [q[6] + mu * q[4], q[7] + mu * q[5]];
        (a, da)
    }

    /// `Υ`: the plant input `(u1, u2)` of the core state `q` (8 entries) and input `omega`:
    /// `u1 = m‖a‖`, `u2 = θ'' = (dnum − num·dn2/n2)/n2` with `n2 = a·a`,
    /// `num = a_x a'_y − a'_x a_y`, `dnum = a_x a''_y − a''_x a_y`, `dn2 = 2 a·a'`,
    /// `a'' = ω + μ (X⃛, Y⃛)`. Over boxes: NaN bounds where the box reaches `a = 0`.
    pub fn input<T: Num>(&self, q: &[T], omega: [T; 2]) -> [T; 2] {
        let (a, da) = self.force(q);
        let mu = T::cst(self.drag);
        let dda = [omega[0] + mu * q[6], omega[1] + mu * q[7]];
        let n2 = a[0].sq() + a[1].sq();
        let u1 = T::cst(self.mass) * n2.sqrt();
        let num = a[0] * da[1] - da[0] * a[1];
        let dnum = a[0] * dda[1] - dda[0] * a[1];
        let dn2 = T::cst(2.0) * (a[0] * da[0] + a[1] * da[1]);
        let u2 = (dnum - num * (dn2 / n2)) / n2;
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn contains(x: I, v: f64) -> bool {
        x.lo <= v && v <= x.hi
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

        /// `Π`'s columns are the slope of `Ξ⁻¹`: moving each varied coordinate by `δ` moves the
        /// enclosed core state by `δ` times its column, whatever the state and the drag.
        #[test]
        fn the_columns_are_the_slope_of_xi_inverse(
            x in proptest::collection::vec(-2.0..2.0f64, 6),
            u1 in 0.1..30.0f64,
            du1 in -10.0..10.0f64,
            delta in -3.0..3.0f64,
            mu in 0.0..2.0f64,
        ) {
            let quad = Quad { drag: mu, ..quad() };
            let cols = columns(mu);
            let z = [u1, du1];
            let q0 = quad.core_state(&x, &z).unwrap();
            for col in &cols {
                let mut xd = x.clone();
                xd[col.coord] += delta;
                let q1 = quad.core_state(&xd, &z).unwrap();
                for i in 0..8 {
                    let c = col.entries.iter().find(|e| e.0 == i).map_or(0.0, |e| e.1.approx());
                    let moved = q1[i].sub(q0[i]);
                    let want = c * delta;
                    let tol = 1e-11 * (1.0 + q0[i].hi.abs() + want.abs());
                    prop_assert!(moved.lo - tol <= want && want <= moved.hi + tol,
                        "coordinate {} row {}: moved {:?}, column says {}", col.coord, i, moved, want);
                }
            }
            prop_assert_eq!(cols.iter().map(|c| c.coord).collect::<Vec<_>>(), vec![0, 1, 3, 4]);
            prop_assert!(cols.iter().all(|c| c.entries[0].1.approx() == 1.0 && c.lead() == [0, 1, 2, 3][cols.iter().position(|d| d.coord == c.coord).unwrap()]));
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
