//! The car's input band (kinematic bicycle, DESIGN.md §3, issue 21): on `q = (X, Y, Ẋ, Ẏ)`,
//! `ω = (Ẍ, Ÿ)`, with the speed `s = ‖(Ẋ, Ẏ)‖`, three components —
//!
//! * the speed band `v_min ≤ s ≤ v_max` (regularity, DESIGN.md §2 condition 4: `v_min > 0`
//!   keeps the flat maps smooth along the whole tube);
//! * the acceleration `a = (Ẋ ω0 + Ẏ ω1)/s ∈ [a_lo, a_hi]`;
//! * the steering `tan δ = L (Ẋ ω1 − Ẏ ω0)/s³ ∈ [tan δ_lo, tan δ_hi]` (`tan` is increasing on
//!   `(−π/2, π/2)`, so this is `δ ∈ [δ_lo, δ_hi]`).
//!
//! `|∂a/∂ω| = 1` and `|∂ tan δ/∂ω| = L/s²`, so the SDP's budget
//! ([`super::FlatBand::omega_budget`]) is `min(½ slack(a), ½ slack(tan δ) · s²/L)`; the speed
//! does not depend on `ω` and binds only through the tube box.
//!
//! Over the tube box, `a` and `tan δ` are also enclosed by a **polar form** ([`polar`], the
//! band's [`FlatBand::polar`]), intersected with the naive and centred ones: with
//! `v = (Ẋ, Ẏ) = s v̂`, `a = v̂ · ω` and `tan δ = L (v̂ × ω)/s²`. Over the velocity box (not
//! meeting 0) `v̂` ranges over the arc between the box's two angularly extreme corners; for
//! the fixed `ω*` the functions `v̂ · ω*` and `v̂ × ω*` are extremal on the arc at its ends or
//! equal `±‖ω*‖` where the maximising (minimising) direction lies inside it; the feedback adds
//! at most `‖K e‖ ≤ r σ_u` to either. `a` then no longer pays for the speed's range at all,
//! and neither pays for the box `ω* ± r σ_u` around the disk that holds `ω`.

use playsafe_plants::Car;

use super::{Component, FlatBand, Iv, Num};

/// The car's band: speed, acceleration and `tan δ`.
#[derive(Clone, Debug, PartialEq)]
pub struct CarBand {
    wheelbase: f64,
    components: [Component; 3],
}

impl CarBand {
    /// The band of the speed band of `car` and the box `lower ≤ (a, δ) ≤ upper`
    /// (`−π/2 < δ_lo < δ_hi < π/2`).
    pub fn new(car: Car, lower: [f64; 2], upper: [f64; 2]) -> Result<Self, String> {
        let [v_min, v_max] = car.speed;
        let half_pi = std::f64::consts::FRAC_PI_2;
        if !(0.0 < v_min && v_min < v_max && car.wheelbase > 0.0) {
            return Err(format!(
                "the car needs a wheelbase L > 0 and a speed band 0 < v_min < v_max, not L = {}, \
                 {:?}",
                car.wheelbase, car.speed
            ));
        }
        if !(lower[0] < upper[0]
            && -half_pi < lower[1]
            && lower[1] < upper[1]
            && upper[1] < half_pi)
        {
            return Err(format!(
                "the car's input box {lower:?}–{upper:?} needs a_lo < a_hi and \
                 −π/2 < δ_lo < δ_hi < π/2"
            ));
        }
        let (tan_lo, tan_hi) = (lower[1].tan(), upper[1].tan());
        Ok(Self {
            wheelbase: car.wheelbase,
            components: [
                Component {
                    name: "speed v",
                    unit: "m/s",
                    band: Iv::new(v_min, v_max),
                    stated: format!("the speed band [{v_min}, {v_max}] m/s"),
                },
                Component {
                    name: "acceleration a",
                    unit: "m/s²",
                    band: Iv::new(lower[0], upper[0]),
                    stated: format!("[{}, {}] m/s²", lower[0], upper[0]),
                },
                Component {
                    name: "steering tan δ",
                    unit: "",
                    band: Iv::new(tan_lo, tan_hi),
                    stated: format!(
                        "[{tan_lo:.4}, {tan_hi:.4}] (δ ∈ [{}, {}] rad)",
                        lower[1], upper[1]
                    ),
                },
            ],
        })
    }
}

impl FlatBand<6> for CarBand {
    const N: usize = 4;
    const SINGULAR: &'static str = "zero speed";

    fn components(&self) -> &[Component] {
        &self.components
    }

