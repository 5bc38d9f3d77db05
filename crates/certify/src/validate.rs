//! Nominal validation (DESIGN.md §2, "Validity of the whole tube"): from a dataset episode to
//! a [`Candidate`] nominal with its per-step clearances and margins, or the first reason it
//! cannot be certified.
//!
//! The numbers computed here are the synthesis side's (f64, with safety factors); the
//! independent checker recomputes everything rigorously.

use nalgebra::{DMatrix, DVector};
use playsafe_dataset::Episode;
use playsafe_flat::{LinearCore, Nominal, Zoh};
use playsafe_plants::geometry::Point;
use playsafe_plants::{InputRule, Scenario};

use crate::band::Band;
use crate::consistency::{check_episode, Tolerances};
use crate::format::CertSource;

/// Largest accepted one-step defect `‖d_k‖_∞`, relative to `max(1, ‖q*_{k+1}‖_∞)`: recorded
/// nominals must be trajectories of the linear core (exact ZOH), up to rounding.
pub const DEFECT_TOLERANCE: f64 = 1e-9;

/// A nominal that passed validation, with what the tube synthesis needs (DESIGN.md §2.1).
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Where it came from.
    pub source: CertSource,
    /// Its Init offset `d_i`.
    pub d: Vec<f64>,
    /// The nominal `(q*, ω*)`.
    pub nominal: Nominal,
    /// Clearance of the swept nominal output over each step `k` to Unsafe (lower bound).
    pub step_clearance: Vec<f64>,
    /// Goal margin at each sample (`≤ 0` outside Goal or after `T_max`).
    pub goal_margin: Vec<f64>,
    /// Input margin on each step (`u_max − ‖ω*_k‖` for a norm bound).
    pub input_margin: Vec<f64>,
    /// The first sample with a positive goal margin.
    pub first_goal: usize,
    /// Largest defect `‖d_k‖_∞` seen.
    pub max_defect: f64,
}

/// The map `Π` from Init offsets to linear-core offsets, `e(0) = Π (d − d_i)` (DESIGN.md §2):
/// derived from the transform and checked to be exactly linear — a 0/±1 column where the core
/// copies the varied coordinate (positions; the 4-state plants' velocities), the transform's
/// own slope where it gives one (`CoreTransform::offset_slope`: the quadrotor's start
/// velocities, `e_Ẋ − μ e_Ẍ + μ² e_X⃛`).
///
/// For an Init over a heading (DESIGN.md §2 "Init over a heading") `Π` is the map of the two
/// position offsets only (`q`'s position columns); the heading enters through `ρ`
/// ([`crate::heading`]).
pub fn offset_map(scenario: &Scenario) -> Result<DMatrix<f64>, String> {
    if let Some(h) = crate::heading::HeadingInit::of(scenario)? {
        let n = scenario.transform().core_dim();
        let [a, b] = h.layout.positions;
        return Ok(DMatrix::from_fn(n, 2, |i, j| {
            f64::from(u8::from(i == [a, b][j]))
        }));
    }
    let t = scenario.transform();
    let z0 = &scenario.init.extension;
    let c = scenario.init.center();
    let q = |d: &[f64]| {
        t.core_state(&scenario.init.state(d), z0)
            .map_err(|e| e.to_string())
    };
    let qc = q(&c)?;
    let p = c.len();
    let mut pi = DMatrix::zeros(qc.len(), p);
    let not_linear = |j: usize| {
        format!(
            "Init varies {}, which does not map to the linear core affinely (for the car, a heading enters the core state as (v cos θ, v sin θ); for the quadrotor, θ and θ̇ enter through sin and cos); playsafe certifies Init offsets that map to the core linearly, such as positions and (but for the car) velocities: fix {} in init.fixed",
            scenario.init.vary_names[j], scenario.init.vary_names[j]
        )
    };
    for j in 0..p {
        let mut d = c.clone();
        d[j] += 1.0;
        let col = q(&d)? - &qc;
        let slope = t.offset_slope(scenario.init.vary[j]);
        for i in 0..qc.len() {
            let v = match &slope {
                Some(s) => s[i],
                None => col[i].round(),
            };
            if (col[i] - v).abs() > 1e-9 * (1.0 + v.abs()) {
                return Err(not_linear(j));
            }
            pi[(i, j)] = v;
        }
    }
    // Check exact linearity at the corners of D's bounding box.
    for sign in [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]] {
        let d: Vec<f64> = c
            .iter()
            .enumerate()
            .map(|(j, v)| v + 0.3 * sign[j % 2])
            .collect();
        let dd = DVector::from_iterator(p, d.iter().zip(&c).map(|(a, b)| a - b));
        let moved = q(&d)? - &qc;
        let scale = 1.0 + moved.amax();
        if (moved - &pi * dd).amax() > 1e-12 * scale {
            return Err("Init offsets do not map linearly to the linear core".into());
        }
    }
    Ok(pi)
}

