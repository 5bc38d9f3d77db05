//! Robust, sampled-data tubes (DESIGN.md §4.2): the loop a computer runs — the state sampled
//! every `h` with an error `≤ E`, the plant input computed there and held, a disturbance
//! `‖δ_d‖ ≤ D` on the plant input.

use crate::format::CertSampled;

/// The hold the certificate states: the plant input is held between samples.
pub const HOLD: &str = "zero-order";

/// Default number of grid points in `[0, h)` on which `μ` is checked (DESIGN.md §4.2).
pub const GRID: usize = 32;

/// What a sampled certificate is asked to cover (DESIGN.md §4.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampledSpec {
    /// `D`: the disturbance bound on the plant input, in its units.
    pub disturbance: f64,
    /// `E`: the state-error bound on `q` (and on the rigid object's `θ`).
    pub state_error: f64,
    /// `J`: grid points in `[0, h)` on which `μ` is bounded.
    pub grid: usize,
}

impl SampledSpec {
    /// The spec for `D`, `E` with the default grid.
    pub fn new(disturbance: f64, state_error: f64) -> Self {
        Self {
            disturbance,
            state_error,
            grid: GRID,
        }
    }

    /// The certificate's top-level `sampled` object for a scenario with step `h`.
    pub fn cert(&self, h: f64) -> CertSampled {
        CertSampled {
            period: h,
            hold: HOLD.into(),
            disturbance: self.disturbance,
            state_error: self.state_error,
            grid: self.grid,
        }
    }
}

use nalgebra::{Cholesky, DMatrix, SymmetricEigen};
use playsafe_flat::{LinearCore, Zoh};
use playsafe_lmi::{solve_sampled, SampledProblem};
use playsafe_plants::{InputRule, Scenario};

use crate::format::CertSampledTube;
use crate::validate::{Candidate, CLEARANCE_SAFETY};

/// Relative inflation of every constant a certificate claims over its f64 value (DESIGN.md
/// §4.2), room for the checker's exact and outward-rounded re-derivation: 1e-6, the claimed
/// gains' inflation of the continuous tubes.
pub const CONSTANT_INFLATION: f64 = playsafe_lmi::verify::SIGMA_INFLATION;

/// The per-sample contractions searched, as `λ = e^{−α h}` for these `α` (1/s).
pub const ALPHA_GRID: &[f64] = &[0.5, 0.8, 1.2, 1.8, 2.7, 4.0];

/// The largest `r_0` tried: the program is solved for `r_0 = 1`, but the predicted radii it
/// budgets for are an estimate, and the exact recursion may allow more.
pub const R0_MAX: f64 = 4.0;

/// The floors `ϱ = γΔ/(1 − λ)` searched, relative to `r_0 = 1`.
pub const FLOOR_GRID: &[f64] = &[0.05, 0.1, 0.2, 0.35, 0.55, 0.8];

