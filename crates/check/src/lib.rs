//! The independent checker of playsafe certificates (DESIGN.md §4).
//!
//! It shares no code with the synthesis crates: it reads the format with its own serde types,
//! derives the linear core `dq/dt = A q + c + B ω`, `y = C q` from the plant kind with its own
//! model (module `plant`, DESIGN.md §3), verifies the LMIs exactly in rational arithmetic
//! (LDLᵀ), the tubes with outward-rounded interval Taylor enclosures of `e^{As}` (module
//! `tube`), and the cover proof exactly (module `cover`).
//!
//! Per trajectory (`N` = 4 for the point mass and the rigid object, 8 for the quadrotor):
//!
//! 1. shapes (`q` rows of `N`, `ω` rows of 2, `K` 2×`N`, `P` `N`×`N` exactly symmetric),
//!    `k_g h ≤ T_max`, the init offset in `D` and the ellipse centred on it;
//! 2. the initial state: `q*_0` is the core state of `x0(d_i)`, exactly for the 4-state plants
//!    (`q = x[0..4]`); for the quadrotor exactly in the varied positions, and up to a constant
//!    `ε = Ξ⁻¹(x0, z0) − q*_0` elsewhere, enclosed with intervals (interval `sin`/`cos`);
//!    the radius recursion then starts at `r0 + ‖ε‖_P`;
//! 3. exactly: `P ≻ 0`, `−((A+BK)ᵀP + P(A+BK) + 2αP) ⪰ 0`, `[σ_y² I, C; Cᵀ, P] ⪰ 0`,
//!    `[σ_u² I, K; Kᵀ, P] ⪰ 0`, and for the quadrotor `[σ_q[i]², e_iᵀ; e_i, P] ⪰ 0` for each `i`
//!    (so `|e_i| ≤ r σ_q[i]` on `‖e‖_P ≤ r`);
//! 4. per step `k` with radius `r_k`: the input bound — `‖ω*_k‖ + r_k σ_u ≤ max` for the
//!    4-state plants; for the quadrotor, on each sub-interval, the plant input `Υ` over the
//!    swept nominal box grown by `r_k σ_q` and `ω*_k ± r_k σ_u` lies inside the thrust and `u2`
//!    bands (the thrust band's lower end > 0 keeps the flat map regular along the whole tube,
//!    condition (C1)); the swept output grown by `r_k σ_y` avoids every unsafe set; the defect
//!    `d_k = q̄_k(h) − q*_{k+1}` is small and `r_{k+1} = e^{−αh} r_k + ‖d_k‖_P` (bounded above);
//! 5. the goal: `C q*_{k_g}` grown by `r_{k_g} σ_y` inside Goal.
//!
//! Then the cover proof: the cells tile the box of `D` and every vertex of a covered cell lies
//! in `{d : (d − d_i)ᵀ P[v][v] (d − d_i) ≤ r0²}`, `v` the `q` indices of the varied coordinates.
#![warn(missing_docs)]

mod cover;
mod exact;
mod format;
mod geometry;
mod interval;
mod plant;
mod tube;

use exact::{ldl, mul, q, qi, Q};
use format::{Cert, Domain, Input, Sane, Scenario, Set, Traj};
use geometry::check_sets;
use interval::{up_add, I};
use plant::Core;
use std::path::Path;
use tube::{check_tube, flow, im, p_norm_upper, Bound, Flow};

/// Largest certificate file accepted (bytes).
pub const MAX_BYTES: usize = 64 << 20;
/// Largest number of trajectories.
pub const MAX_TRAJECTORIES: usize = 10_000;
/// Largest total number of samples (`q` rows) over all trajectories.
pub const MAX_SAMPLES: usize = 1_000_000;
/// Largest number of coverage cells.
pub const MAX_CELLS: usize = 2_000_000;
/// Largest number of samples × (unsafe-set vertices + the plant's per-sample cost, 1 for a
/// 4-state plant and 6 for the quadrotor): the work of the swept-set checks.
pub const MAX_WORK: usize = 20_000_000;

