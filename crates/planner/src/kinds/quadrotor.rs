//! The planar quadrotor in the planner (DESIGN.md §3): its input band through the flat maps as
//! cones on the specific force `a`, its derivative `a'` and `a''`, and the output accelerations
//! the band allows (for the route's timing, [`crate::profile`]).

use playsafe_plants::Quadrotor2d;

use crate::conic::{Affine, ConicProgram};
use crate::scp::constraints::{shrink, Layout};
use crate::scp::ScpError;

/// The band `lower ≤ (u1, u2) ≤ upper` on the fraction `f`: `u1 = m‖a‖` with `a` affine in
/// `q` (a cone and a half-plane), and `|u2| = |θ''|` bounded through `‖a'‖` and `‖a''‖`.
pub(crate) fn constraints(
    p: &mut ConicProgram,
    lay: &Layout,
    quad: &Quadrotor2d,
    lower: &[f64],
    upper: &[f64],
    f: f64,
) -> Result<(), ScpError> {
    let steps = lay.k;
    // u1 = m‖a‖ with a affine in q; u2 = θ'' bounded through ‖a'‖ and ‖a''‖:
    // |θ''| ≤ ‖a''‖/‖a‖ + 2‖a'‖²/‖a‖² (DESIGN.md §3).
    let (lo1, hi1) = shrink(lower[0], upper[0], f);
    let (lo2, hi2) = shrink(lower[1], upper[1], f);
    let u2max = hi2.min(-lo2);
    if !(lo1 > 0.0 && u2max > 0.0) {
        return Err(ScpError::Unsupported(
            "the quadrotor's thrust band must be positive and u2's band must contain 0".into(),
        ));
    }
    let (a_lo, a_hi) = (lo1 / quad.mass, hi1 / quad.mass);
    let jerk = a_lo * (u2max / 4.0).sqrt();
    let snap = 0.5 * u2max * a_lo;
    let mu = quad.drag;
    for k in 0..=steps {
        let ax = Affine::var(lay.q(k, 4), 1.0)
            .add(lay.q(k, 2), mu)
            .plus(-mu * quad.wind[0]);
        let ay = Affine::var(lay.q(k, 5), 1.0)
            .add(lay.q(k, 3), mu)
            .plus(-mu * quad.wind[1] + quad.gravity);
        p.soc(vec![Affine::constant(a_hi), ax, ay.clone()]);
        p.ge(ay.plus(-a_lo));
        let dax = Affine::var(lay.q(k, 6), 1.0).add(lay.q(k, 4), mu);
        let day = Affine::var(lay.q(k, 7), 1.0).add(lay.q(k, 5), mu);
        p.soc(vec![Affine::constant(jerk), dax, day]);
        if k < steps {
            let ddax = Affine::var(lay.w(k, 0), 1.0).add(lay.q(k, 6), mu);
            let dday = Affine::var(lay.w(k, 1), 1.0).add(lay.q(k, 7), mu);
            p.soc(vec![Affine::constant(snap), ddax, dday]);
        }
    }
    Ok(())
}

/// The peak output acceleration of the fraction `f` of the thrust band, and what every
/// direction allows (`‖η'' ‖ = ‖a − (0, g)‖` up to the drag).
pub(crate) fn accelerations(
    quad: &Quadrotor2d,
    lower: &[f64],
    upper: &[f64],
    f: f64,
) -> (f64, f64) {
    let (c, r) = ((lower[0] + upper[0]) / 2.0, (upper[0] - lower[0]) / 2.0);
    let (lo, hi) = ((c - f * r) / quad.mass, (c + f * r) / quad.mass);
    let g = quad.gravity;
    // ‖a − (0, g)‖ over a_y ≥ lo, ‖a‖ ∈ [lo, hi]: at (0, hi) or (±√(hi² − lo²), lo).
    let peak = (hi - g)
        .abs()
        .max((hi * hi - lo * lo + (lo - g) * (lo - g)).max(0.0).sqrt());
    let every = (hi - g).min(g - lo).min((hi * hi - g * g).max(0.0).sqrt());
    (peak, every.max(0.0))
}