/// The input margin of a core input on one step (the inner error says why it is not
/// positive), for the SDP's budget `ρ_u` of `‖K e‖`:
/// `u_max − ‖ω*_k‖` where the bound is expressible on `ω` (point mass, rigid object), and for a
/// flat plant's input band (quadrotor, car) the ω-share of its slack
/// ([`crate::band::FlatBand::omega_budget`]; the band is enforced over the tube box after the
/// SDP).
fn input_margin(
    scenario: &Scenario,
    rule: &InputRule,
    band: Option<&Band>,
    ends: [&DVector<f64>; 2],
    omega: &DVector<f64>,
) -> Result<Result<f64, String>, String> {
    let margin = |m: f64| {
        if m > 0.0 {
            Ok(m)
        } else {
            Err(format!("margin {m:.4}"))
        }
    };
    if let Some(band) = band {
        return Ok(band.omega_budget(ends, omega));
    }
    match rule {
        // ‖F‖ = ‖w‖ for the rigid object: R(θ) is orthogonal.
        InputRule::CoreNorm { max } => Ok(margin(max - omega.norm())),
        InputRule::CoreBox { .. } => Ok(margin(scenario.input.margin(omega.as_slice()))),
        InputRule::InscribedBall { .. } => Err(format!(
            "a box bound on the {} plant's inputs is not certifiable on ω (only a norm bound is)",
            scenario.plant.plant().kind()
        )),
        InputRule::FlatBand { .. } | InputRule::CarBand { .. } => {
            Err("internal: the band of a flat input rule was not built".into())
        }
    }
}

fn nearest_unsafe(scenario: &Scenario, a: Point, b: Point) -> (f64, usize) {
    scenario
        .unsafe_sets
        .iter()
        .enumerate()
        .map(|(i, u)| (u.segment_distance(a, b), i))
        .fold((f64::INFINITY, 0), |x, y| if y.0 < x.0 { y } else { x })
}