    /// `s = √(Ẋ² + Ẏ²)`, `a = (Ẋ ω0 + Ẏ ω1)/s`, `tan δ = L (Ẋ ω1 − Ẏ ω0)/(s² s)`.
    fn eval<T: Num>(&self, q: &[T], w: &[T]) -> Option<Vec<T>> {
        let s2 = q[2].sq() + q[3].sq();
        let s = s2.sqrt_pos()?;
        let a = (q[2] * w[0] + q[3] * w[1]).div_pos(s)?;
        let tan_delta = (q[2] * w[1] - q[3] * w[0])
            .div_pos(s2 * s)?
            .scale(self.wheelbase);
        Some(vec![s, a, tan_delta])
    }

    /// The polar form of `a` and `tan δ` ([`polar`]); the speed has none.
    fn polar(&self, b: &[Iv], w: &[f64], g: f64) -> Vec<Option<Iv>> {
        match polar(self.wheelbase, [b[2], b[3]], [w[0], w[1]], g) {
            Some([a, tan_delta]) => vec![None, Some(a), Some(tan_delta)],
            None => vec![None; 3],
        }
    }
}

/// The polar enclosures of `(a, tan δ)` (module doc) for the velocity `v` in the box `vb` and
/// `ω = w + d`, `‖d‖₂ ≤ g`, wheelbase `l`; `None` where the box meets 0 or a bound is not
/// finite. f64, rounding to nearest; a direction within `10⁻⁹` (relative) of the arc's ends
/// counts as inside it, which only widens the enclosure.
pub fn polar(l: f64, vb: [Iv; 2], w: [f64; 2], g: f64) -> Option<[Iv; 2]> {
    let finite = vb
        .iter()
        .all(|b| b.lo.is_finite() && b.hi.is_finite() && b.lo <= b.hi)
        && w.iter().all(|x| x.is_finite())
        && g.is_finite()
        && g >= 0.0;
    let [x, y] = vb;
    if !finite || (x.contains(0.0) && y.contains(0.0)) {
        return None;
    }
    let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
    let norm = |u: [f64; 2]| u[0].hypot(u[1]);
    // The directions of a box that does not meet 0 span less than π, ordered by `cross`.
    let corners = [[x.lo, y.lo], [x.lo, y.hi], [x.hi, y.lo], [x.hi, y.hi]];
    let (mut first, mut last) = (corners[0], corners[0]);
    for c in corners {
        if cross(first, c) < 0.0 {
            first = c;
        }
        if cross(last, c) > 0.0 {
            last = c;
        }
    }
    let inside = |d: [f64; 2]| {
        let tol = 1e-9 * norm(d);
        cross(first, d) >= -tol * norm(first) && cross(d, last) >= -tol * norm(last)
    };
    let ends = [first, last].map(|c| [c[0] / norm(c), c[1] / norm(c)]);
    let wn = norm(w);
    // The range over the arc of `f(v̂)`, whose maximum on the circle is `‖w‖` at `v̂ ∥ top`
    // and minimum `−‖w‖` at `−top`, then `± g`.
    let range = |f: &dyn Fn([f64; 2]) -> f64, top: [f64; 2]| {
        let [p, q] = ends.map(f);
        if !(p.is_finite() && q.is_finite()) {
            return Iv::pt(f64::NAN);
        }
        let hi = if inside(top) { wn } else { p.max(q) };
        let lo = if inside([-top[0], -top[1]]) {
            -wn
        } else {
            p.min(q)
        };
        Iv::new(lo - g, hi + g)
    };
    let a = range(&|u| u[0] * w[0] + u[1] * w[1], w);
    let c = range(&|u| u[0] * w[1] - u[1] * w[0], [w[1], -w[0]]);
    let s2 = x.sq() + y.sq();
    let tan_delta = c.div_pos(s2)?.scale(l);
    let ok = |b: Iv| b.lo.is_finite() && b.hi.is_finite();
    (ok(a) && ok(tan_delta)).then_some([a, tan_delta])
}

#[cfg(test)]
mod tests {
    use super::super::{enclose, largest_r0, TubeBounds};
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use playsafe_flat::{LinearCore, Nominal, Zoh};
    use proptest::prelude::*;

    fn car() -> Car {
        Car {
            wheelbase: 0.5,
            speed: [0.5, 2.0],
        }
    }

    fn band() -> CarBand {
        CarBand::new(car(), [-1.0, -0.5], [1.0, 0.5]).unwrap()
    }

    fn core() -> LinearCore {
        LinearCore::for_plant(&playsafe_plants::PlantModel::Car(car()))
    }

