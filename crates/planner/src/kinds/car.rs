//! The car in the planner (DESIGN.md §3): its speed band and its `(a, δ)` box as convex inner
//! approximations on the core state and input, and the output accelerations the box allows
//! (for the route's timing, [`crate::profile`]).

use playsafe_plants::geometry::Point;
use playsafe_plants::Car;

use crate::conic::{Affine, ConicProgram};
use crate::scp::constraints::{shrink, Iterate, Layout};
use crate::scp::ScpError;

/// The car's bands as convex inner approximations (DESIGN.md §3), on the fraction `f`:
///
/// * speed: `‖v_k‖ ≤ v_hi` (a cone), and `d̂_k · v_k ≥ s_k`, `d̂_k · v_{k+1} ≥ s_k` for a unit
///   direction `d̂_k` (the start's heading at step 0, else the previous iterate's direction of
///   travel on the step) and a speed floor `s_k ≥ v_lo` (90 % of the previous iterate's speed
///   there, within the band): since `ω_k` is held, `v` is affine on the step, so
///   `‖v(t)‖ ≥ d̂_k · v(t) ≥ s_k` throughout — whatever `d̂_k` is;
/// * input: `|a| = |v̂ · ω| ≤ ‖ω‖` and `|tan δ| = L |v × ω| / ‖v‖³ ≤ L ‖ω‖ / s_k²`, so
///   `‖ω_k‖ ≤ min(a_f, s_k² tan δ_f / L)` keeps `(a, δ)` in the band (`a_f`, `δ_f` the fraction
///   `f` of the smaller side of each band, `[v_lo, v_hi]` the speed band shrunk to `f`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn constraints(
    p: &mut ConicProgram,
    lay: &Layout,
    it: &Iterate,
    h: f64,
    car: &Car,
    lower: &[f64; 2],
    upper: &[f64; 2],
    f: f64,
) -> Result<(), ScpError> {
    let (v_lo, v_hi) = shrink(car.speed[0], car.speed[1], f);
    let a_f = f * (-lower[0]).min(upper[0]);
    let tan_f = (f * (-lower[1]).min(upper[1])).tan();
    let steps = lay.k;
    let guess = it.guess;
    let start = [it.q0[2], it.q0[3]];
    let unit = |v: Point| {
        let l = v[0].hypot(v[1]);
        (l > 1e-9).then(|| [v[0] / l, v[1] / l])
    };
    let heading0 = unit(start).ok_or_else(|| {
        ScpError::Unsupported(format!(
            "the car starts at speed {} m/s: its flat map needs v > 0",
            start[0].hypot(start[1])
        ))
    })?;
    for k in 0..=steps {
        p.soc(vec![
            Affine::constant(v_hi),
            Affine::var(lay.q(k, 2), 1.0),
            Affine::var(lay.q(k, 3), 1.0),
        ]);
    }
    let mut dir = heading0;
    for k in 0..steps {
        let travel = guess
            .get(k + 1)
            .zip(guess.get(k))
            .map(|(b, a)| [(b[0] - a[0]) / h, (b[1] - a[1]) / h]);
        let previous = travel.map_or(v_lo, |v| v[0].hypot(v[1]));
        let mut s = (0.9 * previous).clamp(v_lo, v_hi);
        if k == 0 {
            // The start is fixed: its own speed along its heading is what step 0 has.
            s = s.min(start[0].hypot(start[1]));
        }
        let w_max = a_f.min(s * s * tan_f / car.wheelbase);
        if k > 0 {
            // Towards the previous iterate's direction of travel, turning no faster than the
            // car can at this speed (`w_max / s` rad/s): a first guess drawn along a polyline
            // has corners no car can take.
            if let Some(d) = travel.and_then(unit) {
                dir = turn_towards(dir, d, h * w_max / s);
            }
        }
        for j in [k, k + 1] {
            p.ge(Affine::var(lay.q(j, 2), dir[0])
                .add(lay.q(j, 3), dir[1])
                .plus(-s));
        }
        p.soc(vec![
            Affine::constant(w_max),
            Affine::var(lay.w(k, 0), 1.0),
            Affine::var(lay.w(k, 1), 1.0),
        ]);
    }
    Ok(())
}

/// The unit vector `from` turned towards the unit vector `to` by at most `max_angle` rad.
fn turn_towards(from: Point, to: Point, max_angle: f64) -> Point {
    let cross = from[0] * to[1] - from[1] * to[0];
    let dot = from[0] * to[0] + from[1] * to[1];
    let angle = cross.atan2(dot);
    let turn = angle.clamp(-max_angle, max_angle);
    let (s, c) = turn.sin_cos();
    [c * from[0] - s * from[1], s * from[0] + c * from[1]]
}

/// Along the path `|a| ≤ a_f`; across it `v² tan δ_f / L`, least at the slowest planned speed.
pub(crate) fn accelerations(car: &Car, lower: &[f64; 2], upper: &[f64; 2], f: f64) -> (f64, f64) {
    // Along the path |a| ≤ a_f; across it v² tan δ / L, least at the slowest speed.
    let a_f = f * (-lower[0]).min(upper[0]);
    let (v_lo, _) = {
        let (c, r) = (
            (car.speed[0] + car.speed[1]) / 2.0,
            (car.speed[1] - car.speed[0]) / 2.0,
        );
        (c - f * r, c + f * r)
    };
    let lateral = v_lo * v_lo * (f * (-lower[1]).min(upper[1])).tan() / car.wheelbase;
    (a_f, a_f.min(lateral))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turning_is_limited_and_reaches_the_target() {
        let t = turn_towards([1.0, 0.0], [0.0, 1.0], 0.1);
        assert!((t[1].atan2(t[0]) - 0.1).abs() < 1e-15);
        let t = turn_towards([1.0, 0.0], [0.0, -1.0], 0.1);
        assert!((t[1].atan2(t[0]) + 0.1).abs() < 1e-15);
        let t = turn_towards([1.0, 0.0], [0.6, 0.8], 1.0);
        assert!((t[0] - 0.6).abs() < 1e-15 && (t[1] - 0.8).abs() < 1e-15);
    }

    #[test]
    fn the_lateral_budget_is_the_slowest_planned_speed_s() {
        let car = Car {
            wheelbase: 0.25,
            speed: [0.5, 2.5],
        };
        // Fraction 0.6: speeds [0.9, 2.1], a_f = 0.9, lateral 0.81 · tan 0.36 / 0.25 ≈ 1.22.
        let (peak, every) = accelerations(&car, &[-1.5, -0.6], &[1.5, 0.6], 0.6);
        assert!((peak - 0.9).abs() < 1e-12 && (every - 0.9).abs() < 1e-12);
        let (_, every) = accelerations(&car, &[-1.5, -0.2], &[1.5, 0.2], 0.6);
        assert!(
            (every - 0.81 * 0.12f64.tan() / 0.25).abs() < 1e-12,
            "{every}"
        );
    }
}