/// Why a loop cannot be certified as sampled, before any episode is looked at.
pub fn refuse(scenario: &Scenario, spec: &SampledSpec) -> Result<(), String> {
    for (name, v) in [
        ("--disturbance", spec.disturbance),
        ("--state-error", spec.state_error),
    ] {
        if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
            return Err(format!("{name} {v}: must be a number in [0, 1e6]"));
        }
    }
    if !(1..=1024).contains(&spec.grid) {
        return Err(format!("grid {}: must be in 1..=1024", spec.grid));
    }
    let seam = scenario.plant.seam();
    let rule = seam.input_rule(&scenario.input)?;
    match rule {
        InputRule::FlatBand { .. } => Err(format!(
            "{}: the quadrotor has no sampled-data certificate (DESIGN.md §4.2): its plant input \
             is a nonlinear function of (x, u1, u1') through the flat map, so a bound on a \
             physical disturbance gives no bound on the core input ω = η⁽⁴⁾ without an \
             enclosure of that map's derivatives along the tube, which playsafe does not have; \
             certify it without --disturbance / --state-error (continuous time, DESIGN.md §4)",
            scenario.name
        )),
        InputRule::CarBand { .. } => Err(format!(
            "{}: the car has no sampled-data certificate (DESIGN.md §4.2): its plant input \
             (a, δ) is a nonlinear function of (q, ω) through the flat map, so a held (a, δ) \
             does not hold ω, and a bound on a physical disturbance gives no bound on ω without \
             an enclosure of that map's derivatives along the tube; certify it without \
             --disturbance / --state-error (continuous time, DESIGN.md §4)",
            scenario.name
        )),
        InputRule::InscribedBall { .. } => Err(format!(
            "{}: a box bound on the rigid object's force is planned on its inscribed ball but \
             not certified; sampled certificates need a norm bound",
            scenario.name
        )),
        InputRule::CoreNorm { .. } | InputRule::CoreBox { .. } => {
            if let Some(z) = seam.zero_dynamics() {
                let [a, r] = z.coords();
                if scenario.init.vary.iter().any(|&v| v == a || v == r) {
                    return Err(format!(
                        "{}: Init varies the zero dynamics (coordinates {a}, {r}); a sampled \
                         certificate needs them fixed",
                        scenario.name
                    ));
                }
            }
            Ok(())
        }
    }
}

/// `‖X‖₂`.
fn norm2(x: &DMatrix<f64>) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    SymmetricEigen::new(x.transpose() * x)
        .eigenvalues
        .max()
        .max(0.0)
        .sqrt()
}

/// `x (1 + CONSTANT_INFLATION)` plus the smallest normal float (so 0 is claimed as > 0): the
/// lmi crate's claimed gain, whose inflation is the same.
fn claim(x: f64) -> f64 {
    playsafe_lmi::claimed_gain(x)
}

/// The flows `(Φ(s), Γ(s)B)` at `s = h` and at the grid points `s_j = j h / J`, `j = 1..J−1`
/// (they depend on the core and `h` only: computed once per search).
pub struct GridFlows {
    h: f64,
    at_h: (DMatrix<f64>, DMatrix<f64>),
    points: Vec<(DMatrix<f64>, DMatrix<f64>)>,
}

impl GridFlows {
    /// The flows of `core` on the grid of `grid` points in `[0, h)`.
    pub fn new(core: &LinearCore, h: f64, grid: usize) -> Self {
        let flow = |s: f64| {
            let z = Zoh::new(core, s);
            (z.phi, z.gamma_b)
        };
        Self {
            h,
            at_h: flow(h),
            points: (1..grid)
                .map(|j| flow(h * j as f64 / grid as f64))
                .collect(),
        }
    }
}