/// Validates one episode as a nominal of `scenario`; the error is the first reason it
/// cannot be certified, e.g. "enters `unsafe[2]` during step 171 (t = 3.42 s)". Besides the
/// nominal `(q, ω)` itself, the recorded `x`, `y`, `u` must agree with it
/// ([`crate::consistency`]), e.g. "step 17: recorded y = [5.0, 0.1] ≠ C q = [0.02, 0.1] (y must
/// be the output of q)".
pub fn validate(
    scenario: &Scenario,
    core: &LinearCore,
    zoh: &Zoh,
    episode: &Episode,
    source: CertSource,
) -> Result<Candidate, String> {
    let plant = scenario.plant.plant();
    let dims = episode.start.dims;
    if episode.start.scenario != scenario.name {
        return Err(format!(
            "recorded for scenario {}, not {}",
            episode.start.scenario, scenario.name
        ));
    }
    if (dims.n, dims.nq, dims.m) != (plant.state_dim(), core.state_dim(), core.input_dim()) {
        return Err(format!(
            "dimensions {dims:?} do not match the {} plant",
            plant.kind()
        ));
    }
    if (episode.start.h - scenario.h).abs() > 1e-12 * scenario.h {
        return Err(format!(
            "step h = {} s differs from the scenario's {} s",
            episode.start.h, scenario.h
        ));
    }
    let d = episode
        .start
        .init_offset
        .clone()
        .ok_or("the episode does not record its Init offset")?;
    if !scenario.init.contains(&d) {
        return Err(format!("starts at offset {d:?}, outside Init"));
    }
    let q0 = scenario
        .transform()
        .core_state(&scenario.init.state(&d), &scenario.init.extension)
        .map_err(|e| e.to_string())?;
    let q: Vec<DVector<f64>> = episode
        .samples
        .iter()
        .map(|s| DVector::from_vec(s.q.clone()))
        .collect();
    let omega: Vec<DVector<f64>> = episode
        .samples
        .iter()
        .filter_map(|s| s.omega.as_ref().map(|w| DVector::from_vec(w.clone())))
        .collect();
    let nominal = Nominal::new(core, scenario.h, q, omega).map_err(|e| e.to_string())?;
    if (&nominal.q[0] - &q0).amax() > 1e-9 {
        return Err(format!(
            "its first state is not x0(d) of its recorded offset {d:?}"
        ));
    }
    let mut max_defect: f64 = 0.0;
    for (k, defect) in nominal.defects(zoh).iter().enumerate() {
        let size = defect.amax();
        max_defect = max_defect.max(size);
        if !(size <= DEFECT_TOLERANCE * nominal.q[k + 1].amax().max(1.0)) {
            return Err(format!(
                "is not a trajectory of the linear core: defect {size:.3e} at step {k} (t = {:.2} s): \
                 the recorded q at step {} is not the exact flow of q, ω at step {k}",
                k as f64 * scenario.h,
                k + 1
            ));
        }
    }
    // x_0 must be x0(d) (θ, θ̇ of the rigid object are not in q, so the q_0 check above does
    // not see them), and the recorded x, y, u must be what q and ω say (FORMAT.md §4–§6).
    let x0 = scenario.init.state(&d);
    let recorded = &episode.samples[0].x;
    if let Some(i) = (0..x0.len()).find(|&i| {
        recorded.len() != x0.len() || !((recorded[i] - x0[i]).abs() <= 1e-9 * x0[i].abs().max(1.0))
    }) {
        return Err(format!(
            "its first plant state x = {recorded:?} is not x0(d) = {:?} of its recorded offset \
             {d:?}: x[{i}] ({}) differs",
            x0.as_slice(),
            plant.state_names()[i]
        ));
    }
    check_episode(scenario, core, episode, &Tolerances::CERTIFY)?;
    let half = Zoh::new(core, scenario.h / 2.0);
    let boxes = CheckerBoxes::new(core, scenario.h);
    let y = |q: &DVector<f64>| {
        let v = &core.cy * q;
        [v[0], v[1]]
    };
    let goal: Vec<f64> = nominal
        .q
        .iter()
        .enumerate()
        .map(|(k, q)| {
            if k as f64 * scenario.h <= scenario.t_max + 1e-9 {
                scenario.goal.depth(y(q))
            } else {
                f64::NEG_INFINITY
            }
        })
        .collect();
    let first_goal = goal
        .iter()
        .position(|&g| g > 0.0)
        .ok_or_else(|| format!("does not reach Goal by T_max = {} s", scenario.t_max))?;
    let rule = scenario.plant.seam().input_rule(&scenario.input)?;
    let band = Band::of(&rule).transpose()?;
    let mut step_clearance = Vec::with_capacity(nominal.steps());
    let mut input = Vec::with_capacity(nominal.steps());
    for k in 0..nominal.steps() {
        let (qa, w) = (&nominal.q[k], &nominal.omega[k]);
        let qm = half.apply(qa, w);
        let qb = &nominal.q[k + 1];
        // The swept output of step k: two chords through the midpoint, less the largest
        // distance of the curve from its chords, (h/2)²/8 · max‖ÿ‖ (with a factor 2 of room).
        let accel = |q: &DVector<f64>| (&core.cy * (&core.a * core.field(q, w))).norm();
        let dev = (scenario.h / 2.0).powi(2) / 8.0 * 2.0 * accel(qa).max(accel(&qm)).max(accel(qb));
        let (c1, i1) = nearest_unsafe(scenario, y(qa), y(&qm));
        let (c2, i2) = nearest_unsafe(scenario, y(&qm), y(qb));
        let (c, set) = if c1 <= c2 { (c1, i1) } else { (c2, i2) };
        let c = c - dev - boxes.diagonal(core, qa, w);
        if k < first_goal && !(c > 0.0) {
            return Err(format!(
                "enters unsafe[{set}] during step {k} (t = {:.2} s)",
                k as f64 * scenario.h
            ));
        }
        step_clearance.push(c);
        let margin = match input_margin(scenario, &rule, band.as_ref(), [qa, qb], w)? {
            Ok(m) => m,
            Err(why) if k < first_goal => {
                return Err(format!(
                    "exceeds the input bound at step {k} (t = {:.2} s): {why}",
                    k as f64 * scenario.h
                ))
            }
            Err(_) => -1.0,
        };
        input.push(margin);
    }
    Ok(Candidate {
        source,
        d,
        nominal,
        step_clearance,
        goal_margin: goal,
        input_margin: input,
        first_goal,
        max_defect,
    })
}