/// Options of a check.
#[derive(Clone, Debug, Default)]
pub struct CheckOptions {
    /// If set, the directory the dataset files are resolved against; their SHA-256 are checked.
    pub datasets: Option<std::path::PathBuf>,
}

/// The verdict on one certificate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Every condition holds.
    Valid,
    /// The first failed condition, with trajectory, step and numbers.
    Invalid(String),
    /// The input is not a readable `playsafe-cert/1` certificate.
    Unreadable(String),
}

/// Reads and checks a certificate file.
pub fn check_file(path: &Path, opts: &CheckOptions) -> Verdict {
    match std::fs::metadata(path) {
        Ok(m) if m.len() > MAX_BYTES as u64 => {
            return Verdict::Unreadable(format!("file larger than {MAX_BYTES} bytes"))
        }
        Err(e) => return Verdict::Unreadable(format!("cannot read {}: {e}", path.display())),
        _ => {}
    }
    match std::fs::read_to_string(path) {
        Ok(s) => check_str(&s, opts),
        Err(e) => Verdict::Unreadable(format!("cannot read {}: {e}", path.display())),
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
    let samples: usize = cert.trajectories.iter().map(|t| t.q.len()).sum();
    if cert.trajectories.len() > MAX_TRAJECTORIES
        || samples > MAX_SAMPLES
        || cert.coverage.cells.len() > MAX_CELLS
    {
        return Verdict::Unreadable(format!(
            "limits exceeded: {} trajectories (≤ {MAX_TRAJECTORIES}), {samples} samples (≤ {MAX_SAMPLES}), {} cells (≤ {MAX_CELLS})",
            cert.trajectories.len(),
            cert.coverage.cells.len()
        ));
    }
    let verts: usize = cert
        .scenario
        .unsafe_sets
        .iter()
        .map(|u| match u {
            Set::Disk { .. } => 1,
            Set::Polygon { vertices } => vertices.len(),
        })
        .sum();
    let cost = plant::sample_cost(&cert.scenario.plant);
    if samples.saturating_mul(verts.saturating_add(cost)) > MAX_WORK {
        return Verdict::Unreadable(format!(
            "limits exceeded: {samples} samples × ({verts} unsafe vertices + {cost}) > {MAX_WORK}"
        ));
    }
    match check_cert(&cert, opts) {
        Ok(()) => Verdict::Valid,
        Err(e) => Verdict::Invalid(e),
    }
}

type R<T> = Result<T, String>;

fn qm(m: &[Vec<f64>]) -> Vec<Vec<Q>> {
    m.iter()
        .map(|r| r.iter().map(|&x| q(x)).collect())
        .collect()
}

fn check_cert(c: &Cert, opts: &CheckOptions) -> R<()> {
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
    let vq = match init.vary[..] {
        [i, j] if i != j => core.vary_index(i).zip(core.vary_index(j)),
        _ => None,
    }
    .ok_or_else(|| format!("init.vary {:?}: must be {}", init.vary, core.vary_rule))?;
    let vq = [vq.0, vq.1];
    if let Some(quad) = &core.quad {
        // u1 > 0 and |θ| ≤ 4, reported once for the scenario.
        quad.core_state(&init.base_state, &init.extension)?;
    }
    let bound = match (&core.quad, &s.input) {
        (None, Input::Norm { max }) if *max > 0.0 => Bound::Norm(*max),
        (None, Input::Norm { max }) => {
            return Err(format!("input bound max = {max} must be positive"))
        }
        (None, Input::Box { .. }) => {
            return Err("input bound kind box unsupported for this plant".into())
        }
        (Some(quad), Input::Box { lower, upper }) => match (&lower[..], &upper[..]) {
            (&[l1, l2], &[h1, h2]) if 0.0 < l1 && l1 < h1 && l2 < h2 => {
                Bound::Band(*quad, [l1, l2], [h1, h2])
            }
            _ => {
                return Err(format!(
                    "input box lower {lower:?}, upper {upper:?}: need [l1, l2], [h1, h2] with 0 < l1 < h1 (thrust u1) and l2 < h2 (u2)"
                ))
            }
        },
        (Some(_), Input::Norm { .. }) => {
            return Err("input bound kind norm unsupported for quadrotor-2d: give the box of the thrust and u2 bands".into())
        }
    };
    match &init.domain {
        Domain::Box { lower, upper } if lower.len() == 2 && upper.len() == 2 => {}
        Domain::Disk { center, radius } if center.len() == 2 && *radius > 0.0 => {}
        _ => {
            return Err(
                "Init domain must be a 2-dimensional box or a disk with a positive radius".into(),
            )
        }
    }
    check_sets(s)?;
    let flow = flow(&core.a, s.h)?;
    let mut ids = std::collections::HashMap::new();
    for (i, t) in c.trajectories.iter().enumerate() {
        if ids.insert(t.id, i).is_some() {
            return Err(format!("duplicate trajectory id {}", t.id));
        }
    }
    // The trajectories are independent: check them in parallel, report the first failure in
    // certificate order (the same verdict as a sequential check).
    use rayon::prelude::*;
    let results: Vec<R<()>> = c
        .trajectories
        .par_iter()
        .map(|t| {
            check_traj(s, &core, &flow, t, &bound, vq)
                .map_err(|e| format!("trajectory {}: {e}", t.id))
        })
        .collect();
    results.into_iter().collect::<R<()>>()?;
    if let Some(dir) = &opts.datasets {
        check_hashes(dir, &c.trajectories)?;
    }
    cover::check_coverage(c, &ids, vq)
}

/// Each dataset file named by the trajectories is hashed once (streamed, in parallel over the
/// files) and compared with every trajectory's recorded SHA-256.
fn check_hashes(dir: &Path, trajectories: &[Traj]) -> R<()> {
    use rayon::prelude::*;
    use sha2::{Digest, Sha256};
    let mut files: Vec<&str> = trajectories
        .iter()
        .map(|t| t.source.file.as_str())
        .collect();
    files.sort_unstable();
    files.dedup();
    let hashes: std::collections::HashMap<&str, R<String>> = files
        .par_iter()
        .map(|&f| {
            let path = dir.join(f);
            let hash = (|| {
                let mut file = std::fs::File::open(&path)?;
                // A hostile certificate could name a device (`/dev/zero`) that never ends.
                if !file.metadata()?.is_file() {
                    return Err(std::io::Error::other("not a regular file"));
                }
                let mut hasher = Sha256::new();
                std::io::copy(&mut file, &mut hasher)?;
                Ok::<_, std::io::Error>(hasher.finalize())
            })()
            .map(|h| h.iter().map(|b| format!("{b:02x}")).collect())
            .map_err(|e| format!("dataset {}: {e}", path.display()));
            (f, hash)
        })
        .collect();
    for t in trajectories {
        let path = dir.join(&t.source.file);
        let hex = hashes[t.source.file.as_str()]
            .as_ref()
            .map_err(|e| format!("trajectory {}: {e}", t.id))?;
        if *hex != t.source.sha256 {
            return Err(format!(
                "trajectory {}: dataset hash mismatch for {}: {hex} ≠ {}",
                t.id,
                path.display(),
                t.source.sha256
            ));
        }
    }
    Ok(())
}

fn check_traj(
    s: &Scenario,
    core: &Core,
    flow: &Flow,
    t: &Traj,
    bound: &Bound,
    vq: [usize; 2],
) -> R<()> {
    check_shape(s, core, t)?;
    let eps = check_start(s, core, t, vq)?;
    check_lmis(core, t)?;
    let r = match eps {
        None => t.r0,
        Some(eps) => {
            let en = p_norm_upper(&im(&t.p), &eps);
            if !(en < 1e-3) {
                return Err(format!(
                    "q_0 = {:?} is not Ξ⁻¹(x0(init_offset), extension): ‖ε‖_P ≤ {en:e}",
                    t.q[0]
                ));
            }
            up_add(t.r0, en)
        }
    };
    check_tube(s, core, flow, t, bound, r)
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
    let nq = if core.quad.is_some() { n } else { 0 };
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
/// (`q = x[0..4]`, returns `None`); for the quadrotor exactly in the varied positions, and the
/// enclosure of `ε = Ξ⁻¹(x0, z0) − q*_0` is returned. Since `Ξ⁻¹` moves `q[vq[j]]` with
/// `x[vary[j]]` one to one and no other coordinate, every covered `d` starts at
/// `e(0) = Π(d − d_i) + ε`.
fn check_start(s: &Scenario, core: &Core, t: &Traj, vq: [usize; 2]) -> R<Option<Vec<I>>> {
    let d = &t.init_offset;
    if d.len() != 2 || t.ellipse.center != *d {
        return Err(format!(
            "ellipse center {:?} ≠ init_offset {:?}",
            t.ellipse.center, d
        ));
    }
    if !in_domain(&s.init.domain, d)? {
        return Err(format!("init_offset {d:?} outside Init's domain"));
    }
    let mut x0 = s.init.base_state.clone();
    for (j, &i) in s.init.vary.iter().enumerate() {
        x0[i] = d[j];
    }
    let Some(quad) = &core.quad else {
        if t.q[0][..] != x0[..4] {
            return Err(format!(
                "q_0 = {:?} ≠ q(x0(init_offset)) = {:?}",
                t.q[0],
                &x0[..4]
            ));
        }
        return Ok(None);
    };
    for (j, &i) in vq.iter().enumerate() {
        if t.q[0][i] != d[j] {
            return Err(format!(
                "q_0[{i}] = {} ≠ init_offset[{j}] = {} (a varied position must be exact)",
                t.q[0][i], d[j]
            ));
        }
    }
    let qx = quad.core_state(&x0, &s.init.extension)?;
    Ok(Some(
        qx.iter()
            .zip(&t.q[0])
            .map(|(a, &b)| a.sub(I::pt(b)))
            .collect(),
    ))
}

/// The LMIs, exactly (check 3).
fn check_lmis(core: &Core, t: &Traj) -> R<()> {
    let n = core.n;
    let p = qm(&t.p);
    let k = qm(&t.k);
    ldl(p.clone(), true)
        .map_err(|e| format!("P not positive definite: pivot {} = {:e}", e.index, e.value))?;
    let mut acl = qm(&core.a);
    for (j, &row) in core.b.iter().enumerate() {
        for i in 0..n {
            acl[row][i] += &k[j][i];
        }
    }
    let pa = mul(&p, &acl);
    let two_alpha = qi(2) * q(t.alpha);
    let lmi: Vec<Vec<Q>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| -(&pa[i][j] + &pa[j][i] + &two_alpha * &p[i][j]))
                .collect()
        })
        .collect();
    ldl(lmi, false).map_err(|e| {
        format!(
            "decay LMI −((A+BK)ᵀP + P(A+BK) + 2αP) ⪰ 0 fails (α = {}): pivot {} = {:e}",
            t.alpha, e.index, e.value
        )
    })?;
    let unit = |i: usize| -> Vec<Q> { (0..n).map(|j| qi((j == i) as i64)).collect() };
    let cm: Vec<Vec<Q>> = core.out.iter().map(|&o| unit(o)).collect();
    schur(t.sigma_y, &cm, &p).map_err(|e| {
        format!(
            "σ_y = {} too small: [σ_y² I, C; Cᵀ, P] ⪰ 0 fails: {e}",
            t.sigma_y
        )
    })?;
    schur(t.sigma_u, &k, &p).map_err(|e| {
        format!(
            "σ_u = {} too small: [σ_u² I, K; Kᵀ, P] ⪰ 0 fails: {e}",
            t.sigma_u
        )
    })?;
    for (i, &sq) in t.sigma_q.iter().enumerate() {
        schur(sq, &[unit(i)], &p).map_err(|e| {
            format!("σ_q[{i}] = {sq} too small: [σ_q[i]², e_iᵀ; e_i, P] ⪰ 0 fails: {e}")
        })?;
    }
    Ok(())
}

