//! The independent checker of playsafe certificates (DESIGN.md §4).
//!
//! It shares no code with the synthesis crates: it reads the format with its own serde types,
//! derives the linear core `dq/dt = A q + c + B ω`, `y = C q` from the plant kind with its own
//! model (module `plant`, DESIGN.md §3: the 4-state plants there, each flat plant one module,
//! `plant/quadrotor.rs` and `plant/car.rs`), verifies the LMIs exactly in rational arithmetic
//! (LDLᵀ), the tubes with outward-rounded interval Taylor enclosures of `e^{As}` (module
//! `tube`; robust sampled-data tubes, DESIGN.md §4.2, module `sampled`), and the cover proof
//! exactly (module `cover`).
//!
//! Per trajectory (`N` = 4 for the point mass, the rigid object and the car, 8 for the
//! quadrotor):
//!
//! 1. shapes (`q` rows of `N`, `ω` rows of 2, `K` 2×`N`, `P` `N`×`N` exactly symmetric),
//!    `k_g h ≤ T_max`, the init offset in `D` and the ellipse centred on it (on its position,
//!    for an Init over the car's heading);
//! 2. the initial state: `q*_0` is the core state of `x0(d_i)`, exactly for the 4-state plants
//!    (`q = x[0..4]`); for a flat plant exactly in the varied positions, and up to a constant
//!    `ε` elsewhere, enclosed with intervals (interval `sin`/`cos`): the quadrotor's
//!    `ε = Ξ⁻¹(x0, z0) − q*_0`, the car's `ε = T(x0) − q*_0`, `T(x) = (X, Y, v cos θ, v sin θ)`,
//!    with `v` inside the speed band; the radius recursion then starts at `r0 + ‖ε‖_P`;
//! 3. exactly: `P ≻ 0`, `−((A+BK)ᵀP + P(A+BK) + 2αP) ⪰ 0` (not for a sampled certificate,
//!    item 6), `[σ_y² I, C; Cᵀ, P] ⪰ 0`,
//!    `[σ_u² I, K; Kᵀ, P] ⪰ 0`, and for a flat plant `[σ_q[i]², e_iᵀ; e_i, P] ⪰ 0` for each
//!    `i` (so `|e_i| ≤ r σ_q[i]` on `‖e‖_P ≤ r`); the stated ellipse `S ⪯ m ⪯ (1 + 10⁻⁹) S`,
//!    `S = ΠᵀPΠ / r0²` (module `lmi`);
//! 4. per step `k` with radius `r_k`: the input bound — `‖ω*_k‖ + r_k σ_u ≤ max` (or the
//!    point mass' box) for the 4-state plants; for a flat plant, on each sub-interval, its band
//!    maps over the tube box (the swept nominal box grown by `r_k σ_q`, and `ω*_k ± r_k σ_u`)
//!    lie inside their bands: the quadrotor's plant input `Υ = (u1, u2)` inside the thrust and
//!    `u2` bands (the thrust band's lower end > 0 keeps the flat map regular along the whole
//!    tube, condition (C1)); the car's speed `s = ‖(Ẋ, Ẏ)‖` inside `[v_min, v_max]`
//!    (`v_min > 0`: regularity), `a` inside `[a_lo, a_hi]` and `tan δ` inside an inner
//!    enclosure of `[tan δ_lo, tan δ_hi]`. Each map is enclosed by the naive interval
//!    evaluation intersected, where that alone leaves a band, with the centred (mean-value)
//!    form composed through the feedback `ω = ω*_k + K e` (interval gradients by forward-mode
//!    differentiation, module `dual`); where that still leaves a band, with the conditioned
//!    slices of module `slices` (DESIGN.md §2.1): the tube ellipsoid cut along one coordinate
//!    `e_i` into 32 slices, on each of which every other coordinate and `K e` lie within an
//!    exactly verified conditional spread around `β e_i`, tried coordinate by coordinate and
//!    intersected in. The swept output grown by `r_k σ_y` avoids every unsafe
//!    set; the defect `d_k = q̄_k(h) − q*_{k+1}` is small and
//!    `r_{k+1} = e^{−αh} r_k + ‖d_k‖_P` (bounded above);
//! 5. the goal: `C q*_{k_g}` grown by `r_{k_g} σ_y` inside Goal;
//! 6. a robust sampled-data certificate (DESIGN.md §4.2, module `sampled`; top-level
//!    `sampled` present): first, once, its loop — `period = h` exactly, `hold` zero-order,
//!    `0 ≤ D, E ≤ 10⁶`, grid `1 ≤ J ≤ 1024`, the point mass or the rigid object (the quadrotor
//!    and the car have none), for the rigid object Init fixing `θ, θ̇`; per trajectory its `sampled`
//!    constants present, `α = 0` (the decay LMI is not claimed), `thetadot_max` exactly for
//!    the rigid object, and each constant of the table of claims: `growth`, `bk_pp`, `bk_2p`,
//!    `b_2p`, `k_norm` by exact LMIs, `λ ≥ ‖M(h)‖_{P→P}` (`M(s) = Φ(s) + Γ(s)BK`) by an exact
//!    LMI on the midpoint of its enclosure plus `sqrt(tr P tr P⁻¹) ‖R‖_F` for its radii, `μ`
//!    the same on the grid `s_j = j h / J`, `β ≥ h e^{ah} bk_2p`, `γ ≥ h e^{ah} b_2p`; then
//!    the sampled tube in place of 4–5: per step the input bound with
//!    `ρ_k = σ_u r_k + k_norm E`, the mismatch `Δ_k` (`D`; rigid object `D` plus the hold
//!    angle times `‖ω*_k‖ + ρ_k`, with the `θ̇` enclosure and `|θ̇| ≤ thetadot_max`), the
//!    swept output grown by `σ_y (μ r_k + β E + γ Δ_k)` avoiding every unsafe set,
//!    `r_{k+1} = λ r_k + β E + γ Δ_k + ‖d_k‖_P`, and the goal as in 5.
//!
//! Then the cover proof: the cells tile the box of `D` and every vertex of a covered cell lies
//! in `{d : (d − d_i)ᵀ P[v][v] (d − d_i) ≤ r0²}`, `v` the `q` indices of the varied coordinates.
//! For an Init over the car's heading (`init.vary = [0, 1, 2]`, `d = (X, Y, θ)` in a 3-D box,
//! module `heading`; the ellipse of 1 and 3 is the XY one at `θ_i`, `v = [0, 1]`) the cells
//! are `[X, Y, θ]` boxes: their distinct heading intervals tile the heading range, each such
//! slab's cells tile the XY box of `D`, and each covered cell's stated `0 ≤ ρ < r0` bounds
//! `‖(0, w)‖_P` at the vertices of the interval box of `w = v (cos θ, sin θ) − q*_0[2..4]` over
//! its heading interval, its XY vertices lying in the shrunk ellipse of `r0 − ρ`, exactly.
//!
//! Around the proof, what it is bound to (DESIGN.md §4.1, module `binding`): first the
//! embedded scenario against the scenario file it names (module `scenario`, the checker's own
//! reading of the TOML), last each cited episode against its recording and each dataset
//! file's SHA-256 (module `provenance`, with its own MCAP reading). Every file is opened
//! through module `files` (names confined to the dataset root, regular files only, reads
//! capped), and every count and amount of work is bounded before the work starts.
#![warn(missing_docs)]