/// The constants of DESIGN.md §4.2's table for `K`, `P` (all but `thetadot_max`), in f64 with
/// the inflation [`CONSTANT_INFLATION`]; `None` if `P` is not positive definite.
pub fn constants(
    core: &LinearCore,
    h: f64,
    grid: usize,
    k: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Option<CertSampledTube> {
    constants_on(core, &GridFlows::new(core, h, grid), k, p)
}

/// [`constants`] on flows computed beforehand.
pub fn constants_on(
    core: &LinearCore,
    flows: &GridFlows,
    k: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Option<CertSampledTube> {
    let h = flows.h;
    let grid = flows.points.len() + 1;
    let chol = Cholesky::new(p.clone())?;
    let l = chol.l();
    let lt = l.transpose();
    let linv_t = l.clone().try_inverse()?.transpose();
    let pp = |x: &DMatrix<f64>| norm2(&(&lt * x * &linv_t));
    let tp = |x: &DMatrix<f64>| norm2(&(&lt * x));
    let s = &lt * &core.a * &linv_t;
    let sym = (&s + s.transpose()) * 0.5;
    let a = SymmetricEigen::new(sym).eigenvalues.max().max(0.0);
    let growth =
        a * (1.0 + CONSTANT_INFLATION) + CONSTANT_INFLATION * norm2(&s) + f64::MIN_POSITIVE;
    let bk = &core.b * k;
    let bk_pp = claim(pp(&bk));
    let bk_2p = claim(tp(&bk));
    let b_2p = claim(tp(&core.b));
    let k_norm = claim(norm2(k));
    let m_of = |(phi, gb): &(DMatrix<f64>, DMatrix<f64>)| phi + gb * k;
    let lambda = claim(pp(&m_of(&flows.at_h)));
    let w = h / grid as f64;
    let mut gmax: f64 = 1.0; // M(0) = I
    for f in &flows.points {
        gmax = gmax.max(pp(&m_of(f)));
    }
    let mu = claim((growth * w).exp() * (claim(gmax) + w * bk_pp));
    let eh = (growth * h).exp();
    Some(CertSampledTube {
        growth,
        bk_pp,
        bk_2p,
        b_2p,
        k_norm,
        lambda,
        mu,
        beta: claim(h * eh * bk_2p),
        gamma: claim(h * eh * b_2p),
        thetadot_max: None,
    })
}

/// The zero dynamics' part of the hold mismatch (DESIGN.md §4.2): `c = sqrt(a² + b²)/I`, the
/// largest `|θ̈|` per unit of plant input, and `θ̇_0`.
#[derive(Clone, Copy, Debug)]
pub struct HoldMismatch {
    /// `|θ̈| ≤ c ‖F‖`.
    pub c: f64,
    /// `θ̇` at Init (fixed).
    pub thetadot0: f64,
}

impl HoldMismatch {
    /// The rigid object's; `None` for plants without zero dynamics (no hold mismatch).
    pub fn of(scenario: &Scenario) -> Option<Self> {
        let seam = scenario.plant.seam();
        let z = seam.zero_dynamics()?;
        let [_, rate] = z.coords();
        // θ̈ is linear in the input with a row of norm c whatever θ is (R(θ) is orthogonal).
        let t1 = z.field([0.0, 0.0], [1.0, 0.0])[1];
        let t2 = z.field([0.0, 0.0], [0.0, 1.0])[1];
        Some(Self {
            c: t1.hypot(t2) * (1.0 + CONSTANT_INFLATION),
            thetadot0: scenario.init.base_state[rate],
        })
    }
}

/// The mismatch bound `Δ_k` of one step (DESIGN.md §4.2) for commands of norm at most `wn`
/// (`‖ω*_k‖ + ρ_k`): `D`, and for the rigid object (`hold`) also the hold angle's share
/// `ϑ_k wn`, `ϑ_k = E + h |θ̇|_k + h² τ_k / 2`, `τ_k = c (wn + D)`; the enclosure of `θ̇`
/// (`thetadot`, from `θ̇_0`) grows by `h τ_k` either way.
pub fn mismatch(
    hold: Option<HoldMismatch>,
    thetadot: &mut Option<(f64, f64)>,
    wn: f64,
    d: f64,
    e: f64,
    h: f64,
) -> f64 {
    match (hold, thetadot.as_mut()) {
        (Some(m), Some((lo, hi))) => {
            let w = lo.abs().max(hi.abs());
            let tau = m.c * (wn + d);
            let angle = e + h * w + h * h * tau / 2.0;
            *lo -= h * tau;
            *hi += h * tau;
            d + angle * wn
        }
        _ => d,
    }
}

/// The outcome of the recursion of DESIGN.md §4.2 from one `r_0`.
#[derive(Clone, Debug, PartialEq)]
pub struct Recursion {
    /// The goal step `k_g` (the first sample at which the grown output is inside Goal).
    pub goal_step: usize,
    /// The radius at `k_g`.
    pub r_goal: f64,
    /// The largest `|θ̇|` of the enclosure over steps `0..=k_g` (rigid object).
    pub thetadot_max: Option<f64>,
}

/// Everything the recursion needs besides `r_0`.
pub struct TubeData<'a> {
    /// The nominal with its clearances and margins.
    pub candidate: &'a Candidate,
    /// `‖d_k‖_P` per step.
    pub defects: Vec<f64>,
    /// The constants.
    pub constants: &'a CertSampledTube,
    /// `σ_y`, `σ_u`.
    pub sigma: (f64, f64),
    /// `D`, `E`.
    pub spec: &'a SampledSpec,
    /// The rigid object's hold mismatch.
    pub hold: Option<HoldMismatch>,
}

impl TubeData<'_> {
    /// Runs the recursion of DESIGN.md §4.2 from `r0` (with the budgets less
    /// [`CLEARANCE_SAFETY`]): the goal step and radius, or the first step that fails.
    pub fn run(&self, r0: f64) -> Result<Recursion, String> {
        let c = self.candidate;
        let s = self.constants;
        let (sy, su) = self.sigma;
        let (d, e) = (self.spec.disturbance, self.spec.state_error);
        let h = c.nominal.h;
        let keep = 1.0 - CLEARANCE_SAFETY;
        let mut r = r0;
        let mut thetadot = self.hold.map(|m| (m.thetadot0, m.thetadot0));
        let mut tmax: f64 = 0.0;
        for k in 0..c.goal_margin.len() {
            let wabs = thetadot.map(|(lo, hi)| lo.abs().max(hi.abs()));
            if let Some(w) = wabs {
                tmax = tmax.max(w);
            }
            if k >= c.first_goal && c.goal_margin[k] > 0.0 && sy * r <= c.goal_margin[k] * keep {
                return Ok(Recursion {
                    goal_step: k,
                    r_goal: r,
                    thetadot_max: wabs.map(|_| claim(tmax)),
                });
            }
            if k >= c.step_clearance.len() {
                break;
            }
            let rho = su * r + s.k_norm * e;
            if !(rho <= c.input_margin[k] * keep) {
                return Err(format!(
                    "input bound at step {k}: command deviation {rho:.4} > margin {:.4}",
                    c.input_margin[k]
                ));
            }
            let delta = mismatch(
                self.hold,
                &mut thetadot,
                c.nominal.omega[k].norm() + rho,
                d,
                e,
                h,
            );
            let between = s.mu * r + s.beta * e + s.gamma * delta;
            if !(sy * between <= c.step_clearance[k] * keep) {
                return Err(format!(
                    "unsafe clearance at step {k}: σ_y ρ = {:.4} > {:.4}",
                    sy * between,
                    c.step_clearance[k]
                ));
            }
            r = s.lambda * r + s.beta * e + s.gamma * delta + self.defects[k];
            if !r.is_finite() {
                return Err(format!("radius not finite at step {k}"));
            }
        }
        Err("Goal is not reached with the grown tube".into())
    }

    /// The largest `r_0 ≤ r_max` (to a relative 1e-4, by bisection; feasibility is monotone in
    /// `r_0`) whose recursion succeeds, with its outcome.
    pub fn largest_r0(&self, r_max: f64) -> Result<(f64, Recursion), String> {
        if let Ok(out) = self.run(r_max) {
            return Ok((r_max, out));
        }
        let tiny = r_max * 1e-6;
        let mut best = match self.run(tiny) {
            Ok(out) => (tiny, out),
            Err(e) => return Err(format!("no tube even from r_0 ≈ 0: {e}")),
        };
        let (mut lo, mut hi) = (tiny, r_max);
        while hi - lo > 1e-4 * hi {
            let mid = 0.5 * (lo + hi);
            match self.run(mid) {
                Ok(out) => {
                    lo = mid;
                    best = (mid, out);
                }
                Err(_) => hi = mid,
            }
        }
        Ok(best)
    }
}

