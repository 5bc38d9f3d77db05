//! The constraints and objective of one SCP iteration's second-order-cone program
//! (DESIGN.md §2, §2.1): exact ZOH dynamics on the stage's grid, the input rule's cones on a
//! fraction of the bound, one separating half-plane per active Unsafe set and time point,
//! the terminal goal cone, an optional trust region on the outputs, and the objective.

use nalgebra::DVector;
use playsafe_flat::{LinearCore, Zoh};
use playsafe_plants::geometry::{Point, Region};
use playsafe_plants::{InputRule, Scenario};

use super::{ScpError, Stage, TAU_CAP};
use crate::conic::{Affine, ConicProgram};
use crate::PlanSettings;

/// Variable layout of one program.
pub(crate) struct Layout {
    pub(crate) n: usize,
    pub(crate) m: usize,
    pub(crate) k: usize,
    pub(super) q0: usize,
    pub(super) w0: usize,
    pub(super) tau: usize,
    pub(super) tau_g: usize,
}

impl Layout {
    pub(crate) fn q(&self, k: usize, i: usize) -> usize {
        self.q0 + k * self.n + i
    }
    pub(crate) fn w(&self, k: usize, j: usize) -> usize {
        self.w0 + k * self.m + j
    }
}

/// A separating half-plane `n·y ≥ b` that keeps a point `p` (the previous iterate) outside the
/// convex set `r`: the linearisation of the signed distance at `p`.
pub(super) fn separating(r: &Region, p: Point) -> (Point, f64) {
    match r {
        Region::Disk { center, radius } => {
            let v = [p[0] - center[0], p[1] - center[1]];
            let len = v[0].hypot(v[1]);
            let n = if len > 1e-12 {
                [v[0] / len, v[1] / len]
            } else {
                [1.0, 0.0]
            };
            (n, n[0] * center[0] + n[1] * center[1] + radius)
        }
        Region::Polygon(poly) => {
            if !poly.contains(p) && poly.vertices.len() >= 3 {
                // Closest point on the boundary; the normal points from it to p.
                let c = poly.nearest_boundary_point(p);
                let v = [p[0] - c[0], p[1] - c[1]];
                let len = v[0].hypot(v[1]);
                if len > 1e-12 {
                    let n = [v[0] / len, v[1] / len];
                    let support = poly
                        .vertices
                        .iter()
                        .map(|v| n[0] * v[0] + n[1] * v[1])
                        .fold(f64::NEG_INFINITY, f64::max);
                    return (n, support);
                }
            }
            // Inside (or on the boundary): leave through the face of least penetration.
            poly.halfplanes
                .iter()
                .copied()
                .max_by(|a, b| {
                    let pa = a.0[0] * p[0] + a.0[1] * p[1] - a.1;
                    let pb = b.0[0] * p[0] + b.0[1] * p[1] - b.1;
                    pa.total_cmp(&pb)
                })
                .unwrap_or(([1.0, 0.0], f64::INFINITY))
        }
    }
}

/// The output `y = C q` as affine expressions of the variables of a state at step `k`
/// (`at_mid = None`) or of the midpoint of step `k` (`Some(zoh_half)`).
fn output_exprs(core: &LinearCore, lay: &Layout, k: usize, half: Option<&Zoh>) -> [Affine; 2] {
    let mut out = [Affine::default(), Affine::default()];
    for (o, expr) in out.iter_mut().enumerate() {
        for i in 0..lay.n {
            let c = core.cy[(o, i)];
            if c == 0.0 {
                continue;
            }
            match half {
                None => expr.terms.push((lay.q(k, i), c)),
                Some(z) => {
                    for j in 0..lay.n {
                        let v = c * z.phi[(i, j)];
                        if v != 0.0 {
                            expr.terms.push((lay.q(k, j), v));
                        }
                    }
                    for j in 0..lay.m {
                        let v = c * z.gamma_b[(i, j)];
                        if v != 0.0 {
                            expr.terms.push((lay.w(k, j), v));
                        }
                    }
                    expr.constant += c * z.gamma_c[i];
                }
            }
        }
    }
    out
}

pub(super) fn output_value(core: &LinearCore, q: &DVector<f64>) -> Point {
    let y = &core.cy * q;
    [y[0], y[1]]
}

/// What one iteration's program is built around: the previous outputs, the active sets, the
/// energy phase's floors and the trust region.
pub(crate) struct Iterate<'a> {
    /// The previous iterate's outputs at the stage's samples (`steps + 1` points).
    pub guess: &'a [Point],
    /// `active[p][j]`: Unsafe set `j` constrains time point `p` (`2k`: sample `k`, `2k + 1`:
    /// midpoint of step `k`).
    pub active: &'a [Vec<bool>],
    /// In the energy phase: the floors on `τ` and `τ_g`.
    pub floor: Option<(f64, f64)>,
    /// `|y_k,o − guess_k,o| ≤ δ` for every sample and output coordinate, when `Some(δ)`.
    pub trust: Option<f64>,
    /// The start's core state `q_0`.
    pub q0: &'a DVector<f64>,
}