mod binding;
mod boxes;
mod cover;
mod dual;
mod exact;
mod files;
mod format;
mod geometry;
mod heading;
mod interval;
mod lmi;
mod offsets;
mod plant;
mod provenance;
mod sampled;
mod scenario;
mod slices;
mod tube;

pub use binding::{Binding, CheckOptions, DataBound, ScenarioBound, ScenarioSource, Verdict};
use exact::{q, qi};
use format::{Cert, Domain, Sane, Scenario, Set, Traj};
use geometry::{check_sets, Budget};
use interval::{up_add, I};
use offsets::Pi;
use plant::Bound;
use plant::Core;
pub use plant::{state_names, KINDS as PLANT_KINDS};
use std::path::Path;
use tube::{check_tube, flow, im, p_norm_upper, Flow};

/// Largest certificate file accepted (bytes).
pub const MAX_BYTES: usize = 64 << 20;
/// Largest number of trajectories.
pub const MAX_TRAJECTORIES: usize = 10_000;
/// Largest total number of samples (`q` rows) over all trajectories.
pub const MAX_SAMPLES: usize = 1_000_000;
/// Largest number of coverage cells.
pub const MAX_CELLS: usize = 2_000_000;
/// Work units of one sample of a 4-state plant: its 64 sub-intervals' interval enclosures cost
/// about as much as 200 unsafe-vertex tests (measured: ~60 µs against ~0.3 µs per vertex on
/// one core of the reference machine).
pub const SAMPLE_UNITS: usize = 200;
/// Largest amount of work, in units of one unsafe-vertex test on one sample: samples ×
/// (`SAMPLE_UNITS` × the plant's per-sample cost, `plant::sample_cost`: 1 for a 4-state plant,
/// 6 for the car, 14 for the quadrotor, + unsafe-set vertices) for the tube checks, plus
/// trajectories × (their exact LMIs, `plant::trajectory_units`, with a sampled certificate's
/// `J + 6` more, + goal vertices), plus every polygon vertex once for the convexity checks. At the limit a check takes about 8 s on one core of the reference
/// machine (2 vCPU); more is refused.
pub const MAX_WORK: usize = 25_000_000;

