//! The planar quadrotor's input band (DESIGN.md §3, issue 6): `u = Υ(q, ω)`, the thrust
//! `u1 = m‖a(q)‖` and `u2 = θ''`, with the specific force `a = (Ẍ − μ (w_X − Ẋ),
//! Ÿ − μ (w_Y − Ẏ) + g)`. The scenario bounds them by a box, `l1 ≤ u1 ≤ h1` with `l1 > 0`
//! (which also keeps `Ξ` smooth along the whole tube) and `l2 ≤ u2 ≤ h2`.
//!
//! Only `u2` depends on `ω`: `∂u2/∂ω = (−a_y, a_x)/‖a‖²`, of norm `1/‖a‖`, so the SDP's budget
//! ([`super::FlatBand::omega_budget`]) is `½ · slack(u2) · ‖a‖`.

use playsafe_plants::Quadrotor2d;

use super::{Component, FlatBand, Iv, Num};

/// The quadrotor's band: `u1 ∈ [l1, h1]`, `u2 ∈ [l2, h2]`.
#[derive(Clone, Debug, PartialEq)]
pub struct QuadrotorBand {
    quad: Quadrotor2d,
    components: [Component; 2],
}

impl QuadrotorBand {
    /// The band of the box `lower ≤ (u1, u2) ≤ upper`; it needs a positive thrust floor.
    pub fn new(quad: Quadrotor2d, lower: &[f64], upper: &[f64]) -> Result<Self, String> {
        if !(lower.len() == 2 && upper.len() == 2) {
            return Err("the quadrotor needs a box input bound on (u1, u2)".into());
        }
        if !(lower[0] > 0.0 && lower[0] < upper[0] && lower[1] < upper[1]) {
            return Err(format!(
                "the quadrotor's input box {lower:?}–{upper:?} needs 0 < l1 < h1 and l2 < h2 \
                 (a positive thrust floor keeps the flat maps smooth)"
            ));
        }
        Ok(Self {
            quad,
            components: [
                Component {
                    name: "thrust u1",
                    unit: "N",
                    band: Iv::new(lower[0], upper[0]),
                    stated: format!("[{}, {}] N", lower[0], upper[0]),
                },
                Component {
                    name: "u2",
                    unit: "rad/s²",
                    band: Iv::new(lower[1], upper[1]),
                    stated: format!("[{}, {}] rad/s²", lower[1], upper[1]),
                },
            ],
        })
    }
}

impl FlatBand<10> for QuadrotorBand {
    const N: usize = 8;
    const SINGULAR: &'static str = "zero thrust";

    fn components(&self) -> &[Component] {
        &self.components
    }

