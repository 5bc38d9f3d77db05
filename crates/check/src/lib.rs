//! The independent checker of playsafe certificates (DESIGN.md §4).
//!
//! It shares no code with the synthesis crates: it reads the format with its own serde types,
//! derives the linear core `A, B, c, C, Π` from the plant kind with its own model (DESIGN.md §3),
//! verifies the LMIs exactly in rational arithmetic (LDLᵀ), the tubes with outward-rounded
//! interval Taylor enclosures of `e^{As}`, and the cover proof exactly.
#![warn(missing_docs)]

mod exact;
mod format;
mod interval;

use exact::{ldl, mul, q, qi, D, Q};
use format::{Cert, Domain, Input, Sane, Set, Traj};
use interval::{exp_enclosure, matvec, up_add, up_mul, I};
use num_traits::{Signed, ToPrimitive, Zero};
use std::path::Path;

/// Largest certificate file accepted (bytes).
pub const MAX_BYTES: usize = 64 << 20;
/// Largest number of trajectories.
pub const MAX_TRAJECTORIES: usize = 10_000;
/// Largest total number of samples (`q` rows) over all trajectories.
pub const MAX_SAMPLES: usize = 1_000_000;
/// Largest number of coverage cells.
pub const MAX_CELLS: usize = 2_000_000;
/// Largest number of samples × unsafe-set vertices (the work of the safety checks).
pub const MAX_WORK: usize = 20_000_000;
/// Sub-intervals of each step for the swept-set enclosure.
const SUBSTEPS: u32 = 64;
/// Taylor degree of the `e^{As}` enclosure.
const DEGREE: u32 = 14;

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
    if samples.saturating_mul(verts + 1) > MAX_WORK {
        return Verdict::Unreadable(format!(
            "limits exceeded: {samples} samples × {verts} unsafe vertices > {MAX_WORK}"
        ));
    }
    match check_cert(&cert, opts) {
        Ok(()) => Verdict::Valid,
        Err(e) => Verdict::Invalid(e),
    }
}

type R<T> = Result<T, String>;

/// The linear core of the point mass / rigid object (DESIGN.md §3), per axis
/// `p' = v, v' = bias − stiffness·p + damping·v + w`; `q = (X, Ẋ, Y, Ẏ) = x[0..4]`.
struct Core {
    a: Vec<Vec<f64>>,
    bias: f64,
    nx: usize,
}

fn param(p: &serde_json::Map<String, serde_json::Value>, k: &str) -> R<f64> {
    p.get(k)
        .and_then(serde_json::Value::as_f64)
        .ok_or_else(|| format!("plant parameter \"{k}\" missing or not a number"))
}

fn core(p: &serde_json::Map<String, serde_json::Value>) -> R<Core> {
    let kind = p.get("kind").and_then(|v| v.as_str()).unwrap_or("");
    let (keys, nx): (&[&str], usize) = match kind {
        "point-mass" => (&["kind", "bias", "stiffness", "damping"], 4),
        "rigid-object" => (
            &["kind", "a", "b", "inertia", "bias", "stiffness", "damping"],
            6,
        ),
        "quadrotor-2d" => return Err("unsupported plant kind quadrotor-2d (issue 6)".into()),
        k => return Err(format!("unknown plant kind \"{k}\"")),
    };
    if let Some(k) = p.keys().find(|k| !keys.contains(&k.as_str())) {
        return Err(format!("unknown plant parameter \"{k}\""));
    }
    for k in &keys[1..] {
        param(p, k)?;
    }
    let (s, d) = (param(p, "stiffness")?, param(p, "damping")?);
    let mut a = vec![vec![0.0; 4]; 4];
    for o in [0, 2] {
        a[o][o + 1] = 1.0;
        a[o + 1][o] = -s;
        a[o + 1][o + 1] = d;
    }
    Ok(Core {
        a,
        bias: param(p, "bias")?,
        nx,
    })
}

fn qm(m: &[Vec<f64>]) -> Vec<Vec<Q>> {
    m.iter()
        .map(|r| r.iter().map(|&x| q(x)).collect())
        .collect()
}

fn f(x: &Q) -> f64 {
    x.to_f64().unwrap_or(f64::NAN)
}