/// Reads and checks a certificate file: only a regular file is read (a device, FIFO or
/// folder is refused without blocking), and at most [`MAX_BYTES`] bytes are read.
pub fn check_file(path: &Path, opts: &CheckOptions) -> Verdict {
    let bytes = match files::read_capped(path, MAX_BYTES as u64) {
        Ok(b) => b,
        Err(e) => return Verdict::Unreadable(e),
    };
    match String::from_utf8(bytes) {
        Ok(s) => check_str(&s, opts),
        Err(_) => Verdict::Unreadable(format!("{}: not UTF-8 text", path.display())),
    }
}

/// Checks a certificate given as JSON text.
pub fn check_str(json: &str, opts: &CheckOptions) -> Verdict {
    if json.len() > MAX_BYTES {
        return Verdict::Unreadable(format!("input larger than {MAX_BYTES} bytes"));
    }
    if let Err(e) = serde_json::from_str::<Sane>(json) {
        return Verdict::Unreadable(e.to_string());
    }
    let cert: Cert = match serde_json::from_str(json) {
        Ok(c) => c,
        Err(e) => return Verdict::Unreadable(e.to_string()),
    };
    if cert.format != "playsafe-cert/1" {
        return Verdict::Unreadable(format!("unsupported format \"{}\"", cert.format));
    }
    if let Err(e) = within_limits(&cert) {
        return Verdict::Unreadable(e);
    }
    let scenario = match binding::bind_scenario(&cert.scenario, &opts.scenario) {
        Ok(Ok(b)) => b,
        Ok(Err(mismatch)) => return Verdict::Invalid(mismatch),
        Err(e) => return Verdict::Unreadable(e),
    };
    if let Err(e) = check_cert(&cert) {
        return Verdict::Invalid(e);
    }
    match binding::bind_data(&cert.trajectories, cert.scenario.h, opts) {
        Ok(data) => Verdict::Valid(Binding { scenario, data }),
        Err(e) => Verdict::Invalid(e),
    }
}