/// `[σ² I, M; Mᵀ, P] ⪰ 0` exactly (`M` is `m × N`, `P` is `N × N`): by the Schur complement,
/// `‖M e‖ ≤ σ r` whenever `‖e‖_P ≤ r`.
fn schur(sigma: f64, m: &[Vec<Q>], p: &[Vec<Q>]) -> Result<(), String> {
    let s2 = q(sigma) * q(sigma);
    let (k, n) = (m.len(), p.len());
    let mut big = vec![vec![qi(0); k + n]; k + n];
    for i in 0..k {
        big[i][i] = s2.clone();
        for j in 0..n {
            big[i][k + j] = m[i][j].clone();
            big[k + j][i] = m[i][j].clone();
        }
    }
    for i in 0..n {
        for j in 0..n {
            big[k + i][k + j] = p[i][j].clone();
        }
    }
    ldl(big, false).map_err(|e| format!("pivot {} = {:e}", e.index, e.value))
}

fn in_domain(dom: &Domain, d: &[f64]) -> R<bool> {
    Ok(match dom {
        Domain::Box { lower, upper } => {
            if lower.len() != 2 || upper.len() != 2 {
                return Err("Init domain box must be 2-dimensional".into());
            }
            (0..2).all(|i| lower[i] <= d[i] && d[i] <= upper[i])
        }
        Domain::Disk { center, radius } => {
            if center.len() != 2 || !(*radius > 0.0) {
                return Err("Init domain disk must be 2-dimensional with a positive radius".into());
            }
            let (dx, dy) = (q(d[0]) - q(center[0]), q(d[1]) - q(center[1]));
            &dx * &dx + &dy * &dy <= q(*radius) * q(*radius)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proposition_3_counterexample_is_rejected() {
        // DESIGN.md §5: P = [1 0.9; 0.9 1], C = [1 0]: σ² = λmax(C P Cᵀ) = 1 is wrong, the
        // true σ² = (P⁻¹)₁₁ = 1/0.19.
        let p = qm(&[vec![1.0, 0.9], vec![0.9, 1.0]]);
        let schur2 = |s: f64| {
            let s2 = q(s) * q(s);
            let m = vec![
                vec![s2, qi(1), qi(0)],
                vec![qi(1), p[0][0].clone(), p[0][1].clone()],
                vec![qi(0), p[1][0].clone(), p[1][1].clone()],
            ];
            ldl(m, false).is_ok()
        };
        assert!(!schur2(1.0));
        assert!(!schur2((1.0f64 / 0.19).sqrt() * (1.0 - 1e-12)));
        assert!(schur2((1.0f64 / 0.19).sqrt() * (1.0 + 1e-12)));
    }

    #[test]
    fn sigma_q_is_verified_exactly() {
        // An SPD 8×8 P = MᵀM + I (exactly symmetric in f64); σ_q[i]² must reach (P⁻¹)_ii.
        let m: Vec<Vec<f64>> = (0..8)
            .map(|i| {
                (0..8)
                    .map(|j| f64::from((i * 7 + j * 3 + i * j) % 11) / 5.0 - 1.0)
                    .collect()
            })
            .collect();
        let p: Vec<Vec<f64>> = (0..8)
            .map(|i| {
                (0..8)
                    .map(|j| (0..8).fold(f64::from(u8::from(i == j)), |s, k| s + m[k][i] * m[k][j]))
                    .collect()
            })
            .collect();
        let inv = nalgebra::DMatrix::from_fn(8, 8, |i, j| p[i][j])
            .try_inverse()
            .unwrap();
        let pq = qm(&p);
        for i in 0..8 {
            let sel = vec![(0..8).map(|j| qi(i64::from(j == i))).collect::<Vec<Q>>()];
            let sigma = inv[(i, i)].sqrt();
            assert!(schur(sigma * (1.0 + 1e-9), &sel, &pq).is_ok(), "{i}");
            assert!(schur(sigma * (1.0 - 1e-6), &sel, &pq).is_err(), "{i}");
        }
    }
}