    /// A nominal at constant speed `v` along +X, steering with lateral acceleration `lat`.
    fn straight(v: f64, lat: f64, steps: usize) -> Nominal {
        let zoh = Zoh::new(&core(), 0.02);
        let q0 = DVector::from_vec(vec![0.0, 0.0, v, 0.0]);
        Nominal::propagate(&zoh, q0, vec![DVector::from_vec(vec![0.0, lat]); steps])
    }

    proptest! {
        /// The enclosure (naive ∩ centred through `K`) contains `(s, a, tan δ)` of the plant's
        /// own `Υ` at random points `q = q̄ + e`, `ω = ω* + K e` of the tube box.
        #[test]
        fn the_enclosure_contains_point_values(
            c in proptest::collection::vec(-1.0..1.0f64, 4),
            speed in 0.6..1.9f64,
            heading in -3.1..3.1f64,
            wc in proptest::collection::vec(-1.0..1.0f64, 2),
            widths in proptest::collection::vec(0.0..0.05f64, 4),
            radii in proptest::collection::vec(0.0..0.05f64, 4),
            k in proptest::collection::vec(-3.0..3.0f64, 8),
            samples in proptest::collection::vec(0.0..1.0f64, 8 * 20),
        ) {
            let (b, p) = (band(), car());
            let centre = [c[0], c[1], speed * heading.cos(), speed * heading.sin()];
            let qb: Vec<Iv> = (0..4).map(|i| Iv::around(centre[i], widths[i])).collect();
            let k = DMatrix::from_row_slice(2, 4, &k);
            // |(K e)_j| ≤ Σ_i |K_ji| e_i: ‖K e‖₂ ≤ g, the disk (and box) that cover every e of
            // the box.
            let g = (0..2)
                .map(|j| (0..4).map(|i| k[(j, i)].abs() * radii[i]).sum::<f64>().powi(2))
                .sum::<f64>()
                .sqrt();
            let f = enclose(&b, &qb, &radii, &wc, g, &k).unwrap();
            for s in samples.chunks(8) {
                let e = DVector::from_iterator(4, (0..4).map(|i| radii[i] * (2.0 * s[i] - 1.0)));
                let q = DVector::from_iterator(
                    4,
                    (0..4).map(|i| qb[i].lo + qb[i].width() * s[4 + i] + e[i]),
                );
                let w = DVector::from_vec(wc.clone()) + &k * &e;
                let u = p.upsilon(&q, &w).unwrap();
                let v = [q[2].hypot(q[3]), u[0], u[1].tan()];
                for (f, v) in f.iter().zip(v) {
                    let t = f.tight();
                    prop_assert!(t.lo - 1e-12 <= v && v <= t.hi + 1e-12, "{v} ∉ {t:?}");
                }
            }
        }
    }

    /// A velocity box of half-widths `wid` around speed `speed` at `heading`.
    fn vbox(speed: f64, heading: f64, wid: [f64; 2]) -> [Iv; 2] {
        let c = [speed * heading.cos(), speed * heading.sin()];
        [Iv::around(c[0], wid[0]), Iv::around(c[1], wid[1])]
    }

    /// The naive enclosures of `(a, tan δ)` over the velocity box and `w ± g`.
    fn naive(vb: [Iv; 2], w: [f64; 2], g: f64) -> [Iv; 2] {
        let q = [Iv::pt(0.0), Iv::pt(0.0), vb[0], vb[1]];
        let f = band()
            .eval(&q, &[Iv::around(w[0], g), Iv::around(w[1], g)])
            .unwrap();
        [f[1], f[2]]
    }