/// The size limits, before any work: counts, and the geometric work of [`MAX_WORK`].
fn within_limits(cert: &Cert) -> R<()> {
    let samples: usize = cert.trajectories.iter().map(|t| t.q.len()).sum();
    if cert.trajectories.len() > MAX_TRAJECTORIES
        || samples > MAX_SAMPLES
        || cert.coverage.cells.len() > MAX_CELLS
    {
        return Err(format!(
            "limits exceeded: {} trajectories (≤ {MAX_TRAJECTORIES}), {samples} samples (≤ {MAX_SAMPLES}), {} cells (≤ {MAX_CELLS})",
            cert.trajectories.len(),
            cert.coverage.cells.len()
        ));
    }
    let size = |u: &Set| match u {
        Set::Disk { .. } => 1,
        Set::Polygon { vertices } => vertices.len(),
    };
    let verts: usize = cert.scenario.unsafe_sets.iter().map(size).sum();
    let goal = size(&cert.scenario.goal);
    let cost = plant::sample_cost(&cert.scenario.plant);
    let grid = cert.sampled.as_ref().map(|s| s.grid);
    let per_trajectory = plant::trajectory_units(&cert.scenario.plant, grid);
    let work = samples
        .saturating_mul(verts.saturating_add(cost.saturating_mul(SAMPLE_UNITS)))
        .saturating_add(
            cert.trajectories
                .len()
                .saturating_mul(goal + per_trajectory),
        )
        .saturating_add(verts)
        .saturating_add(goal);
    if work > MAX_WORK {
        return Err(format!(
            "limits exceeded: {samples} samples × ({verts} unsafe vertices + {}) + {} trajectories × ({goal} goal vertices + {per_trajectory}) > {MAX_WORK} work units (about 8 s of checking)",
            cost * SAMPLE_UNITS,
            cert.trajectories.len()
        ));
    }
    Ok(())
}

type R<T> = Result<T, String>;

fn check_cert(c: &Cert) -> R<()> {
    let s = &c.scenario;
    let core = plant::core(&s.plant)?;
    if !(s.h > 0.0 && s.t_max > 0.0) {
        return Err(format!(
            "h = {} and t_max = {} must be positive",
            s.h, s.t_max
        ));
    }
    let init = &s.init;
    if init.base_state.len() != core.nx || init.extension.len() != core.nz {
        let need = if core.nz == 0 {
            "must be empty".to_string()
        } else {
            format!("plant needs {}", core.nz)
        };
        return Err(format!(
            "init: base_state has {} entries (plant has {}), extension {} ({need})",
            init.base_state.len(),
            core.nx,
            init.extension.len()
        ));
    }
    // An Init over the car's heading (module `heading`): its positions are q[0], q[1].
    // Otherwise each varied coordinate has its own column of Π (module `offsets`).
    let heading = heading::is_heading(&core, &init.vary);
    let distinct = |v: &[usize]| v.iter().enumerate().all(|(k, i)| !v[..k].contains(i));
    let pi: Option<Pi> = match init.vary[..] {
        _ if heading => Some(Pi::positions()),
        ref v if (2..=boxes::MAX_DIM).contains(&v.len()) && distinct(v) => v
            .iter()
            .map(|&i| core.vary_column(i).cloned())
            .collect::<Option<Vec<_>>>()
            .map(|cols| Pi { cols }),
        _ => None,
    };
    let pi = pi.ok_or_else(|| {
        let only = if init.vary[..] == heading::VARY {
            " (varying [0, 1, 2] as X, Y and the heading theta is the car's only)"
        } else {
            ""
        };
        format!(
            "init.vary {:?}: must be {}{only}",
            init.vary, core.vary_rule
        )
    })?;
    let p = pi.len();
    if let Some(flat) = &core.flat {
        // The flat map's domain (the quadrotor's u1 > 0, the car's speed band, |θ| ≤ 4),
        // reported once for the scenario.
        flat.core_state(&init.base_state, &init.extension)?;
    }
    let bound = plant::bound(&core, &s.input)?;
    match &init.domain {
        _ if heading => heading::check_domain(&init.domain)?,
        Domain::Box { lower, upper } if lower.len() == p && upper.len() == p => {}
        Domain::Disk { center, radius } if p == 2 && center.len() == 2 && *radius > 0.0 => {}
        _ => {
            return Err(format!(
                "Init domain must be a {p}-dimensional box{}",
                if p == 2 {
                    " or a disk with a positive radius"
                } else {
                    " (a disk is 2-D only)"
                }
            ))
        }
    }
    check_sets(s)?;
    let flow = flow(&core.a, s.h)?;
    let lp = sampled::header(c, &core)?;
    let mut ids = std::collections::HashMap::new();
    for (i, t) in c.trajectories.iter().enumerate() {
        if ids.insert(t.id, i).is_some() {
            return Err(format!("duplicate trajectory id {}", t.id));
        }
    }
    // The trajectories are independent: check them in parallel, report the first failure in
    // certificate order (the same verdict as a sequential check).
    // (The exact polygon fallback draws on one shared budget: when it runs out, which
    // trajectory reports it may vary, the refusal does not.)
    use rayon::prelude::*;
    let budget = Budget::new();
    let results: Vec<R<()>> = c
        .trajectories
        .par_iter()
        .map(|t| {
            check_traj(s, &core, &flow, t, &bound, &pi, lp.as_ref(), &budget)
                .map_err(|e| format!("trajectory {}: {e}", t.id))
        })
        .collect();
    results.into_iter().collect::<R<()>>()?;
    if heading {
        heading::check_coverage(c, &ids)
    } else if p >= 3 {
        boxes::check_coverage(c, &ids, &pi)
    } else {
        cover::check_coverage(c, &ids, &pi)
    }
}