/// Builds one iteration's program into `p` (variables laid out by `lay`).
pub(super) fn build(
    p: &mut ConicProgram,
    scenario: &Scenario,
    core: &LinearCore,
    stage: &Stage,
    lay: &Layout,
    it: &Iterate,
    settings: &PlanSettings,
) -> Result<(), ScpError> {
    let q0 = it.q0;
    let (n, m, steps, h) = (lay.n, lay.m, lay.k, stage.h);
    let (zoh, half) = (&stage.zoh, &stage.half);
    let (guess, active, floor) = (it.guess, it.active, it.floor);
    // Initial state and exact ZOH dynamics.
    for i in 0..n {
        p.eq(Affine::var(lay.q(0, i), 1.0).plus(-q0[i]));
    }
    for k in 0..steps {
        for i in 0..n {
            let mut e = Affine::var(lay.q(k + 1, i), 1.0).plus(-zoh.gamma_c[i]);
            for j in 0..n {
                if zoh.phi[(i, j)] != 0.0 {
                    e = e.add(lay.q(k, j), -zoh.phi[(i, j)]);
                }
            }
            for j in 0..m {
                if zoh.gamma_b[(i, j)] != 0.0 {
                    e = e.add(lay.w(k, j), -zoh.gamma_b[(i, j)]);
                }
            }
            p.eq(e);
        }
    }
    if let Some(delta) = it.trust {
        for (k, g) in guess.iter().enumerate().take(steps + 1).skip(1) {
            for (o, y) in output_exprs(core, lay, k, None).into_iter().enumerate() {
                p.ge(y.clone().plus(delta - g[o]));
                let mut lower = Affine::constant(delta + g[o]);
                for &(c, v) in &y.terms {
                    lower = lower.add(c, -v);
                }
                p.ge(lower.plus(-y.constant));
            }
        }
    }
    inputs(p, scenario, lay, settings.input_fraction, it, h)?;
    // Obstacles: one separating half-plane per nearby set, at samples and midpoints.
    p.ge(Affine::constant(TAU_CAP).add(lay.tau, -1.0));
    for (pt, active) in active.iter().enumerate() {
        let (k, mid) = (pt / 2, pt % 2 == 1);
        let t = pt as f64 * h / 2.0;
        let half = if mid { Some(half) } else { None };
        let ybar = point_guess(guess, pt);
        obstacle_constraints(p, scenario, core, lay, k, half, ybar, active, t, settings);
    }
    // Goal at the last step, with margin τ_g ≥ 0.
    let y = output_exprs(core, lay, steps, None);
    p.ge(Affine::var(lay.tau_g, 1.0));
    match &scenario.goal {
        Region::Disk { center, radius } => {
            p.ge(Affine::constant(*radius).add(lay.tau_g, -1.0));
            let mut cone = vec![Affine::constant(*radius).add(lay.tau_g, -1.0)];
            for (o, expr) in y.iter().enumerate() {
                cone.push(Affine {
                    terms: expr.terms.clone(),
                    constant: expr.constant - center[o],
                });
            }
            p.soc(cone);
        }
        Region::Polygon(poly) => {
            for (nn, b) in &poly.halfplanes {
                let mut e = Affine::constant(*b).add(lay.tau_g, -1.0);
                for (o, expr) in y.iter().enumerate() {
                    for &(c, v) in &expr.terms {
                        e = e.add(c, -nn[o] * v);
                    }
                }
                p.ge(e);
            }
        }
    }
    // Objective: widest clearance and goal margin, with a little input energy for regularity;
    // or, in the energy phase, least energy above the clearance floor.
    let (w_tau, w_goal, w_energy) = match floor {
        None => (1.0, settings.goal_weight, settings.energy_weight),
        Some((f, g)) => {
            p.ge(Affine::var(lay.tau, 1.0).plus(-f));
            p.ge(Affine::var(lay.tau_g, 1.0).plus(-g));
            (1e-3, 1e-3, 1.0)
        }
    };
    p.add_linear(lay.tau, -w_tau);
    p.add_linear(lay.tau_g, -w_goal);
    for k in 0..steps {
        for j in 0..m {
            p.add_square(lay.w(k, j), 2.0 * w_energy * h);
        }
    }
    Ok(())
}

/// The previous output at time point `pt` (`2k`: sample `k`; `2k + 1`: midpoint of step `k`,
/// linearised at the mean of its end samples).
pub(super) fn point_guess(guess: &[Point], pt: usize) -> Point {
    let k = pt / 2;
    if pt.is_multiple_of(2) {
        guess[k]
    } else {
        [
            (guess[k][0] + guess[k + 1][0]) / 2.0,
            (guess[k][1] + guess[k + 1][1]) / 2.0,
        ]
    }
}

