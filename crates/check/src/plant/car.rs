//! The car, a kinematic bicycle made linear by flatness (DESIGN.md §3): state
//! `x = (X, Y, θ, v)`, input `u = (a, δ)`, `Ẋ = v cos θ`, `Ẏ = v sin θ`, `θ̇ = v tan δ / L`,
//! `v̇ = a`. Flat output `(X, Y)`; core `q = (X, Y, Ẋ, Ẏ)`, `ω = (Ẍ, Ÿ)` (a double integrator
//! per axis). Its start `q = T(x) = (X, Y, v cos θ, v sin θ)` is enclosed with interval
//! `sin`/`cos`; its bands — speed `s = ‖(q2, q3)‖`, `a = (q2 ω0 + q3 ω1)/s`,
//! `tan δ = L (q2 ω1 − q3 ω0)/s³` — are written over [`Num`] for the tube's centred form.
//!
//! [`Car::polar`] is a third enclosure of `a` and `tan δ`, intersected with the naive and
//! centred ones: with `v = (q2, q3) = s v̂`, `a = v̂ · ω` and `tan δ = L (v̂ × ω)/s²`. Over the
//! velocity box (not meeting 0) the direction `v̂` ranges over the arc between the box's two
//! angularly extreme corners (found by exact signs of cross products); `v̂ · ω*` and `v̂ × ω*`
//! over the arc are extremal at its ends or, where `±ω*` (resp. `ω*` turned by ∓90°) lies
//! inside it, equal `±‖ω*‖`; the feedback adds at most `‖ω − ω*‖ ≤ r σ_u` to either (the
//! disk of §2, not the box `ω* ± r σ_u`). `s²` is enclosed over the box independently of `v̂`.

use super::{pair, param, Band, Core, Flat, R};
use crate::dual::Num;
use crate::exact::D;
use crate::interval::{sin_cos, I, MAX_ANGLE};
use crate::offsets::Column;
use serde_json::{Map, Value};
use std::f64::consts::FRAC_PI_2;

/// The car's parameters: wheelbase `L > 0` and speed band `0 < v_min < v_max`.
#[derive(Clone, Copy, Debug)]
pub struct Car {
    /// `L` (m).
    pub wheelbase: f64,
    /// `[v_min, v_max]` (m/s): the flat map is singular at `v = 0`.
    pub speed: [f64; 2],
}