#[allow(clippy::too_many_arguments)]
fn check_traj(
    s: &Scenario,
    core: &Core,
    flow: &Flow,
    t: &Traj,
    bound: &Bound,
    pi: &Pi,
    lp: Option<&sampled::Loop>,
    budget: &Budget,
) -> R<()> {
    check_shape(s, core, t)?;
    let eps = check_start(s, core, t, pi)?;
    let tc = sampled::constants(lp, t)?;
    lmi::check_lmis(core, t, tc.is_none())?;
    lmi::check_ellipse(t, pi)?;
    let r = match eps {
        None => t.r0,
        Some(eps) => {
            let en = p_norm_upper(&im(&t.p), &eps);
            if !(en < 1e-3) {
                return Err(format!(
                    "q_0 = {:?} is not {}: ‖ε‖_P ≤ {en:e}",
                    t.q[0],
                    core.flat.map_or("", |f| f.start_map())
                ));
            }
            up_add(t.r0, en)
        }
    };
    match (lp, tc) {
        (Some(lp), Some(tc)) => {
            sampled::check_constants(core, flow, t, s.h, lp, tc)?;
            sampled::check_tube(s, core, flow, t, bound, r, lp, tc, budget)
        }
        _ => check_tube(s, core, flow, t, bound, r, budget),
    }
}

/// Shapes and scalars (check 1).
fn check_shape(s: &Scenario, core: &Core, t: &Traj) -> R<()> {
    let (n, kg) = (core.n, t.goal_step as usize);
    if kg < 1
        || t.q.len() != kg + 1
        || t.omega.len() != kg
        || t.q.iter().any(|r| r.len() != n)
        || t.omega.iter().any(|r| r.len() != 2)
    {
        return Err(format!(
            "shape: goal_step {kg}, {} q rows (need goal_step+1 of length {n}), {} omega rows (need goal_step of length 2)",
            t.q.len(),
            t.omega.len()
        ));
    }
    if t.k.len() != 2
        || t.k.iter().any(|r| r.len() != n)
        || t.p.len() != n
        || t.p.iter().any(|r| r.len() != n)
    {
        return Err(format!("shape: K must be 2×{n} and P {n}×{n}"));
    }
    if (0..n).any(|i| (0..n).any(|j| t.p[i][j] != t.p[j][i])) {
        return Err("P is not exactly symmetric".into());
    }
    if qi(kg as i64) * q(s.h) > q(s.t_max) {
        return Err(format!(
            "goal step {kg} · h = {} exceeds t_max = {}",
            kg as f64 * s.h,
            s.t_max
        ));
    }
    if !(t.alpha >= 0.0
        && t.r0 > 0.0
        && t.sigma_y >= 0.0
        && t.sigma_u >= 0.0
        && t.alpha.is_finite()
        && t.r0.is_finite())
    {
        return Err(format!(
            "need α ≥ 0, r0 > 0, σ ≥ 0: α = {}, r0 = {}, σ_y = {}, σ_u = {}",
            t.alpha, t.r0, t.sigma_y, t.sigma_u
        ));
    }
    let nq = if core.flat.is_some() { n } else { 0 };
    if t.sigma_q.len() != nq {
        return Err(if nq == 0 {
            format!(
                "sigma_q has {} entries: it must be absent for {}",
                t.sigma_q.len(),
                core.kind
            )
        } else {
            format!(
                "sigma_q has {} entries: {} needs {nq}",
                t.sigma_q.len(),
                core.kind
            )
        });
    }
    if !t.sigma_q.iter().all(|x| *x >= 0.0) {
        return Err(format!("sigma_q {:?}: need σ_q ≥ 0", t.sigma_q));
    }
    Ok(())
}