/// `n·y − b ≥ τ e^{−α₀ t}` for every active Unsafe set, where `y` is the output at step
/// `k` (or at the midpoint of step `k` when `half` is the half-step discretisation) and
/// `(n, b)` separates `ybar` from the set.
#[allow(clippy::too_many_arguments)]
fn obstacle_constraints(
    p: &mut ConicProgram,
    scenario: &Scenario,
    core: &LinearCore,
    lay: &Layout,
    k: usize,
    half: Option<&Zoh>,
    ybar: Point,
    active: &[bool],
    t: f64,
    settings: &PlanSettings,
) {
    let y = output_exprs(core, lay, k, half);
    let weight = (-settings.clearance_decay * t).exp();
    for (u, _) in scenario.unsafe_sets.iter().zip(active).filter(|(_, &a)| a) {
        let (nn, b) = separating(u, ybar);
        let mut e = Affine::constant(-b).add(lay.tau, -weight);
        for (o, expr) in y.iter().enumerate() {
            for &(c, v) in &expr.terms {
                e = e.add(c, nn[o] * v);
            }
            e = e.plus(nn[o] * expr.constant);
        }
        p.ge(e);
    }
}

/// Input constraints on a fraction `f` of the bound (DESIGN.md §2.1: `ρ_u` is the margin).
fn inputs(
    p: &mut ConicProgram,
    scenario: &Scenario,
    lay: &Layout,
    f: f64,
    it: &Iterate,
    h: f64,
) -> Result<(), ScpError> {
    let (m, steps) = (lay.m, lay.k);
    let rule = scenario
        .plant
        .seam()
        .input_rule(&scenario.input)
        .map_err(ScpError::Unsupported)?;
    match &rule {
        InputRule::FlatBand { quad, lower, upper } => {
            crate::kinds::quadrotor::constraints(p, lay, quad, lower, upper, f)?
        }
        InputRule::CarBand { car, lower, upper } => {
            crate::kinds::car::constraints(p, lay, it, h, car, lower, upper, f)?
        }
        InputRule::CoreNorm { max } => {
            // ‖F‖ = ‖w‖ for the rigid object (R(θ) is orthogonal); u = ω for the point mass.
            for k in 0..steps {
                let mut cone = vec![Affine::constant(f * max)];
                cone.extend((0..m).map(|j| Affine::var(lay.w(k, j), 1.0)));
                p.soc(cone);
            }
        }
        InputRule::CoreBox { lower, upper } => {
            for k in 0..steps {
                for j in 0..m {
                    let (lo, hi) = shrink(lower[j], upper[j], f);
                    p.ge(Affine::var(lay.w(k, j), 1.0).plus(-lo));
                    p.ge(Affine::var(lay.w(k, j), -1.0).plus(hi));
                }
            }
        }
        InputRule::InscribedBall { lower, upper } => {
            // F = R(θ) w with θ free: use the ball inscribed in the box around 0.
            let r = (0..m)
                .map(|j| (-lower[j]).min(upper[j]))
                .fold(f64::INFINITY, f64::min);
            if !(r > 0.0) {
                return Err(ScpError::Unsupported(
                    "a rigid-object input box that does not contain F = 0".into(),
                ));
            }
            for k in 0..steps {
                let mut cone = vec![Affine::constant(f * r)];
                cone.extend((0..m).map(|j| Affine::var(lay.w(k, j), 1.0)));
                p.soc(cone);
            }
        }
    }
    Ok(())
}

/// The interval `[lo, hi]` shrunk about its centre to the fraction `f` of its width.
pub(crate) fn shrink(lo: f64, hi: f64, f: f64) -> (f64, f64) {
    let (c, r) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
    (c - f * r, c + f * r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use playsafe_plants::ConvexPolygon;

    #[test]
    fn separating_planes_are_valid_for_the_set() {
        let disk = Region::Disk {
            center: [1.0, 1.0],
            radius: 0.3,
        };
        let (n, b) = separating(&disk, [1.0, 2.0]);
        assert!((n[1] - 1.0).abs() < 1e-12 && (b - 1.3).abs() < 1e-12);
        let sq = Region::Polygon(ConvexPolygon::from_box([0.0, 0.0], [1.0, 1.0]));
        for p in [[2.0, 0.5], [2.0, 2.0], [0.5, 0.9], [-1.0, -3.0]] {
            let (n, b) = separating(&sq, p);
            // Every point of the set lies on the other side: n·v ≤ b for all vertices.
            if let Region::Polygon(poly) = &sq {
                for v in &poly.vertices {
                    assert!(n[0] * v[0] + n[1] * v[1] <= b + 1e-12, "{p:?}: {n:?} {b}");
                }
            }
        }
    }

    #[test]
    fn shrink_keeps_the_centre() {
        assert_eq!(shrink(-2.0, 2.0, 0.5), (-1.0, 1.0));
        let (lo, hi) = shrink(1.962, 19.62, 0.6);
        assert!((lo + hi - (1.962 + 19.62)).abs() < 1e-12);
    }
}