/// A sampled tube found by [`search`]: `K`, `P`, the gains, the constants and the recursion.
#[derive(Clone, Debug)]
pub struct SampledFit {
    /// `K`.
    pub k: DMatrix<f64>,
    /// `P`.
    pub p: DMatrix<f64>,
    /// `σ_y`, `σ_u`.
    pub sigma_y: f64,
    /// `σ_u`.
    pub sigma_u: f64,
    /// The covered `τ` of `P` at `r_0 = 1`.
    pub tau: f64,
    /// The constants (with `thetadot_max` for the rigid object).
    pub constants: CertSampledTube,
    /// The initial radius.
    pub r0: f64,
    /// The goal step.
    pub goal_step: usize,
    /// `(λ, ϱ)` of the best program.
    pub searched: (f64, f64),
}

/// The search of DESIGN.md §4.2 for one nominal (`flows`: [`GridFlows`] of `spec.grid`): over `λ` ([`ALPHA_GRID`]) and the floor
/// `ϱ` ([`FLOOR_GRID`]), the SDP with budgets from the predicted radii, the constants, the
/// largest `r_0`; the largest covered disk `r_0² τ` wins.
pub fn search(
    scenario: &Scenario,
    core: &LinearCore,
    zoh: &Zoh,
    pi: &DMatrix<f64>,
    flows: &GridFlows,
    cand: &Candidate,
    spec: &SampledSpec,
) -> Result<SampledFit, String> {
    let h = scenario.h;
    let hold = HoldMismatch::of(scenario);
    let defects_raw = cand.nominal.defects(zoh);
    let disturbed = spec.disturbance > 0.0 || spec.state_error > 0.0 || hold.is_some();
    let floors: &[f64] = if disturbed { FLOOR_GRID } else { &[0.0] };
    let mismatch = typical_mismatch(cand, spec, hold);
    let mut best: Option<SampledFit> = None;
    let mut last = String::from("no program was solved");
    let try_at = |best: &mut Option<SampledFit>, last: &mut String, alpha: f64, floor: f64| {
        let lambda = (-alpha * h).exp();
        let Some((rho_y, rho_u)) = budgets(cand, lambda, floor) else {
            *last = format!("no budgets at λ = {lambda:.5}, ϱ = {floor}");
            return;
        };
        // γ ≈ h ‖B‖_{2→P} (e^{ah} ≈ 1): the floor ϱ = γΔ/(1 − λ) with Δ ≈ `mismatch`.
        let gain_b = (mismatch > 0.0).then(|| floor * (1.0 - lambda) / (h * mismatch * 1.05));
        let sol = match solve_sampled(&SampledProblem {
            a: &core.a,
            b: &core.b,
            c: &core.cy,
            pi,
            phi: &zoh.phi,
            gamma_b: &zoh.gamma_b,
            lambda,
            gain_b,
            rho_y,
            rho_u,
        }) {
            Ok(s) => s,
            Err(e) => {
                *last = format!("λ = {lambda:.5}, ϱ = {floor}: {e}");
                return;
            }
        };
        let Some(mut constants) = constants_on(core, flows, &sol.k, &sol.p) else {
            return;
        };
        let chol = match Cholesky::new(sol.p.clone()) {
            Some(c) => c,
            None => return,
        };
        let defects: Vec<f64> = defects_raw
            .iter()
            .map(|d| claim((chol.l().transpose() * d).norm()))
            .collect();
        let data = TubeData {
            candidate: cand,
            defects,
            constants: &constants,
            sigma: (sol.sigma_y, sol.sigma_u),
            spec,
            hold,
        };
        let (r0, out) = match data.largest_r0(R0_MAX) {
            Ok(x) => x,
            Err(e) => {
                *last = format!("λ = {lambda:.5}, ϱ = {floor}: {e}");
                return;
            }
        };
        let r0 = r0 * (1.0 - 1e-6);
        constants.thetadot_max = out.thetadot_max;
        let covered = r0 * r0 * sol.tau;
        if best.as_ref().is_none_or(|b| covered > b.r0 * b.r0 * b.tau) {
            *best = Some(SampledFit {
                k: sol.k,
                p: sol.p,
                sigma_y: sol.sigma_y,
                sigma_u: sol.sigma_u,
                tau: sol.tau,
                constants,
                r0,
                goal_step: out.goal_step,
                searched: (lambda, floor),
            });
        }
    };
    // Alternating coordinate search over the grid (16 of its 36 programs): every λ at a middle
    // floor, every floor at the best λ, every λ at the best floor; the whole grid when the
    // middle floor admits no tube.
    let mut tried = std::collections::HashSet::new();
    let mut at = |best: &mut Option<SampledFit>, last: &mut String, ai: usize, fi: usize| {
        if tried.insert((ai, fi)) {
            try_at(best, last, ALPHA_GRID[ai], floors[fi]);
        }
    };
    let index = |best: &Option<SampledFit>| {
        best.as_ref().map(|b| {
            let ai = ALPHA_GRID
                .iter()
                .position(|&a| (-a * h).exp() == b.searched.0)
                .unwrap_or(0);
            let fi = floors.iter().position(|&f| f == b.searched.1).unwrap_or(0);
            (ai, fi)
        })
    };
    let mid = floors.len() / 2;
    for ai in 0..ALPHA_GRID.len() {
        at(&mut best, &mut last, ai, mid);
    }
    if best.is_none() {
        // Nothing at the middle floor (a large D wants a higher one, a small D a lower one):
        // the whole grid.
        for ai in 0..ALPHA_GRID.len() {
            for fi in 0..floors.len() {
                at(&mut best, &mut last, ai, fi);
            }
        }
    }
    for sweep in 0..2 {
        let Some((ai, fi)) = index(&best) else { break };
        if sweep == 0 {
            for f in 0..floors.len() {
                at(&mut best, &mut last, ai, f);
            }
        } else {
            for a in 0..ALPHA_GRID.len() {
                at(&mut best, &mut last, a, fi);
            }
        }
    }
    best.ok_or_else(|| format!("no sampled tube: {last}"))
}