    /// `u1 = m √(‖a‖²)` and, with `num = a × a'`, `u2 = (num' − num · (‖a‖²)'/‖a‖²) / ‖a‖²`
    /// (the checker's form, tighter than expanding over `‖a‖⁴`).
    fn eval<T: Num>(&self, q: &[T], w: &[T]) -> Option<Vec<T>> {
        let p = &self.quad;
        let mu = p.drag;
        let ax = q[4] + q[2].scale(mu) + T::cst(-mu * p.wind[0]);
        let ay = q[5] + q[3].scale(mu) + T::cst(p.gravity - mu * p.wind[1]);
        let dax = q[6] + q[4].scale(mu);
        let day = q[7] + q[5].scale(mu);
        let ddax = w[0] + q[6].scale(mu);
        let dday = w[1] + q[7].scale(mu);
        let n2 = ax.sq() + ay.sq();
        let u1 = n2.sqrt_pos()?.scale(p.mass);
        let num = ax * day - dax * ay;
        let dnum = ax * dday - ddax * ay;
        let dn2 = (ax * dax + ay * day).scale(2.0);
        let u2 = (dnum - num * dn2.div_pos(n2)?).div_pos(n2)?;
        Some(vec![u1, u2])
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{quad, uniform};
    use super::super::{enclose, largest_r0, tube_inputs, TubeBounds};
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use playsafe_flat::{LinearCore, Nominal, Zoh};

    fn band() -> QuadrotorBand {
        QuadrotorBand::new(quad(), &[1.962, -10.0], &[19.62, 10.0]).unwrap()
    }

    /// The interval `Υ` contains the point `Υ` at random points of its box.
    #[test]
    fn the_enclosure_contains_upsilon() {
        let (p, b) = (quad(), band());
        let mut rnd = uniform(7);
        for _ in 0..200 {
            let c: Vec<f64> = (0..8).map(|_| rnd()).collect();
            let wc = [3.0 * rnd(), 3.0 * rnd()];
            let qb: Vec<Iv> = c.iter().map(|&c| Iv::around(c, 0.05)).collect();
            let wb = [Iv::around(wc[0], 0.5), Iv::around(wc[1], 0.5)];
            let f = b.eval(&qb, &wb).unwrap();
            for _ in 0..20 {
                let q = DVector::from_iterator(8, c.iter().map(|v| v + 0.05 * rnd()));
                let w = DVector::from_vec(vec![wc[0] + 0.5 * rnd(), wc[1] + 0.5 * rnd()]);
                let (u, _) = p.upsilon(&q, &w).unwrap();
                assert!(f[0].lo - 1e-12 <= u[0] && u[0] <= f[0].hi + 1e-12);
                assert!(f[1].lo - 1e-12 <= u[1] && u[1] <= f[1].hi + 1e-12);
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
        let b = band().omega_budget([&q0, &q0], &w0).unwrap();
        let a = (0.2f64).hypot(9.81);
        assert!((b - 0.5 * 10.0 * a).abs() < 1e-12, "{b}");
        // A tube only in Ÿ (σ_q = e_5) moves a_y = g + Ÿ + …: the thrust floor 1.962 (shrunk by
        // 0.1 % of the band) binds at 1.01 r = 9.81 − 1.9797, r ≈ 7.75.
        let mut sigma_q = vec![0.0; 8];
        sigma_q[5] = 1.0;
        let k = DMatrix::zeros(2, 8);
        let tube = TubeBounds {
            alpha: 0.0,
            k: &k,
            sigma_q: &sigma_q,
            conditioning: &[],
            sigma_u: 0.0,
            goal_step: 10,
        };
        let r = largest_r0(&band(), &core, &nominal, &tube, 100.0).unwrap();
        assert!(r > 7.70 && r < 7.80, "{r}");
        let err = tube_inputs(&band(), &core, &nominal, &tube, r * 1.01).unwrap_err();
        assert!(err.contains("thrust"), "{err}");
        // The u2 band binds first when the ω box is wide.
        let tube = TubeBounds {
            sigma_u: 1000.0,
            ..tube
        };
        let err = tube_inputs(&band(), &core, &nominal, &tube, 1.0).unwrap_err();
        assert!(err.contains("u2 ∈"), "{err}");
    }

    /// A nominal outside the band fails with the component named.
    #[test]
    fn a_nominal_outside_the_band_is_named() {
        let q0 = DVector::zeros(8);
        let w = DVector::from_vec(vec![200.0, 0.0]);
        let err = band().omega_budget([&q0, &q0], &w).unwrap_err();
        assert!(err.starts_with("u2 = "), "{err}");
        let mut q = DVector::zeros(8);
        q[5] = 10.0; // a_y = 19.81: u1 above h1 = 19.62.
        let err = band()
            .omega_budget([&q0, &q], &DVector::zeros(2))
            .unwrap_err();
        assert!(err.starts_with("thrust u1 = 19.8"), "{err}");
    }

    /// The mean-value form through `K` contains `Υ` at random points `q = q̄ + e`,
    /// `ω = ω* + K e` of the tube box; after the intersection it is never looser than the
    /// naive enclosure, and on small boxes `u2`'s centred form alone is strictly tighter.
    #[test]
    fn the_centred_form_is_sound_and_tighter_on_small_boxes() {
        let (p, b) = (quad(), band());
        let mut rnd = uniform(11);
        for scale in [0.1, 1e-2, 1e-3] {
            for _ in 0..50 {
                let c: Vec<f64> = (0..8).map(|_| rnd()).collect();
                let wc = [3.0 * rnd(), 3.0 * rnd()];
                let k = DMatrix::from_fn(2, 8, |_, _| 5.0 * rnd());
                let qb: Vec<Iv> = c
                    .iter()
                    .map(|&c| Iv::around(c, 0.5 * scale * (1.0 + rnd())))
                    .collect();
                let e: Vec<f64> = (0..8).map(|_| scale * (1.0 + rnd())).collect();
                let g = (0..2)
                    .map(|j| (0..8).map(|i| k[(j, i)].abs() * e[i]).sum::<f64>())
                    .fold(0.0, f64::max);
                let f = enclose(&b, &qb, &e, &wc, g, &k).unwrap();
                for f in &f {
                    assert!(f.tight().within(f.naive), "{f:?}");
                }
                if scale <= 1e-2 {
                    assert!(
                        f[1].centred.width() < f[1].naive.width(),
                        "{scale}: {:?}",
                        f[1]
                    );
                }
                for _ in 0..20 {
                    let ev = DVector::from_iterator(8, e.iter().map(|e| e * rnd()));
                    let q = DVector::from_iterator(
                        8,
                        (0..8).map(|i| qb[i].mid() + 0.5 * qb[i].width() * rnd() + ev[i]),
                    );
                    let w = DVector::from_vec(wc.to_vec()) + &k * &ev;
                    let (u, _) = p.upsilon(&q, &w).unwrap();
                    for j in 0..2 {
                        let t = f[j].tight();
                        let tol = 1e-12 * (1.0 + u[j].abs());
                        assert!(t.lo - tol <= u[j] && u[j] <= t.hi + tol, "{} ∉ {t:?}", u[j]);
                    }
                }
            }
        }
    }

    #[test]
    fn bands_must_have_a_thrust_floor() {
        let err = QuadrotorBand::new(quad(), &[0.0, -10.0], &[19.62, 10.0]).unwrap_err();
        assert!(err.contains("0 < l1"), "{err}");
        assert!(QuadrotorBand::new(quad(), &[1.0], &[2.0]).is_err());
    }
}