/// The initial state (check 2): the offset `d_i` lies in `D`, the ellipse is centred on it,
/// and `q*_0` is the core state of `x0(d_i)` — exactly for the 4-state plants
/// (`q = x[0..4]`, returns `None`); for a flat plant exactly in the lead coordinates of `Π`'s
/// columns (which copy the varied ones), and the enclosure of `ε = q(x0(d_i)) − q*_0` is
/// returned (the quadrotor's `q = Ξ⁻¹(x, z)`, the car's `q = T(x)`). Since these maps are
/// affine in the varied coordinates with the slopes `Π` (module `offsets`), every covered `d`
/// starts at `e(0) = Π(d − d_i) + ε`. An Init over the
/// car's heading has `d_i = (X_i, Y_i, θ_i)` and its ellipse, the XY one at `θ_i`, centred on
/// `(X_i, Y_i)`; its cover bounds `e(0)` itself (module `heading`).
fn check_start(s: &Scenario, core: &Core, t: &Traj, pi: &Pi) -> R<Option<Vec<I>>> {
    let d = &t.init_offset;
    let p = s.init.vary.len();
    if d.len() != p {
        return Err(format!(
            "init_offset {d:?} has {} entries: Init varies {p} coordinates",
            d.len()
        ));
    }
    // The stated ellipse lives in D (in p ≥ 3 dimensions an ellipsoid), except over a heading
    // (the XY ellipse at the trajectory's own heading).
    let centred_on = if pi.len() == p { &d[..] } else { &d[..2] };
    if t.ellipse.center[..] != centred_on[..] {
        return Err(if pi.len() == p {
            format!(
                "ellipse center {:?} ≠ init_offset {:?}",
                t.ellipse.center, d
            )
        } else {
            format!(
                "ellipse center {:?} ≠ the position {:?} of init_offset {d:?}",
                t.ellipse.center,
                &d[..2]
            )
        });
    }
    if !in_domain(&s.init.domain, d)? {
        return Err(format!("init_offset {d:?} outside Init's domain"));
    }
    let mut x0 = s.init.base_state.clone();
    for (j, &i) in s.init.vary.iter().enumerate() {
        x0[i] = d[j];
    }
    let Some(flat) = &core.flat else {
        if t.q[0][..] != x0[..4] {
            return Err(format!(
                "q_0 = {:?} ≠ q(x0(init_offset)) = {:?}",
                t.q[0],
                &x0[..4]
            ));
        }
        return Ok(None);
    };
    for (j, i) in pi.leads().into_iter().enumerate() {
        if t.q[0][i] != d[j] {
            return Err(format!(
                "q_0[{i}] = {} ≠ init_offset[{j}] = {} (a varied coordinate that q copies must be exact)",
                t.q[0][i], d[j]
            ));
        }
    }
    let qx = flat.core_state(&x0, &s.init.extension)?;
    Ok(Some(
        qx.iter()
            .zip(&t.q[0])
            .map(|(a, &b)| a.sub(I::pt(b)))
            .collect(),
    ))
}

fn in_domain(dom: &Domain, d: &[f64]) -> R<bool> {
    Ok(match dom {
        Domain::Box { lower, upper } => {
            if lower.len() != d.len() || upper.len() != d.len() {
                return Err(format!("Init domain box must be {}-dimensional", d.len()));
            }
            (0..d.len()).all(|i| lower[i] <= d[i] && d[i] <= upper[i])
        }
        Domain::Disk { center, radius } => {
            if center.len() != 2 || d.len() != 2 || !(*radius > 0.0) {
                return Err("Init domain disk must be 2-dimensional with a positive radius".into());
            }
            let (dx, dy) = (q(d[0]) - q(center[0]), q(d[1]) - q(center[1]));
            &dx * &dx + &dy * &dy <= q(*radius) * q(*radius)
        }
    })
}