    proptest! {
        /// The polar form contains `a` and `tan δ` of the plant's `Υ` at random points: `v` in
        /// a box that does not meet 0 (any heading, corners included), `ω` in the disk
        /// `‖ω − w‖ ≤ g`.
        #[test]
        fn the_polar_form_contains_point_values(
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
            let [a, tan] = polar(0.5, vb, [w[0], w[1]], g).unwrap();
            let v = [0, 1].map(|i| vb[i].lo + t[i] * vb[i].width());
            let d = rad * g * (1.0 - 1e-12);
            let q = DVector::from_vec(vec![0.0, 0.0, v[0], v[1]]);
            let om = DVector::from_vec(vec![w[0] + d * dir.cos(), w[1] + d * dir.sin()]);
            let u = car().upsilon(&q, &om).unwrap();
            let tol = |x: f64| 1e-12 * (1.0 + x.abs());
            prop_assert!(a.lo - tol(u[0]) <= u[0] && u[0] <= a.hi + tol(u[0]), "{:?} ∌ {}", a, u[0]);
            let td = u[1].tan();
            prop_assert!(tan.lo - tol(td) <= td && td <= tan.hi + tol(td), "{:?} ∌ {}", tan, td);
        }

        /// On typical tube boxes (speed ≥ 0.5, the box small beside it) the polar form is at
        /// least as tight as the naive one over `w ± g` (which contains the disk).
        #[test]
        fn the_polar_form_is_at_least_as_tight_as_the_naive_one(
            speed in 0.5..2.5f64,
            heading in -3.2..3.2f64,
            wid in proptest::collection::vec(0.0..0.1f64, 2),
            w in proptest::collection::vec(-2.0..2.0f64, 2),
            g in 0.0..0.5f64,
        ) {
            let vb = vbox(speed, heading, [wid[0], wid[1]]);
            let p = polar(0.5, vb, [w[0], w[1]], g).unwrap();
            let n = naive(vb, [w[0], w[1]], g);
            for l in 0..2 {
                prop_assert!(p[l].width() <= n[l].width() + 1e-12, "{}: {:?} vs naive {:?}", l, p[l], n[l]);
            }
        }
    }

    /// Boxes that meet 0 or have non-finite or reversed bounds, and non-finite or negative
    /// `ω` data, have no polar form (and `enclose` none at all where the box meets 0).
    #[test]
    fn hostile_boxes_have_no_polar_form() {
        let (nan, inf) = (f64::NAN, f64::INFINITY);
        let ok = [Iv::new(0.9, 1.1), Iv::new(-0.1, 0.1)];
        for (vb, w, g) in [
            ([Iv::sym(0.1), Iv::sym(0.1)], [0.0, 1.0], 0.1),
            ([Iv::new(0.0, 0.1), Iv::new(0.0, 0.1)], [0.0, 1.0], 0.1),
            ([Iv::pt(0.0), Iv::pt(0.0)], [0.0, 0.0], 0.0),
            ([Iv::new(nan, 1.1), ok[1]], [0.0, 1.0], 0.1),
            ([ok[0], Iv::new(-0.1, nan)], [0.0, 1.0], 0.1),
            ([Iv::new(0.9, inf), ok[1]], [0.0, 1.0], 0.1),
            ([Iv::new(1.1, 0.9), ok[1]], [0.0, 1.0], 0.1),
            (ok, [nan, 1.0], 0.1),
            (ok, [0.0, inf], 0.1),
            (ok, [0.0, 1.0], nan),
            (ok, [0.0, 1.0], -0.1),
            (
                [Iv::new(1e-300, 2e-300), Iv::new(1e-300, 2e-300)],
                [0.0, 1.0],
                0.1,
            ),
        ] {
            assert!(polar(0.5, vb, w, g).is_none(), "{vb:?} {w:?} {g}");
        }
        let qb = [Iv::pt(0.0), Iv::pt(0.0), Iv::sym(0.1), Iv::pt(0.0)];
        let k = DMatrix::zeros(2, 4);
        assert!(enclose(&band(), &qb, &[0.0; 4], &[0.0, 1.0], 0.1, &k).is_none());
        let qb = [Iv::pt(0.0), Iv::pt(0.0), Iv::new(0.9, 1.1), Iv::pt(0.0)];
        let f = enclose(&band(), &qb, &[0.0; 4], &[0.0, 1.0], 0.1, &k).unwrap();
        assert!(f[0].polar.is_none() && f[1].polar.is_some() && f[2].polar.is_some());
    }

    /// The mean-value form through `K` is never looser than the naive one after the
    /// intersection, and strictly tighter (alone) for `a` and `tan δ` on small boxes whose ω
    /// half-width is what `K` implies (a real tube's `r σ_u` is smaller, which favours the
    /// naive form).
    #[test]
    fn the_centred_form_is_tighter_on_small_boxes() {
        let b = band();
        let k: DMatrix<f64> =
            DMatrix::from_row_slice(2, 4, &[-1.0, 0.2, -1.5, 0.1, 0.3, -1.0, 0.2, -1.5]);
        for scale in [1e-1, 1e-2, 1e-3] {
            let qb: Vec<Iv> = [0.3, -0.2, 1.1, 0.4]
                .iter()
                .map(|&c| Iv::around(c, 0.1 * scale))
                .collect();
            let e = [scale; 4];
            // The ω half-width that the K-coupling alone implies, max_j Σ_i |K_ji| e_i.
            let g = (0..2)
                .map(|j| (0..4).map(|i| k[(j, i)].abs() * e[i]).sum::<f64>())
                .fold(0.0, f64::max);
            let f = enclose(&b, &qb, &e, &[0.2, -0.3], g, &k).unwrap();
            for (i, f) in f.iter().enumerate() {
                assert!(f.tight().within(f.naive), "{i}: {f:?}");
                if i > 0 && scale <= 1e-2 {
                    assert!(f.centred.width() < f.naive.width(), "{i} at {scale}: {f:?}");
                }
            }
        }
    }