/// How much wider than the swept output the checker's enclosures of it are (DESIGN.md §4.1):
/// the checker boxes `q̄_k(s) = Φ(s) q*_k + Γ(s) v`, `v = B ω*_k + c`, over each of the
/// [`CHECKER_SUBSTEPS`] sub-intervals `[s_j, s_{j+1}]` of a step in interval arithmetic, and such
/// a box, which contains the sub-arc, is up to its diagonal closer to Unsafe than the arc. Its
/// width vector is at most `|Φ(s_{j+1}) − Φ(s_j)| |q*_k| + |Γ(s_{j+1}) − Γ(s_j)| |v|`
/// (entrywise), so the clearance of a step is lowered by the output part of
/// `D_Φ |q*_k| + D_Γ |v|`, `D` the entrywise largest of these differences over `j`.
struct CheckerBoxes {
    d_phi: DMatrix<f64>,
    d_gamma: DMatrix<f64>,
}

/// The sub-intervals per step of the checker's swept enclosures (`crates/check`, `tube.rs`).
pub const CHECKER_SUBSTEPS: usize = 64;

impl CheckerBoxes {
    fn new(core: &LinearCore, h: f64) -> Self {
        let n = core.state_dim();
        // Γ itself: the ZOH of the core with B = I and c = 0.
        let unit = LinearCore {
            a: core.a.clone(),
            b: DMatrix::identity(n, n),
            c: DVector::zeros(n),
            cy: core.cy.clone(),
        };
        let small = Zoh::new(&unit, h / CHECKER_SUBSTEPS as f64);
        let (mut phi, mut gamma) = (DMatrix::identity(n, n), DMatrix::zeros(n, n));
        let (mut d_phi, mut d_gamma) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
        for _ in 0..CHECKER_SUBSTEPS {
            let next_phi = &small.phi * &phi;
            let next_gamma = &gamma + &phi * &small.gamma_b;
            d_phi = d_phi.zip_map(&(&next_phi - &phi), |a: f64, b: f64| a.max(b.abs()));
            d_gamma = d_gamma.zip_map(&(&next_gamma - &gamma), |a: f64, b: f64| a.max(b.abs()));
            (phi, gamma) = (next_phi, next_gamma);
        }
        // Room for rounding and the enclosures' Taylor remainders.
        Self {
            d_phi: d_phi * (1.0 + 1e-6),
            d_gamma: d_gamma * (1.0 + 1e-6),
        }
    }

    /// An upper bound of the diagonal of the checker's output box over any sub-interval of a
    /// step from `q` under `w`.
    fn diagonal(&self, core: &LinearCore, q: &DVector<f64>, w: &DVector<f64>) -> f64 {
        let v = (&core.b * w + &core.c).abs();
        let width = &self.d_phi * q.abs() + &self.d_gamma * v;
        (core.cy.abs() * width).norm()
    }
}

/// Safety factor on the clearance budgets, leaving room for the checker's rigorous (and
/// slightly wider) enclosures of the swept sets.
pub const CLEARANCE_SAFETY: f64 = 1e-3;

impl Candidate {
    /// The budgets `(ρ_y(α), ρ_u(α))` of DESIGN.md §2.1 and the goal step `k_g` that
    /// maximises `ρ_y`: for each goal sample `k`, `ρ_y = min(min_{j<k} c_j e^{α t_j},
    /// g_k e^{α t_k})` and `ρ_u = min_{j<k} u_j e^{α t_j}`. `None` if no goal step leaves a
    /// positive budget.
    pub fn budgets(&self, alpha: f64) -> Option<(f64, f64, usize)> {
        let h = self.nominal.h;
        let mut obstacle = f64::INFINITY;
        let mut input = f64::INFINITY;
        let mut best: Option<(f64, f64, usize)> = None;
        for k in 0..self.goal_margin.len() {
            let grow = (alpha * k as f64 * h).exp();
            if k >= self.first_goal && self.goal_margin[k] > 0.0 {
                let rho_y = obstacle.min(self.goal_margin[k] * grow) * (1.0 - CLEARANCE_SAFETY);
                if rho_y > 0.0 && input > 0.0 && best.is_none_or(|b| rho_y > b.0) {
                    best = Some((rho_y, input * (1.0 - CLEARANCE_SAFETY), k));
                }
            }
            if k < self.step_clearance.len() {
                obstacle = obstacle.min(self.step_clearance[k] * grow);
                input = input.min(self.input_margin[k] * grow);
                if !(obstacle > 0.0 && input > 0.0) {
                    break;
                }
            }
        }
        best.filter(|b| b.1.is_finite() && b.0.is_finite())
    }
}