/// The SDP's budgets `(ρ_y, ρ_u)` at `(λ, ϱ)` from the predicted radii
/// `r_k = λ^k + ϱ(1 − λ^k)` (`r_0 = 1`), for the goal step that maximises `ρ_y`.
fn budgets(c: &Candidate, lambda: f64, floor: f64) -> Option<(f64, f64)> {
    let keep = 1.0 - CLEARANCE_SAFETY;
    let mut obstacle = f64::INFINITY;
    let mut input = f64::INFINITY;
    let mut best: Option<(f64, f64)> = None;
    let mut lk = 1.0;
    for k in 0..c.goal_margin.len() {
        let r = lk + floor * (1.0 - lk);
        if k >= c.first_goal && c.goal_margin[k] > 0.0 {
            let rho_y = obstacle.min(c.goal_margin[k] / r) * keep;
            if rho_y > 0.0 && input > 0.0 && best.is_none_or(|b| rho_y > b.0) {
                best = Some((rho_y, input * keep));
            }
        }
        if k < c.step_clearance.len() {
            // Between samples the radius is about r + ϱ(1 − λ) (the mismatch of one step).
            obstacle = obstacle.min(c.step_clearance[k] / (r + floor * (1.0 - lambda)));
            input = input.min(c.input_margin[k] / r);
            if !(obstacle > 0.0 && input > 0.0) {
                break;
            }
        }
        lk *= lambda;
    }
    best.filter(|b| b.0.is_finite() && b.1.is_finite())
}

/// The mismatch `Δ_k` of DESIGN.md §4.2 averaged over the steps before Goal, for a tube of
/// radius 0 (the disturbance plus the hold mismatch the nominal's own command causes): what
/// the disturbance gain of the program is chosen for.
fn typical_mismatch(c: &Candidate, spec: &SampledSpec, hold: Option<HoldMismatch>) -> f64 {
    let (d, e) = (spec.disturbance, spec.state_error);
    let Some(m) = hold else { return d };
    let h = c.nominal.h;
    let steps = c.first_goal.clamp(1, c.nominal.omega.len().max(1));
    let mut thetadot = m.thetadot0.abs();
    let mut sum = 0.0;
    for w in c.nominal.omega.iter().take(steps) {
        let wn = w.norm();
        let tau = m.c * (wn + d);
        sum += d + (e + h * thetadot + h * h * tau / 2.0) * wn;
        thetadot += h * tau;
    }
    sum / steps as f64
}