    /// The budget is `min(½ slack(a), ½ slack(tan δ) · s²/L)` over the step's two ends.
    #[test]
    fn the_budget_is_the_omega_share_of_the_slack() {
        let b = band();
        let q = DVector::from_vec(vec![0.0, 0.0, 1.2, 0.0]);
        // a = 0.3, tan δ = L · 0.2 / 1.2² ≈ 0.0694.
        let w = DVector::from_vec(vec![0.3, 0.2]);
        let slack_a: f64 = 1.0 - 0.3;
        let tan = 0.5 * 0.2 / 1.44;
        let slack_tan = 0.5f64.tan() - tan;
        let want = (0.5 * slack_a).min(0.5 * slack_tan * 1.44 / 0.5);
        let got = b.omega_budget([&q, &q], &w).unwrap();
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        // A tight turn at the slower end binds.
        let slow = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.6]);
        let w = DVector::from_vec(vec![-0.3, 0.0]);
        let tan = 0.5 * 0.6 * 0.3 / 0.6f64.powi(3);
        let want = 0.5 * (0.5f64.tan() - tan) * 0.36 / 0.5;
        let got = b.omega_budget([&q, &slow], &w).unwrap();
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }

    /// A nominal below the speed band, or steering beyond δ_hi, fails by name; over the tube
    /// the error names the step, the time and the band.
    #[test]
    fn a_slow_or_sharp_nominal_fails_by_name() {
        let b = band();
        let slow = straight(0.4, 0.0, 5);
        let err = b
            .omega_budget([&slow.q[0], &slow.q[1]], &slow.omega[0])
            .unwrap_err();
        assert!(
            err.starts_with("speed v = 0.4000 m/s outside the speed band [0.5, 2] m/s"),
            "{err}"
        );
        // tan δ = L · lat / v² = 0.5 · 0.6 / 0.25 = 1.2 > tan 0.5.
        let sharp = straight(0.5 + 1e-3, 0.6, 5);
        let err = b
            .omega_budget([&sharp.q[0], &sharp.q[1]], &sharp.omega[0])
            .unwrap_err();
        assert!(err.starts_with("steering tan δ = 1.1"), "{err}");
        let sigma_q = [0.1; 4];
        let k = DMatrix::zeros(2, 4);
        let tube = TubeBounds {
            alpha: 0.0,
            k: &k,
            sigma_q: &sigma_q,
            conditioning: &[],
            sigma_u: 0.1,
            goal_step: 5,
        };
        let err = largest_r0(&b, &core(), &slow, &tube, 1.0).unwrap_err();
        assert!(
            err.contains("speed v ∈ [0.4000, 0.4000] m/s leaves the speed band [0.5, 2] m/s")
                && err.contains("at step 0 (t = 0.00 s)"),
            "{err}"
        );
        // Speeding up towards v_max = 2 (shrunk by 0.1 % of the band: 1.9985): steps 0 and 1
        // sweep [1.990, 1.994] and [1.994, 1.998], step 2 [1.998, 2.002].
        let zoh = Zoh::new(&core(), 0.02);
        let q0 = DVector::from_vec(vec![0.0, 0.0, 1.99, 0.0]);
        let fast = Nominal::propagate(&zoh, q0, vec![DVector::from_vec(vec![0.2, 0.0]); 5]);
        let err = largest_r0(&b, &core(), &fast, &tube, 1.0).unwrap_err();
        assert!(
            err.contains("leaves the speed band") && err.contains("at step 2 (t = 0.04 s)"),
            "{err}"
        );
        // The steering band binds a tube around a turn well inside it.
        let turn = straight(1.0, 0.5, 5);
        let r = largest_r0(&b, &core(), &turn, &tube, 100.0).unwrap();
        let err = super::super::tube_inputs(&b, &core(), &turn, &tube, r * 1.01).unwrap_err();
        assert!(err.contains("∈") && err.contains("at step"), "{err}");
    }
}