/// The car's core: `q0' = q2`, `q1' = q3`, `ω_j` entering row `2 + j`, `c = 0`,
/// `y = (q0, q1)`; only the positions may be varied, or with them the heading (`init.vary =
/// [0, 1, 2]`, module `heading`, which needs no `varyable` entry for `θ`).
pub fn core(p: &Map<String, Value>) -> R<Core> {
    let wheelbase = param(p, "wheelbase")?;
    let speed = p
        .get("speed")
        .and_then(Value::as_array)
        .and_then(|v| v.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
        .and_then(|v| pair(&v))
        .ok_or("plant parameter \"speed\" missing or not two numbers [v_min, v_max]")?;
    if !(wheelbase > 0.0 && wheelbase.is_finite() && 0.0 < speed[0] && speed[0] < speed[1]) {
        return Err(format!(
            "car needs wheelbase > 0 and speed = [v_min, v_max] with 0 < v_min < v_max (finite): wheelbase = {wheelbase}, speed = {speed:?}"
        ));
    }
    let mut a = vec![vec![0.0; 4]; 4];
    a[0][2] = 1.0;
    a[1][3] = 1.0;
    Ok(Core {
        kind: "car",
        n: 4,
        a,
        c: vec![0.0; 4],
        b: [2, 3],
        out: [0, 1],
        nx: 4,
        nz: 0,
        varyable: vec![Column::unit(0, 0), Column::unit(1, 1)],
        vary_rule: "two distinct plant coordinates among {0, 1} (the positions X, Y), or [0, 1, 2] (X, Y, theta: an Init over a heading, a 3-dimensional box)",
        flat: Some(Flat::Car(Car { wheelbase, speed })),
    })
}

/// The bands of the input box `lower = [a_lo, δ_lo]`, `upper = [a_hi, δ_hi]`
/// (`a_lo < 0 < a_hi`, `−π/2 < δ_lo < 0 < δ_hi < π/2`), after the speed band: `s` in
/// `[v_min, v_max]`, `a` in `[a_lo, a_hi]`, and `tan δ` in an inner enclosure of
/// `[tan δ_lo, tan δ_hi]` (tan increases on `(−π/2, π/2)`, so that bounds `δ`).
pub fn bands(car: &Car, lower: &[f64], upper: &[f64]) -> R<Vec<Band>> {
    let refuse = || {
        format!(
            "input box lower {lower:?}, upper {upper:?}: need [a_lo, δ_lo], [a_hi, δ_hi] with a_lo < 0 < a_hi and −π/2 < δ_lo < 0 < δ_hi < π/2"
        )
    };
    let ([a_lo, d_lo], [a_hi, d_hi]) = pair(lower).zip(pair(upper)).ok_or_else(refuse)?;
    if !(a_lo < 0.0
        && 0.0 < a_hi
        && -FRAC_PI_2 < d_lo
        && d_lo < 0.0
        && 0.0 < d_hi
        && d_hi < FRAC_PI_2)
    {
        return Err(refuse());
    }
    let tan = |d: f64| {
        sin_cos(I::pt(d))
            .map(|(s, c)| s / c)
            .filter(|t| !t.lo.is_nan())
            .ok_or_else(|| format!("steering bound δ = {d} too close to ±π/2 for the interval tan"))
    };
    let (t_lo, t_hi) = (tan(d_lo)?.hi, tan(d_hi)?.lo);
    Ok(vec![
        Band::new("speed s", car.speed[0], car.speed[1]),
        Band::new("acceleration a", a_lo, a_hi),
        Band {
            name: "steering tan δ",
            lo: t_lo,
            hi: t_hi,
            note: format!(" (inside tan of δ ∈ [{d_lo}, {d_hi}])"),
        },
    ])
}

impl Car {
    /// The banded components `(s, a, tan δ)` of the core state `q` (4 entries) and input
    /// `w = ω`. Over boxes: NaN bounds where the box reaches `s = 0`.
    pub fn band<T: Num>(&self, q: &[T], w: [T; 2]) -> [T; 3] {
        let s2 = q[2].sq() + q[3].sq();
        let s = s2.sqrt();
        let a = (q[2] * w[0] + q[3] * w[1]) / s;
        let tan = T::cst(self.wheelbase) * (q[2] * w[1] - q[3] * w[0]) / (s2 * s);
        [s, a, tan]
    }

    /// The polar enclosures of `(a, tan δ)` (module doc) over the velocity box `vb` with
    /// `ω = w + d`, `‖d‖₂ ≤ g`. `None` — no enclosure — for a box that meets 0 or a non-finite
    /// or reversed bound, or where the rounding leaves no finite result.
    pub fn polar(&self, vb: [I; 2], w: [f64; 2], g: f64) -> Option<[I; 2]> {
        let ok = |x: f64| x.is_finite();
        if !(vb.iter().all(|b| ok(b.lo) && ok(b.hi) && b.lo <= b.hi)
            && w.iter().all(|&x| ok(x))
            && ok(g)
            && g >= 0.0)
        {
            return None;
        }
        let [x, y] = vb;
        let meets0 = |b: I| b.lo <= 0.0 && 0.0 <= b.hi;
        if meets0(x) && meets0(y) {
            return None;
        }
        // `u × v ≥ 0` exactly: `v` is counter-clockwise of `u` (or on its line).
        let ccw = |u: [f64; 2], v: [f64; 2]| {
            let c = D::of(u[0])
                .mul(&D::of(v[1]))
                .sub(&D::of(u[1]).mul(&D::of(v[0])));
            D::of(0.0).le(&c)
        };
        // The box's directions span less than π: its corners are ordered by `ccw`; the arc
        // runs from the first to the last, and holds `d` iff `first ≤ d ≤ last`.
        let corners = [[x.lo, y.lo], [x.lo, y.hi], [x.hi, y.lo], [x.hi, y.hi]];
        let first = *corners
            .iter()
            .find(|&&u| corners.iter().all(|&c| ccw(u, c)))?;
        let last = *corners
            .iter()
            .find(|&&u| corners.iter().all(|&c| ccw(c, u)))?;
        let inside = |d: [f64; 2]| ccw(first, d) && ccw(d, last);
        let wi = w.map(I::pt);
        let norm = (wi[0].sq() + wi[1].sq()).sqrt().hi;
        let unit = |c: [f64; 2]| {
            let n = (I::pt(c[0]).sq() + I::pt(c[1]).sq()).sqrt();
            [I::pt(c[0]) / n, I::pt(c[1]) / n]
        };
        let ends = [unit(first), unit(last)];
        let finite = |b: &I| ok(b.lo) && ok(b.hi);
        if !ends.iter().flatten().all(finite) {
            return None;
        }
        // The range over the arc of `f(v̂)`, whose maximum on the circle is `‖w‖`, at `v̂ = top`,
        // and minimum `−‖w‖`, at `−top`.
        let range = |f: &dyn Fn([I; 2]) -> I, top: [f64; 2]| {
            let [p, q] = ends.map(f);
            if !(finite(&p) && finite(&q)) {
                return I::nan();
            }
            let hi = if inside(top) { norm } else { p.hi.max(q.hi) };
            let lo = if inside(top.map(|t| -t)) {
                -norm
            } else {
                p.lo.min(q.lo)
            };
            I::new(lo, hi) + I::new(-g, g)
        };
        let a = range(&|u| u[0] * wi[0] + u[1] * wi[1], w);
        let cross = range(&|u| u[0] * wi[1] - u[1] * wi[0], [w[1], -w[0]]);
        let s2 = x.sq() + y.sq();
        let tan = I::pt(self.wheelbase) * cross / s2;
        (s2.lo > 0.0 && finite(&a) && finite(&tan)).then_some([a, tan])
    }

    /// `T(x) = (X, Y, v cos θ, v sin θ)` for `x = (X, Y, θ, v)`, with `v` in the speed band
    /// and `|θ| ≤ 4`.
    pub fn core_state(&self, x: &[f64]) -> R<Vec<I>> {
        let [v_min, v_max] = self.speed;
        let v = x[3];
        if !(v > 0.0) {
            return Err(format!(
                "init: speed v = {v} must be positive (the car's flat map is singular at v = 0)"
            ));
        }
        if !(v_min <= v && v <= v_max) {
            return Err(format!(
                "init: speed v = {v} outside the speed band [{v_min}, {v_max}]"
            ));
        }
        let (s, c) = sin_cos(I::pt(x[2])).ok_or_else(|| {
            format!(
                "init: θ = {} outside |θ| ≤ {MAX_ANGLE} (interval sin/cos)",
                x[2]
            )
        })?;
        let v = I::pt(v);
        Ok(vec![I::pt(x[0]), I::pt(x[1]), v * c, v * s])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use serde_json::json;

    fn car() -> Car {
        Car {
            wheelbase: 0.5,
            speed: [0.5, 2.0],
        }
    }

    fn has(x: I, v: f64) -> bool {
        let tol = 1e-12 * (1.0 + v.abs());
        x.lo - tol <= v && v <= x.hi + tol
    }

    /// The maps in plain f64, as the spec states them.
    fn band_f64(q: [f64; 4], w: [f64; 2]) -> [f64; 3] {
        let s = q[2].hypot(q[3]);
        let a = (q[2] * w[0] + q[3] * w[1]) / s;
        [s, a, 0.5 * (q[2] * w[1] - q[3] * w[0]) / (s * s * s)]
    }

    #[test]
    fn the_core_and_its_parameters() {
        let c = core(
            json!({"kind": "car", "wheelbase": 0.5, "speed": [0.5, 2.0]})
                .as_object()
                .unwrap(),
        )
        .unwrap();
        assert_eq!((c.n, c.b, c.out, c.nx, c.nz), (4, [2, 3], [0, 1], 4, 0));
        assert_eq!(c.a[0][2] + c.a[1][3], 2.0);
        assert_eq!(c.a.iter().flatten().filter(|x| **x != 0.0).count(), 2);
        assert_eq!(
            [0, 1, 2].map(|i| c.vary_column(i).map(Column::lead)),
            [Some(0), Some(1), None]
        );
        for (wheelbase, speed, words) in [
            (json!(0.0), json!([0.5, 2.0]), "wheelbase > 0"),
            (json!(-1.0), json!([0.5, 2.0]), "wheelbase > 0"),
            (json!(0.5), json!([0.0, 2.0]), "0 < v_min < v_max"),
            (json!(0.5), json!([-1.0, 2.0]), "0 < v_min < v_max"),
            (json!(0.5), json!([2.0, 2.0]), "0 < v_min < v_max"),
            (json!(0.5), json!([2.0, 1.0]), "0 < v_min < v_max"),
            (
                json!(0.5),
                json!([1.0]),
                "\"speed\" missing or not two numbers",
            ),
            (json!(0.5), json!("fast"), "\"speed\" missing"),
            (json!("long"), json!([0.5, 2.0]), "\"wheelbase\" missing"),
        ] {
            let p = json!({"kind": "car", "wheelbase": wheelbase, "speed": speed});
            let e = core(p.as_object().unwrap()).err().unwrap();
            assert!(e.contains(words), "{e}");
        }
    }

    #[test]
    fn the_bands_of_the_input_box() {
        let b = bands(&car(), &[-1.0, -0.5], &[1.0, 0.5]).unwrap();
        assert_eq!((b[0].lo, b[0].hi, b[1].lo, b[1].hi), (0.5, 2.0, -1.0, 1.0));
        // An inner enclosure of [tan(−0.5), tan(0.5)], tight.
        let t = 0.5f64.tan();
        assert!(-t <= b[2].lo && b[2].hi <= t && b[2].hi > t - 1e-15 && b[2].lo < -t + 1e-15);
        for (lo, hi) in [
            ([0.0, -0.5], [1.0, 0.5]),
            ([-1.0, -0.5], [0.0, 0.5]),
            ([-1.0, 0.0], [1.0, 0.5]),
            ([-1.0, -0.5], [1.0, 0.0]),
            ([-1.0, -0.5], [1.0, FRAC_PI_2]),
            ([-1.0, -2.0], [1.0, 0.5]),
            ([1.0, -0.5], [-1.0, 0.5]),
        ] {
            let e = bands(&car(), &lo, &hi).err().unwrap();
            assert!(
                e.contains("a_lo < 0 < a_hi and −π/2 < δ_lo < 0 < δ_hi < π/2"),
                "{e}"
            );
        }
        assert!(bands(&car(), &[-1.0], &[1.0]).is_err());
        assert!(bands(&car(), &[-1.0, -0.5, 0.0], &[1.0, 0.5, 1.0]).is_err());
        // Near π/2: tan 1.57 ≈ 1256 is enclosed; an ulp below π/2, the interval cos reaches 0.
        let b = bands(&car(), &[-1.0, -0.5], &[1.0, 1.57]).unwrap();
        assert!(b[2].hi <= 1.57f64.tan() && b[2].hi > 1255.0, "{}", b[2].hi);
        let e = bands(&car(), &[-1.0, -0.5], &[1.0, FRAC_PI_2.next_down()]).err();
        assert!(e.unwrap().contains("too close to ±π/2"));
    }

    #[test]
    fn the_start_encloses_t_of_x() {
        for (th, v) in [
            (0.0, 1.0),
            (0.3, 0.5),
            (-3.0, 2.0),
            (std::f64::consts::PI, 1.25),
        ] {
            let q = car().core_state(&[1.5, -2.0, th, v]).unwrap();
            assert_eq!((q[0], q[1]), (I::pt(1.5), I::pt(-2.0)));
            let want = [v * th.cos(), v * th.sin()];
            for j in 0..2 {
                let x = q[2 + j];
                assert!(
                    has(x, want[j]) && x.hi - x.lo < 1e-12,
                    "{th} {v}: {x:?} {want:?}"
                );
            }
        }
        for (th, v, words) in [
            (0.0, 0.0, "v = 0 must be positive"),
            (0.0, -1.0, "must be positive"),
            (0.0, 0.4, "v = 0.4 outside the speed band [0.5, 2]"),
            (0.0, 2.5, "outside the speed band"),
            (4.5, 1.0, "θ = 4.5 outside |θ| ≤ 4"),
        ] {
            let e = car().core_state(&[0.0, 0.0, th, v]).err().unwrap();
            assert!(e.contains(words), "{e}");
        }
    }

    /// A velocity box of half-widths `wid` around speed `speed` at `heading`, and the naive
    /// enclosures of `(a, tan δ)` over it with the box `w ± g` (what the polar form refines).
    fn vbox(speed: f64, heading: f64, wid: [f64; 2]) -> [I; 2] {
        let c = [speed * heading.cos(), speed * heading.sin()];
        [0, 1].map(|i| I::new(c[i] - wid[i], c[i] + wid[i]))
    }

    fn naive(vb: [I; 2], w: [f64; 2], g: f64) -> [I; 2] {
        let q = [I::pt(0.0), I::pt(0.0), vb[0], vb[1]];
        let [_, a, tan] = car().band(&q, w.map(|x| I::pt(x) + I::new(-g, g)));
        [a, tan]
    }

    /// Boxes that meet 0, or with NaN, infinite or reversed bounds, and NaN, infinite or
    /// negative ω data, have no polar enclosure; a huge box has none or a finite one.
    #[test]
    fn hostile_boxes_have_no_polar_enclosure() {
        let (nan, inf) = (f64::NAN, f64::INFINITY);
        let ok = [I::new(0.9, 1.1), I::new(-0.1, 0.1)];
        for (vb, w, g) in [
            ([I::new(-0.1, 0.1), I::new(-0.1, 0.1)], [0.0, 1.0], 0.1),
            ([I::new(0.0, 0.1), I::new(0.0, 0.1)], [0.0, 1.0], 0.1),
            ([I::new(-0.1, 0.0), I::new(0.0, 0.0)], [0.0, 1.0], 0.1),
            ([I::pt(0.0), I::pt(0.0)], [0.0, 0.0], 0.0),
            ([I::new(nan, 1.1), ok[1]], [0.0, 1.0], 0.1),
            ([ok[0], I::new(-0.1, nan)], [0.0, 1.0], 0.1),
            ([I::nan(), I::nan()], [0.0, 1.0], 0.1),
            ([I::new(0.9, inf), ok[1]], [0.0, 1.0], 0.1),
            ([I::new(-inf, -0.9), ok[1]], [0.0, 1.0], 0.1),
            ([I::new(1.1, 0.9), ok[1]], [0.0, 1.0], 0.1),
            (ok, [nan, 1.0], 0.1),
            (ok, [0.0, inf], 0.1),
            (ok, [0.0, 1.0], nan),
            (ok, [0.0, 1.0], -0.1),
            (ok, [0.0, 1.0], inf),
            // Tiny corners: the squares underflow, so there is no positive s².
            (
                [I::new(1e-300, 2e-300), I::new(1e-300, 2e-300)],
                [0.0, 1.0],
                0.1,
            ),
        ] {
            assert!(car().polar(vb, w, g).is_none(), "{vb:?} {w:?} {g}");
        }
        if let Some(u) = car().polar([I::new(1e300, 1e301), ok[1]], [1e300, 1e300], 1e300) {
            assert!(u.iter().all(|x| x.lo.is_finite() && x.hi.is_finite()));
        }
        assert!(car().polar(ok, [0.0, 1.0], 0.1).is_some());
    }

    proptest! {
        /// The polar form contains `a` and `tan δ` at random points: `v` in a box that does
        /// not meet 0 (any heading, corners included) and `ω` in the disk `‖ω − w‖ ≤ g`.
        #[test]
        fn the_polar_form_contains_its_points(
            speed in 0.3..3.0f64,
            heading in -3.2..3.2f64,
            wid in proptest::collection::vec(0.0..0.2f64, 2),
            w in proptest::collection::vec(-3.0..3.0f64, 2),
            g in prop_oneof![Just(0.0), 0.0..1.0f64],
            t in proptest::collection::vec(prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0f64], 2),
            dir in 0.0..6.3f64,
            rad in prop_oneof![Just(1.0), 0.0..=1.0f64],
        ) {
            let vb = vbox(speed, heading, [wid[0], wid[1]]);
            let [a, tan] = car().polar(vb, [w[0], w[1]], g).unwrap();
            let v = [0, 1].map(|i| vb[i].lo + t[i] * (vb[i].hi - vb[i].lo));
            let d = rad * g * (1.0 - 1e-12);
            let om = [w[0] + d * dir.cos(), w[1] + d * dir.sin()];
            let [_, wa, wt] = band_f64([0.0, 0.0, v[0], v[1]], om);
            prop_assert!(has(a, wa), "{:?} ∌ {}", a, wa);
            prop_assert!(has(tan, wt), "{:?} ∌ {}", tan, wt);
        }

        /// On typical tube boxes (speed ≥ 0.5, the box small beside it, `‖ω − w‖ ≤ g` for the
        /// naive form's `w ± g`) the polar form is at least as tight as the naive one.
        #[test]
        fn the_polar_form_is_at_least_as_tight_as_the_naive_one(
            speed in 0.5..2.5f64,
            heading in -3.2..3.2f64,
            wid in proptest::collection::vec(0.0..0.1f64, 2),
            w in proptest::collection::vec(-2.0..2.0f64, 2),
            g in 0.0..0.5f64,
        ) {
            let vb = vbox(speed, heading, [wid[0], wid[1]]);
            let p = car().polar(vb, [w[0], w[1]], g).unwrap();
            let n = naive(vb, [w[0], w[1]], g);
            for l in 0..2 {
                let tol = 1e-12 * (1.0 + n[l].hi.abs().max(n[l].lo.abs()));
                prop_assert!(p[l].hi - p[l].lo <= n[l].hi - n[l].lo + tol, "{}: {:?} vs naive {:?}", l, p[l], n[l]);
            }
        }

        #[test]
        fn the_band_boxes_contain_their_points(
            c in proptest::collection::vec(-3.0..3.0f64, 6),
            wid in proptest::collection::vec(0.0..0.3f64, 6),
            t in proptest::collection::vec(0.0..=1.0f64, 6),
        ) {
            // Keep the speed box away from 0: (q2, q3) in a box with q2 ≥ 0.5.
            let lo: Vec<f64> = (0..6).map(|i| if i == 2 { c[i].abs() + 0.5 } else { c[i] }).collect();
            let bx: Vec<I> = (0..4).map(|i| I::new(lo[i], lo[i] + wid[i])).collect();
            let wb = [I::new(lo[4], lo[4] + wid[4]), I::new(lo[5], lo[5] + wid[5])];
            let enc = car().band(&bx, wb);
            let pt: Vec<f64> = (0..6).map(|i| lo[i] + t[i] * wid[i]).collect();
            let want = band_f64([pt[0], pt[1], pt[2], pt[3]], [pt[4], pt[5]]);
            let at = car().band(&pt[..4].iter().map(|&x| I::pt(x)).collect::<Vec<_>>(), [I::pt(pt[4]), I::pt(pt[5])]);
            for l in 0..3 {
                prop_assert!(has(enc[l], want[l]), "{} {:?} ∌ {}", l, enc[l], want[l]);
                prop_assert!(has(at[l], want[l]) && at[l].hi - at[l].lo < 1e-12 * (1.0 + want[l].abs()));
            }
        }

        #[test]
        fn the_maps_invert_the_core_input_of_a_plant_input(
            th in -3.2..3.2f64, v in 0.5..2.0f64, a in -3.0..3.0f64, delta in -1.2..1.2f64,
        ) {
            // ω of (θ, v, a, δ) by the inverse map; then (s, a, tan δ) of (T(x), ω).
            let (s, c) = th.sin_cos();
            let k = v * v * delta.tan() / 0.5;
            let w = [a * c - k * s, a * s + k * c];
            let q = car().core_state(&[0.0, 0.0, th, v]).unwrap();
            let [sv, av, tv] = car().band(&q, [I::pt(w[0]), I::pt(w[1])]);
            let tol = |x: f64| 1e-12 * (1.0 + x.abs()) * (1.0 + k.abs());
            prop_assert!((sv.lo - v).abs() < tol(v) && (sv.hi - v).abs() < tol(v));
            prop_assert!(av.lo - tol(a) <= a && a <= av.hi + tol(a), "{:?} {}", av, a);
            let td = delta.tan();
            prop_assert!(tv.lo - tol(td) <= td && td <= tv.hi + tol(td), "{:?} {}", tv, td);
        }
    }
}