fn check_cert(c: &Cert, opts: &CheckOptions) -> R<()> {
    let s = &c.scenario;
    let core = core(&s.plant)?;
    if !(s.h > 0.0 && s.t_max > 0.0) {
        return Err(format!(
            "h = {} and t_max = {} must be positive",
            s.h, s.t_max
        ));
    }
    let init = &s.init;
    if init.base_state.len() != core.nx || !init.extension.is_empty() {
        return Err(format!(
            "init: base_state has {} entries (plant has {}), extension {} (must be empty)",
            init.base_state.len(),
            core.nx,
            init.extension.len()
        ));
    }
    if init.vary.len() != 2 || init.vary.iter().any(|&i| i > 3) || init.vary[0] == init.vary[1] {
        return Err(format!(
            "init.vary {:?}: must be two distinct q coordinates (0..3)",
            init.vary
        ));
    }
    let umax = match s.input {
        Input::Norm { max } if max > 0.0 => max,
        Input::Norm { max } => return Err(format!("input bound max = {max} must be positive")),
        Input::Box { .. } => return Err("input bound kind box unsupported for this plant".into()),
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
    let mut ids = std::collections::HashMap::new();
    for (i, t) in c.trajectories.iter().enumerate() {
        if ids.insert(t.id, i).is_some() {
            return Err(format!("duplicate trajectory id {}", t.id));
        }
        check_traj(c, &core, t, umax).map_err(|e| format!("trajectory {}: {e}", t.id))?;
        if let Some(dir) = &opts.datasets {
            check_hash(dir, t).map_err(|e| format!("trajectory {}: {e}", t.id))?;
        }
    }
    check_coverage(c, &ids)
}

fn check_hash(dir: &Path, t: &Traj) -> R<()> {
    use sha2::{Digest, Sha256};
    let path = dir.join(&t.source.file);
    let bytes = std::fs::read(&path).map_err(|e| format!("dataset {}: {e}", path.display()))?;
    let hex: String = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    if hex != t.source.sha256 {
        return Err(format!(
            "dataset hash mismatch for {}: {hex} ≠ {}",
            path.display(),
            t.source.sha256
        ));
    }
    Ok(())
}

/// Polygons must be in convex position and counter-clockwise (exactly), so that each is the
/// intersection of its edges' inner half-planes.
fn check_sets(s: &format::Scenario) -> R<()> {
    for (name, set) in std::iter::once(("goal".to_string(), &s.goal)).chain(
        s.unsafe_sets
            .iter()
            .enumerate()
            .map(|(i, u)| (format!("unsafe[{i}]"), u)),
    ) {
        match set {
            Set::Disk { radius, .. } if !(*radius > 0.0) => {
                return Err(format!("{name}: radius {radius} must be positive"))
            }
            Set::Disk { .. } => {}
            Set::Polygon { vertices: v } => {
                let n = v.len();
                if !(3..=10_000).contains(&n) {
                    return Err(format!("{name}: polygon with {n} vertices (3..10000)"));
                }
                for i in 0..n {
                    let (a, b) = (v[i], v[(i + 1) % n]);
                    let (ex, ey) = (q(b[0]) - q(a[0]), q(b[1]) - q(a[1]));
                    for (j, w) in v.iter().enumerate() {
                        // cross(e, w − a) ≥ 0 for CCW convex position; > 0 off the edge.
                        let cr = &ex * (q(w[1]) - q(a[1])) - &ey * (q(w[0]) - q(a[0]));
                        if cr.is_negative() || (cr.is_zero() && j != i && j != (i + 1) % n) {
                            return Err(format!(
                                "{name}: polygon not strictly convex counter-clockwise at edge {i}, vertex {j}"
                            ));
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

fn check_traj(c: &Cert, core: &Core, t: &Traj, umax: f64) -> R<()> {
    let s = &c.scenario;
    let kg = t.goal_step as usize;
    // 1. Shapes.
    if kg < 1
        || t.q.len() != kg + 1
        || t.omega.len() != kg
        || t.q.iter().any(|r| r.len() != 4)
        || t.omega.iter().any(|r| r.len() != 2)
    {
        return Err(format!(
            "shape: goal_step {kg}, {} q rows (need goal_step+1 of length 4), {} omega rows (need goal_step of length 2)",
            t.q.len(),
            t.omega.len()
        ));
    }
    if t.k.len() != 2
        || t.k.iter().any(|r| r.len() != 4)
        || t.p.len() != 4
        || t.p.iter().any(|r| r.len() != 4)
    {
        return Err("shape: K must be 2×4 and P 4×4".into());
    }
    if (0..4).any(|i| (0..4).any(|j| t.p[i][j] != t.p[j][i])) {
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
    if t.q[0][..] != x0[..4] {
        return Err(format!(
            "q_0 = {:?} ≠ q(x0(init_offset)) = {:?}",
            t.q[0],
            &x0[..4]
        ));
    }
    // 2. LMIs, exactly.
    let p = qm(&t.p);
    let k = qm(&t.k);
    ldl(p.clone(), true)
        .map_err(|e| format!("P not positive definite: pivot {} = {:e}", e.index, e.value))?;
    let mut acl = qm(&core.a);
    for i in 0..4 {
        acl[1][i] += &k[0][i];
        acl[3][i] += &k[1][i];
    }
    let pa = mul(&p, &acl);
    let two_alpha = qi(2) * q(t.alpha);
    let lmi: Vec<Vec<Q>> = (0..4)
        .map(|i| {
            (0..4)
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
    let cm: Vec<Vec<Q>> = (0..2)
        .map(|i| (0..4).map(|j| qi((j == 2 * i) as i64)).collect())
        .collect();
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
    // 3–7. The tube.
    let h = s.h;
    let (phi_h, gam_h) =
        exp_enclosure(&core.a, h, h, DEGREE).ok_or("step h too large for the e^{Ah} enclosure")?;
    let mut subs = Vec::new();
    for j in 0..SUBSTEPS {
        let s0 = if j == 0 {
            0.0
        } else {
            (h * f64::from(j) / f64::from(SUBSTEPS))
                .next_down()
                .max(0.0)
        };
        let s1 = if j + 1 == SUBSTEPS {
            h
        } else {
            (h * f64::from(j + 1) / f64::from(SUBSTEPS)).next_up()
        };
        subs.push(
            exp_enclosure(&core.a, s0, s1, DEGREE)
                .ok_or("step h too large for the e^{As} enclosure")?,
        );
    }
    let pi: Vec<Vec<I>> =
        t.p.iter()
            .map(|r| r.iter().map(|&x| I::pt(x)).collect())
            .collect();
    let decay = exp_neg_upper(t.alpha, h);
    let mut r = t.r0;
    for step in 0..kg {
        let qk: Vec<I> = t.q[step].iter().map(|&x| I::pt(x)).collect();
        let w = &t.omega[step];
        let b = I::pt(core.bias);
        let v = [
            I::pt(0.0),
            b.add(I::pt(w[0])),
            I::pt(0.0),
            b.add(I::pt(w[1])),
        ];
        let at = |phi: &[Vec<I>], gam: &[Vec<I>]| -> Vec<I> {
            let a = matvec(phi, &qk);
            let g = matvec(gam, &v);
            a.iter().zip(&g).map(|(x, y)| x.add(*y)).collect()
        };
        // 7. Input.
        let rs = up_mul(r, t.sigma_u);
        let room = q(umax) - q(rs);
        if room.is_negative() || q(w[0]) * q(w[0]) + q(w[1]) * q(w[1]) > &room * &room {
            return Err(format!(
                "input bound exceeded at step {step}: ‖ω‖ = {} + r σ_u = {rs} > {umax}",
                w[0].hypot(w[1])
            ));
        }
        // 5. Safety on the swept set.
        let g = up_mul(r, t.sigma_y);
        for (phi, gam) in &subs {
            let qb = at(phi, gam);
            for (u, set) in s.unsafe_sets.iter().enumerate() {
                if !separated(set, qb[0], qb[2], g) {
                    return Err(format!(
                        "swept output of step {step} grown by r σ_y = {g} meets unsafe[{u}]: box x ∈ [{}, {}], y ∈ [{}, {}]",
                        qb[0].lo, qb[0].hi, qb[2].lo, qb[2].hi
                    ));
                }
            }
        }
        // 3. Radius recursion with the defect.
        let end = at(&phi_h, &gam_h);
        let dk: Vec<I> = end
            .iter()
            .zip(&t.q[step + 1])
            .map(|(e, &x)| e.sub(I::pt(x)))
            .collect();
        let pd = matvec(&pi, &dk);
        let norm2 = pd
            .iter()
            .zip(&dk)
            .fold(I::pt(0.0), |s, (a, b)| s.add(a.mul(*b)));
        let dn = norm2.sqrt_hi();
        r = up_add(up_mul(decay, r), dn);
        if !(r.is_finite() && dn < 1e-3) {
            return Err(format!(
                "defect at step {step}: ‖d_k‖_P ≤ {dn:e} (radius {r:e})"
            ));
        }
    }
    // 6. Goal.
    let y = [t.q[kg][0], t.q[kg][2]];
    let g = up_mul(r, t.sigma_y);
    if !inside_goal(&s.goal, y, g) {
        return Err(format!(
            "goal: C q_{kg} = {y:?} grown by r σ_y = {g} (r = {r}) not inside Goal, step {kg}"
        ));
    }
    Ok(())
}

fn schur(sigma: f64, m: &[Vec<Q>], p: &[Vec<Q>]) -> Result<(), String> {
    let s2 = q(sigma) * q(sigma);
    let n = m.len();
    let mut big = vec![vec![Q::zero(); n + 4]; n + 4];
    for i in 0..n {
        big[i][i] = s2.clone();
        for j in 0..4 {
            big[i][n + j] = m[i][j].clone();
            big[n + j][i] = m[i][j].clone();
        }
    }
    for i in 0..4 {
        for j in 0..4 {
            big[n + i][n + j] = p[i][j].clone();
        }
    }
    ldl(big, false).map_err(|e| format!("pivot {} = {:e}", e.index, e.value))
}

/// An upper bound of `e^{−αh}`: `1 − x + x²/2 − x³/6 + x⁴/24` (alternating, decreasing terms
/// for `0 ≤ x ≤ 1`), else 1.
fn exp_neg_upper(alpha: f64, h: f64) -> f64 {
    let x = (alpha * h).next_down().max(0.0);
    if x > 1.0 {
        return 1.0;
    }
    let xi = I::pt(x);
    let mut term = I::pt(1.0);
    let mut sum = I::pt(1.0);
    for n in 1..=4u32 {
        term = term.mul(xi).div_n(n);
        sum = if n % 2 == 1 {
            sum.sub(term)
        } else {
            sum.add(term)
        };
    }
    sum.hi.min(1.0)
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

/// An upper bound of the Euclidean norm of the exact vector `(a, b)` of rationals.
fn norm_upper(a: &Q, b: &Q) -> Q {
    let n2 = a * a + b * b;
    let mut u = f(&n2).sqrt().next_up();
    for _ in 0..8 {
        if q(u) * q(u) >= n2 {
            return q(u);
        }
        u = u.next_up() * (1.0 + 1e-15);
    }
    q(u * 2.0 + 1.0)
}

/// Whether the box `bx × by` grown by `g` avoids `set` (sound; outward rounding): for a
/// polygon, some edge's outward normal `n` separates.
fn separated(set: &Set, bx: I, by: I, g: f64) -> bool {
    match set {
        Set::Disk { center, radius } => {
            let lo = |c: f64, b: I| {
                ((c - b.hi).next_down())
                    .max((b.lo - c).next_down())
                    .max(0.0)
            };
            let (dx, dy) = (lo(center[0], bx), lo(center[1], by));
            let d2 = ((dx * dx).next_down() + (dy * dy).next_down()).next_down();
            let rg = up_add(*radius, g);
            up_mul(rg, rg) < d2
        }
        Set::Polygon { vertices: v } => {
            bbox_far(v, bx, by, g)
                || (0..v.len()).any(|i| {
                    let (a, b) = (v[i], v[(i + 1) % v.len()]);
                    // Outward normal of a CCW edge: (e_y, −e_x).
                    let nx = I::pt(b[1]).sub(I::pt(a[1]));
                    let ny = I::pt(a[0]).sub(I::pt(b[0]));
                    // Separated when min over the box of n·y − g‖n‖ > n·a.
                    let inf = nx.mul(bx).add(ny.mul(by)).lo;
                    let nn = nx.sq().add(ny.sq()).sqrt_hi();
                    let lhs = (inf - up_mul(g, nn)).next_down();
                    let rhs = nx.mul(I::pt(a[0])).add(ny.mul(I::pt(a[1]))).hi;
                    lhs > rhs
                })
                || polygon_far(v, [bx.lo, bx.hi, by.lo, by.hi], g)
        }
    }
}

/// The polygon's bounding box is farther than `g` from the box (outward rounding).
fn bbox_far(v: &[[f64; 2]], bx: I, by: I, g: f64) -> bool {
    let (mut xl, mut xh, mut yl, mut yh) = (v[0][0], v[0][0], v[0][1], v[0][1]);
    for p in v {
        (xl, xh, yl, yh) = (xl.min(p[0]), xh.max(p[0]), yl.min(p[1]), yh.max(p[1]));
    }
    let gap = |l: f64, h: f64, b: I| (l - b.hi).next_down().max((b.lo - h).next_down()).max(0.0);
    let (dx, dy) = (gap(xl, xh, bx), gap(yl, yh, by));
    up_mul(g, g) < ((dx * dx).next_down() + (dy * dy).next_down()).next_down()
}

/// Exact fallback: the box `[x0, x1] × [y0, y1]` and the convex polygon `v` are disjoint (a
/// separating axis among the edge normals of both) and their distance, the least
/// vertex-to-edge distance, exceeds `g`.
fn polygon_far(v: &[[f64; 2]], b: [f64; 4], g: f64) -> bool {
    if !b.iter().all(|x| x.is_finite()) {
        return false;
    }
    let bq: Vec<[Q; 2]> = [[b[0], b[2]], [b[1], b[2]], [b[1], b[3]], [b[0], b[3]]]
        .iter()
        .map(|p| [q(p[0]), q(p[1])])
        .collect();
    let pq: Vec<[Q; 2]> = v.iter().map(|p| [q(p[0]), q(p[1])]).collect();
    let dot = |n: &[Q; 2], p: &[Q; 2]| &n[0] * &p[0] + &n[1] * &p[1];
    let separates = |n: [Q; 2]| {
        let (a, b): (Vec<Q>, Vec<Q>) = (
            bq.iter().map(|p| dot(&n, p)).collect(),
            pq.iter().map(|p| dot(&n, p)).collect(),
        );
        let (amin, amax) = (a.iter().min().cloned(), a.iter().max().cloned());
        let (bmin, bmax) = (b.iter().min().cloned(), b.iter().max().cloned());
        amax < bmin || bmax < amin
    };
    let mut axes = vec![[qi(1), qi(0)], [qi(0), qi(1)]];
    for i in 0..pq.len() {
        let (a, b) = (&pq[i], &pq[(i + 1) % pq.len()]);
        axes.push([&b[1] - &a[1], &a[0] - &b[0]]);
    }
    if !axes.into_iter().any(separates) {
        return false;
    }
    let seg2 = |p: &[Q; 2], a: &[Q; 2], b: &[Q; 2]| -> Q {
        let e = [&b[0] - &a[0], &b[1] - &a[1]];
        let w = [&p[0] - &a[0], &p[1] - &a[1]];
        let ee = dot(&e, &e);
        let mut t = if ee.is_zero() {
            Q::zero()
        } else {
            dot(&w, &e) / ee
        };
        if t.is_negative() {
            t = Q::zero();
        } else if t > qi(1) {
            t = qi(1);
        }
        let d = [&w[0] - &t * &e[0], &w[1] - &t * &e[1]];
        dot(&d, &d)
    };
    let g2 = q(g) * q(g);
    let far = |ps: &[[Q; 2]], poly: &[[Q; 2]]| {
        ps.iter()
            .all(|p| (0..poly.len()).all(|i| seg2(p, &poly[i], &poly[(i + 1) % poly.len()]) > g2))
    };
    far(&bq, &pq) && far(&pq, &bq)
}

/// Whether the point `y` grown by `g` lies inside `set` (exact).
fn inside_goal(set: &Set, y: [f64; 2], g: f64) -> bool {
    match set {
        Set::Disk { center, radius } => {
            let room = q(*radius) - q(g);
            let (dx, dy) = (q(y[0]) - q(center[0]), q(y[1]) - q(center[1]));
            !room.is_negative() && &dx * &dx + &dy * &dy <= &room * &room
        }
        Set::Polygon { vertices: v } => (0..v.len()).all(|i| {
            let (a, b) = (v[i], v[(i + 1) % v.len()]);
            let nx = q(b[1]) - q(a[1]);
            let ny = q(a[0]) - q(b[0]);
            let nn = norm_upper(&nx, &ny);
            &nx * (q(y[0]) - q(a[0])) + &ny * (q(y[1]) - q(a[1])) + q(g) * nn <= Q::zero()
        }),
    }
}

fn check_coverage(c: &Cert, ids: &std::collections::HashMap<u64, usize>) -> R<()> {
    let cov = &c.coverage;
    if !cov.complete {
        return Err("Init not fully covered: coverage.complete is false".into());
    }
    if cov.cells.is_empty() {
        return Err("Init not fully covered: no cells".into());
    }
    let (blo, bhi, disk) = match &c.scenario.init.domain {
        Domain::Box { lower, upper } => ([lower[0], lower[1]], [upper[0], upper[1]], None),
        Domain::Disk { center, radius } => {
            let lo = [center[0] - radius, center[1] - radius];
            let hi = [center[0] + radius, center[1] + radius];
            // The cells must tile their own bounding box, which must contain the disk.
            let mut l = [f64::INFINITY; 2];
            let mut u = [f64::NEG_INFINITY; 2];
            for cell in &cov.cells {
                for i in 0..2 {
                    l[i] = l[i].min(cell.lower[i]);
                    u[i] = u[i].max(cell.upper[i]);
                }
            }
            for i in 0..2 {
                if q(l[i]) > q(center[i]) - q(*radius) || q(u[i]) < q(center[i]) + q(*radius) {
                    return Err(format!("coverage: cells' bounding box {l:?}–{u:?} does not contain the disk D (≈ {lo:?}–{hi:?})"));
                }
            }
            (l, u, Some((center, *radius)))
        }
    };
    let mut area = D::of(0.0);
    for (n, cell) in cov.cells.iter().enumerate() {
        let (lo, hi) = (cell.lower, cell.upper);
        if !(0..2).all(|i| blo[i] <= lo[i] && lo[i] < hi[i] && hi[i] <= bhi[i]) {
            return Err(format!(
                "coverage: cell {n} [{lo:?}, {hi:?}] empty or outside the box of D"
            ));
        }
        area = area.add(
            &D::of(hi[0])
                .sub(&D::of(lo[0]))
                .mul(&D::of(hi[1]).sub(&D::of(lo[1]))),
        );
        match (cell.verdict.as_str(), cell.trajectory) {
            ("covered", Some(id)) => {
                let t = ids
                    .get(&id)
                    .map(|&i| &c.trajectories[i])
                    .ok_or_else(|| format!("coverage: cell {n} names unknown trajectory {id}"))?;
                let vary = &c.scenario.init.vary;
                let m = |i: usize, j: usize| D::of(t.p[vary[i]][vary[j]]);
                let (m00, m01, m11) = (m(0, 0), m(0, 1).mul(&D::of(2.0)), m(1, 1));
                let r2 = D::of(t.r0).mul(&D::of(t.r0));
                for v in [
                    [lo[0], lo[1]],
                    [hi[0], lo[1]],
                    [lo[0], hi[1]],
                    [hi[0], hi[1]],
                ] {
                    let e0 = D::of(v[0]).sub(&D::of(t.init_offset[0]));
                    let e1 = D::of(v[1]).sub(&D::of(t.init_offset[1]));
                    let val = m00
                        .mul(&e0)
                        .mul(&e0)
                        .add(&m01.mul(&e0).mul(&e1))
                        .add(&m11.mul(&e1).mul(&e1));
                    if !val.le(&r2) {
                        return Err(format!(
                            "coverage: vertex {v:?} of cell {n} outside the ellipse of trajectory {id}: (v−c)ᵀ ΠᵀPΠ (v−c) = {} > r0² = {}",
                            val.approx(),
                            r2.approx()
                        ));
                    }
                }
            }
            ("outside", None) => {
                let Some((center, radius)) = disk else {
                    return Err(format!("coverage: cell {n} \"outside\" but D is a box"));
                };
                let near = |i: usize| -> Q {
                    let cq = q(center[i]);
                    if cq < q(lo[i]) {
                        q(lo[i]) - cq
                    } else if cq > q(hi[i]) {
                        cq - q(hi[i])
                    } else {
                        Q::zero()
                    }
                };
                let (a, b) = (near(0), near(1));
                if &a * &a + &b * &b <= q(radius) * q(radius) {
                    return Err(format!(
                        "coverage: cell {n} marked outside meets the disk D"
                    ));
                }
            }
            ("unproved", _) => return Err(format!("Init not fully covered: cell {n} unproved")),
            (v, t) => {
                return Err(format!(
                    "coverage: cell {n} has verdict \"{v}\" with trajectory {t:?}"
                ))
            }
        }
    }
    let total = D::of(bhi[0])
        .sub(&D::of(blo[0]))
        .mul(&D::of(bhi[1]).sub(&D::of(blo[1])));
    if !area.eq(&total) {
        return Err(format!(
            "coverage: cells' total area {} ≠ area of the box of D {} (gap or overlap in the tiling)",
            area.approx(),
            total.approx()
        ));
    }
    disjoint(&cov.cells)
}

/// Cells have pairwise disjoint interiors: a sweep in x over the cells' start and end
/// events, keeping the active y-intervals in an ordered map and checking the neighbours of
/// each inserted interval (O(n log n)).
fn disjoint(cells: &[format::Cell]) -> R<()> {
    let key = |x: f64| {
        let b = x.to_bits() as i64;
        if b < 0 {
            b ^ i64::MAX
        } else {
            b
        }
    };
    let mut ev: Vec<(f64, u8, usize)> = Vec::with_capacity(2 * cells.len());
    for (i, c) in cells.iter().enumerate() {
        ev.push((c.lower[0], 1, i));
        ev.push((c.upper[0], 0, i));
    }
    ev.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut active: std::collections::BTreeMap<i64, usize> = std::collections::BTreeMap::new();
    for (_, kind, i) in ev {
        let (lo, hi) = (cells[i].lower[1], cells[i].upper[1]);
        if kind == 0 {
            active.remove(&key(lo));
            continue;
        }
        if let Some((_, &j)) = active.range(..=key(lo)).next_back() {
            if cells[j].upper[1] > lo {
                return Err(format!("coverage: cells {j} and {i} overlap"));
            }
        }
        if let Some((_, &j)) = active.range(key(lo)..).next() {
            if cells[j].lower[1] < hi {
                return Err(format!("coverage: cells {j} and {i} overlap"));
            }
        }
        active.insert(key(lo), i);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_enclosure_contains_the_double_integrator() {
        // A = [[0, 1], [0, 0]]: e^{As} = [[1, s], [0, 1]], Γ(s) = [[s, s²/2], [0, s]].
        let a = vec![vec![0.0, 1.0], vec![0.0, 0.0]];
        let (phi, gam) = exp_enclosure(&a, 0.25, 0.25, DEGREE).unwrap();
        let inside = |x: I, v: f64| x.lo <= v && v <= x.hi && x.hi - x.lo < 1e-12;
        assert!(inside(phi[0][0], 1.0) && inside(phi[0][1], 0.25) && inside(phi[1][0], 0.0));
        assert!(inside(gam[0][1], 0.03125) && inside(gam[1][1], 0.25));
        // The harmonic oscillator at s ∈ [0.1, 0.2]: cos s over the sub-interval.
        let a = vec![vec![0.0, 1.0], vec![-1.0, 0.0]];
        let (phi, _) = exp_enclosure(&a, 0.1, 0.2, DEGREE).unwrap();
        for s in [0.1f64, 0.15, 0.2] {
            assert!(phi[0][0].lo <= s.cos() && s.cos() <= phi[0][0].hi);
            assert!(phi[0][1].lo <= s.sin() && s.sin() <= phi[0][1].hi);
        }
        assert!(exp_enclosure(&a, 0.0, 100.0, DEGREE).is_none());
    }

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
    fn exp_neg_upper_is_an_upper_bound() {
        for (a, h) in [
            (0.0, 0.02),
            (0.3194681746285015, 0.02),
            (5.0, 0.1),
            (100.0, 1.0),
        ] {
            let u = exp_neg_upper(a, h);
            assert!(u >= (-a * h).exp() && u <= 1.0, "{a} {h} {u}");
        }
    }
}
