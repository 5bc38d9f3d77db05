//! Robust sampled-data certificates (DESIGN.md §4.2): the loop (period `h`, zero-order hold of
//! the plant input, disturbance `‖δ_d‖ ≤ D`, state error `‖q̂ − q‖ ≤ E`), the per-trajectory
//! constants of the table of claims, each checked exactly (rational LDLᵀ) or with
//! outward-rounded intervals, and the sampled tube (module `sampled/tube`), which replaces the
//! continuous radius recursion of module `tube`.

mod tube;

use crate::exact::{self, q, qi, PivotFail, D, Q};
use crate::format::{Cert, SampledTube, Traj};
use crate::interval::{exp_enclosure, up_add, up_mul, Mat, I};
use crate::lmi::qm;
use crate::plant::{Core, Flat};
use crate::tube::{Flow, DEGREE};
use num_traits::{ToPrimitive, Zero};
pub use tube::check_tube;

type R<T> = Result<T, String>;

/// Largest `grid` (`J`) accepted.
pub const MAX_GRID: u64 = 1024;
/// Largest disturbance `D` and state error `E` accepted.
pub const MAX_BOUND: f64 = 1e6;

/// The loop of a sampled certificate, checked once per certificate.
pub struct Loop {
    /// `D`.
    pub d: f64,
    /// `E`.
    pub e: f64,
    /// `J`.
    pub grid: usize,
    /// The rigid object's zero dynamics: `θ̇_0` (Init fixes it) and an upper bound of
    /// `c = sqrt(a² + b²)/I`, `|θ̈| ≤ c ‖F‖`. `None` for the point mass.
    pub spin: Option<(f64, f64)>,
}

/// The certificate's top-level `sampled` (DESIGN.md §4.2): `None` for a continuous-time
/// certificate. Checks the period (`= h` exactly), the hold, `0 ≤ D, E ≤ 10⁶`, `1 ≤ J ≤ 1024`,
/// the plant kind (point mass or rigid object), and for the rigid object that Init fixes
/// `θ` and `θ̇` (`base_state` has its 6 entries: checked before).
pub fn header(c: &Cert, core: &Core) -> R<Option<Loop>> {
    let Some(sm) = &c.sampled else {
        return Ok(None);
    };
    let s = &c.scenario;
    if let Some(flat) = &core.flat {
        let plant = match flat {
            Flat::Quad(_) => "quadrotor",
            Flat::Car(_) => "car",
        };
        return Err(format!(
            "the {plant} has no sampled-data certificate (DESIGN.md §4.2)"
        ));
    }
    if sm.period != s.h {
        return Err(format!(
            "sampled.period = {} must equal the scenario's h = {}",
            sm.period, s.h
        ));
    }
    if sm.hold != "zero-order" {
        return Err(format!(
            "sampled.hold = {:?}: the only hold is \"zero-order\"",
            sm.hold
        ));
    }
    for (name, x) in [
        ("disturbance", sm.disturbance),
        ("state_error", sm.state_error),
    ] {
        if !(x.is_finite() && (0.0..=MAX_BOUND).contains(&x)) {
            return Err(format!(
                "sampled.{name} = {x} must lie in [0, {MAX_BOUND:e}]"
            ));
        }
    }
    if !(1..=MAX_GRID).contains(&sm.grid) {
        return Err(format!(
            "sampled.grid = {} must lie in 1..={MAX_GRID}",
            sm.grid
        ));
    }
    let spin = if core.kind == "rigid-object" {
        if let Some(i) = s.init.vary.iter().find(|&&i| i == 4 || i == 5) {
            return Err(format!(
                "init.vary varies state {i}: a sampled certificate of the rigid object needs Init to fix θ and θ̇ (DESIGN.md §4.2)"
            ));
        }
        let p = |k: &str| s.plant.get(k).and_then(serde_json::Value::as_f64);
        let (a, b, inertia) = (p("a"), p("b"), p("inertia"));
        let c = match (a, b, inertia) {
            (Some(a), Some(b), Some(i)) if i > 0.0 && i.is_finite() => {
                I::pt(a).sq().add(I::pt(b).sq()).sqrt().div(I::pt(i)).hi
            }
            _ => f64::NAN,
        };
        if !c.is_finite() {
            return Err(format!(
                "plant a = {a:?}, b = {b:?}, inertia = {inertia:?}: the sampled tube needs finite a, b and inertia > 0"
            ));
        }
        Some((s.init.base_state[5], c))
    } else {
        None
    };
    Ok(Some(Loop {
        d: sm.disturbance,
        e: sm.state_error,
        grid: sm.grid as usize,
        spin,
    }))
}

/// The trajectory's sampled constants: present exactly when the certificate is sampled, with
/// `alpha = 0` and `thetadot_max` exactly for the rigid object; each constant finite, ≥ 0.
pub fn constants<'t>(lp: Option<&Loop>, t: &'t Traj) -> R<Option<&'t SampledTube>> {
    let (lp, tc) = match (lp, &t.sampled) {
        (None, None) => return Ok(None),
        (None, Some(_)) => {
            return Err(
                "sampled constants without the certificate's top-level sampled (DESIGN.md §4.2)"
                    .into(),
            )
        }
        (Some(_), None) => {
            return Err(
                "sampled missing: a sampled certificate states the sampled constants of every trajectory (DESIGN.md §4.2)"
                    .into(),
            )
        }
        (Some(lp), Some(tc)) => (lp, tc),
    };
    if t.alpha != 0.0 {
        return Err(format!(
            "alpha = {}: a sampled certificate states alpha = 0 (DESIGN.md §4.2)",
            t.alpha
        ));
    }
    match (lp.spin.is_some(), tc.thetadot_max) {
        (true, None) => {
            return Err("sampled.thetadot_max missing: the rigid object needs it".into())
        }
        (false, Some(_)) => {
            return Err("sampled.thetadot_max must be absent: only the rigid object has it".into())
        }
        _ => {}
    }
    for (name, x) in [
        ("growth", tc.growth),
        ("bk_pp", tc.bk_pp),
        ("bk_2p", tc.bk_2p),
        ("b_2p", tc.b_2p),
        ("k_norm", tc.k_norm),
        ("lambda", tc.lambda),
        ("mu", tc.mu),
        ("beta", tc.beta),
        ("gamma", tc.gamma),
        ("thetadot_max", tc.thetadot_max.unwrap_or(0.0)),
    ] {
        if !(x.is_finite() && x >= 0.0) {
            return Err(format!("sampled.{name} = {x} must be finite and ≥ 0"));
        }
    }
    Ok(Some(tc))
}

fn psd(m: &[Vec<D>]) -> Result<(), String> {
    exact::psd(m).map_err(|PivotFail { index, value }| format!("pivot {index} = {value:e}"))
}

/// The exact matrix of dyadics an f64 matrix denotes.
fn dm(m: &[Vec<f64>]) -> Vec<Vec<D>> {
    m.iter()
        .map(|r| r.iter().map(|&x| D::of(x)).collect())
        .collect()
}

fn transpose(m: &[Vec<D>]) -> Vec<Vec<D>> {
    let cols = m.first().map_or(0, Vec::len);
    (0..cols)
        .map(|j| m.iter().map(|r| r[j].clone()).collect())
        .collect()
}

fn mul(a: &[Vec<D>], b: &[Vec<D>]) -> Vec<Vec<D>> {
    let cols = b.first().map_or(0, Vec::len);
    a.iter()
        .map(|ra| {
            (0..cols)
                .map(|j| {
                    ra.iter()
                        .zip(b)
                        .fold(D::of(0.0), |s, (x, rb)| s.add(&x.mul(&rb[j])))
                })
                .collect()
        })
        .collect()
}

/// `x² X − Y` for a scalar `x` and square matrices.
fn scaled_minus(x: f64, xm: &[Vec<D>], y: &[Vec<D>]) -> Vec<Vec<D>> {
    let x2 = D::of(x).mul(&D::of(x));
    xm.iter()
        .zip(y)
        .map(|(a, b)| a.iter().zip(b).map(|(u, v)| x2.mul(u).sub(v)).collect())
        .collect()
}

fn identity(n: usize) -> Vec<Vec<D>> {
    (0..n)
        .map(|i| (0..n).map(|j| D::of(f64::from(u8::from(i == j)))).collect())
        .collect()
}

/// The constants of the table of claims (DESIGN.md §4.2), exactly (`P ≻ 0` checked before):
/// `growth`, `bk_pp`, `bk_2p`, `b_2p`, `k_norm` by their LMIs, `beta` and `gamma` against
/// `h e^{ah}` times their gains, `lambda` on the enclosure of `M(h) = Φ(h) + Γ(h)BK` and `mu`
/// on the grid.
pub fn check_constants(
    core: &Core,
    flow: &Flow,
    t: &Traj,
    h: f64,
    lp: &Loop,
    tc: &SampledTube,
) -> R<()> {
    let n = core.n;
    let p = dm(&t.p);
    let k = dm(&t.k);
    // growth: 2aP − (PA + AᵀP) ⪰ 0, so ‖Φ(s)‖_{P→P} ≤ e^{as}.
    let pa = mul(&p, &dm(&core.a));
    let two_a = D::of(2.0).mul(&D::of(tc.growth));
    let g: Vec<Vec<D>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| two_a.mul(&p[i][j]).sub(&pa[i][j]).sub(&pa[j][i]))
                .collect()
        })
        .collect();
    psd(&g).map_err(|e| {
        format!(
            "sampled.growth = {} too small: 2aP − (PA + AᵀP) ⪰ 0 fails: {e}",
            tc.growth
        )
    })?;
    // BK: row b[j] is K's row j.
    let mut bk = vec![vec![D::of(0.0); n]; n];
    for (j, &row) in core.b.iter().enumerate() {
        bk[row].clone_from(&k[j]);
    }
    let bkpbk = mul(&transpose(&bk), &mul(&p, &bk));
    let id = identity(n);
    let claims = [
        (
            "bk_pp",
            tc.bk_pp,
            "bk_pp² P − (BK)ᵀP(BK)",
            scaled_minus(tc.bk_pp, &p, &bkpbk),
        ),
        (
            "bk_2p",
            tc.bk_2p,
            "bk_2p² I − (BK)ᵀP(BK)",
            scaled_minus(tc.bk_2p, &id, &bkpbk),
        ),
        (
            "k_norm",
            tc.k_norm,
            "k_norm² I − KᵀK",
            scaled_minus(tc.k_norm, &id, &mul(&transpose(&k), &k)),
        ),
    ];
    for (name, x, what, m) in claims {
        psd(&m).map_err(|e| format!("sampled.{name} = {x} too small: {what} ⪰ 0 fails: {e}"))?;
    }
    let bpb: Vec<Vec<D>> = core
        .b
        .iter()
        .map(|&i| core.b.iter().map(|&j| p[i][j].clone()).collect())
        .collect();
    psd(&scaled_minus(tc.b_2p, &identity(2), &bpb)).map_err(|e| {
        format!(
            "sampled.b_2p = {} too small: b_2p² I − BᵀPB ⪰ 0 fails: {e}",
            tc.b_2p
        )
    })?;
    // beta ≥ h e^{ah} bk_2p, gamma ≥ h e^{ah} b_2p.
    let ah = up_mul(tc.growth, h);
    let e_ah = exp_upper(ah).ok_or_else(|| {
        format!(
            "sampled.growth = {}: a h = {ah} > 1 is out of range (DESIGN.md §4.2)",
            tc.growth
        )
    })?;
    let he = up_mul(h, e_ah);
    for (name, x, gain, what) in [
        ("beta", tc.beta, tc.bk_2p, "h e^{ah} bk_2p"),
        ("gamma", tc.gamma, tc.b_2p, "h e^{ah} b_2p"),
    ] {
        // (Exactly 0 for a zero gain: `up_mul` would give the smallest subnormal.)
        let need = if gain == 0.0 { 0.0 } else { up_mul(he, gain) };
        if !(x >= need) {
            return Err(format!(
                "sampled.{name} = {x} too small: need ≥ {what} = {need:e}"
            ));
        }
    }
    // ‖M‖_{P→P} ≤ ‖M_c‖_{P→P} + sqrt(tr P · tr P⁻¹) ‖R‖_F.
    let tr_p = (0..n).fold(0.0, |s, i| up_add(s, t.p[i][i]));
    let tr_inv = inverse_trace(&qm(&t.p)).map_or(f64::NAN, |x| up_f64(&x));
    let cond = up_mul(tr_p, tr_inv).sqrt().next_up();
    let bound = |enc: &(Mat, Mat), claim: f64| -> R<()> {
        let (mc, rf) = midpoint(core, enc, &t.k)?;
        let pert = up_mul(cond, rf);
        let x = (claim - pert).next_down();
        if !(x >= 0.0) {
            return Err(format!("perturbation bound {pert:e} exceeds it"));
        }
        let mc = dm(&mc);
        let mpm = mul(&transpose(&mc), &mul(&p, &mc));
        psd(&scaled_minus(x, &p, &mpm)).map_err(|e| format!("{e} (pert = {pert:e})"))
    };
    bound(&flow.end, tc.lambda).map_err(|e| {
        format!(
            "sampled.lambda = {} too small: λ'²P − M_cᵀPM_c ⪰ 0 with λ' = λ − pert fails: {e}",
            tc.lambda
        )
    })?;
    // mu, on the grid s_j = j h / J, s_J = h: ‖M(s_j)‖ ≤ μ e^{−aw} − w bk_pp for every j.
    let grid: Vec<f64> = (0..lp.grid)
        .map(|j| j as f64 * h / lp.grid as f64)
        .chain([h])
        .collect();
    let mut w = 0.0f64;
    for pair in grid.windows(2) {
        if !(pair[0] <= pair[1]) {
            return Err(format!("sampled.grid: grid points {pair:?} out of order"));
        }
        w = w.max(I::pt(pair[1]).sub(I::pt(pair[0])).hi);
    }
    let aw = up_mul(tc.growth, w);
    let e_aw =
        exp_upper(aw).ok_or_else(|| format!("sampled.mu: a w = {aw} > 1 is out of range"))?;
    let g = ((tc.mu / e_aw).next_down() - up_mul(w, tc.bk_pp)).next_down();
    if !(g >= 0.0) {
        return Err(format!(
            "sampled.mu = {} too small: μ e^{{−aw}} − w bk_pp < 0 (a = {}, w = {w:e})",
            tc.mu, tc.growth
        ));
    }
    for (j, &sj) in grid[..lp.grid].iter().enumerate() {
        let enc = exp_enclosure(&core.a, sj, sj, DEGREE)
            .ok_or("step h too large for the e^{As} enclosure")?;
        bound(&enc, g).map_err(|e| {
            format!(
                "sampled.mu = {} too small at s_{j} = {sj}: (μ e^{{−aw}} − w bk_pp − pert)²P − M_cᵀPM_c ⪰ 0 fails (μ e^{{−aw}} − w bk_pp ≥ {g}, w = {w:e}): {e}",
                tc.mu
            )
        })?;
    }
    Ok(())
}

/// The interval matrix `M = Φ + Γ·BK` of one enclosure `(Φ, Γ)` (`BK`: row `b[j]` is `K`'s
/// row `j`), as its f64 midpoint `M_c` and an upper bound of the Frobenius norm of its radii
/// (every `M` in the enclosure has `|M − M_c| ≤ R` entrywise).
fn midpoint(core: &Core, (phi, gam): &(Mat, Mat), k: &[Vec<f64>]) -> R<(Vec<Vec<f64>>, f64)> {
    let n = core.n;
    let mut mc = vec![vec![0.0; n]; n];
    let mut sum = 0.0f64;
    for i in 0..n {
        for l in 0..n {
            let mut m = phi[i][l];
            for (j, &row) in core.b.iter().enumerate() {
                m = m.add(gam[i][row].mul(I::pt(k[j][l])));
            }
            let c = m.lo / 2.0 + m.hi / 2.0;
            if !(m.lo.is_finite() && m.hi.is_finite() && c.is_finite()) {
                return Err(format!("the enclosure of M[{i}][{l}] is not finite"));
            }
            let r = (m.hi - c).next_up().max((c - m.lo).next_up()).max(0.0);
            mc[i][l] = c;
            sum = up_add(sum, up_mul(r, r));
        }
    }
    Ok((mc, sum.sqrt().next_up()))
}

/// `tr P⁻¹`, exactly, by Gauss–Jordan elimination (`None` if `P` is singular).
fn inverse_trace(p: &[Vec<Q>]) -> Option<Q> {
    let n = p.len();
    let mut a: Vec<Vec<Q>> = p
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut row = r.clone();
            row.extend((0..n).map(|j| qi(i64::from(i == j))));
            row
        })
        .collect();
    for c in 0..n {
        let piv = (c..n).find(|&i| !a[i][c].is_zero())?;
        a.swap(c, piv);
        let inv = qi(1) / &a[c][c];
        for x in a[c].iter_mut() {
            *x *= &inv;
        }
        let pivot_row = a[c].clone();
        for (i, row) in a.iter_mut().enumerate() {
            if i == c || row[c].is_zero() {
                continue;
            }
            let f = row[c].clone();
            for (x, y) in row.iter_mut().zip(&pivot_row) {
                *x -= &f * y;
            }
        }
    }
    Some((0..n).fold(Q::zero(), |s, i| s + &a[i][n + i]))
}

/// An f64 upper bound of a rational (`+∞` beyond the f64 range).
fn up_f64(x: &Q) -> f64 {
    let mut y = x.to_f64().unwrap_or(f64::INFINITY).max(f64::MIN);
    for _ in 0..4 {
        if y.is_nan() || y == f64::INFINITY || q(y) >= *x {
            return y;
        }
        y = y.next_up();
    }
    f64::INFINITY
}

/// An upper bound of `e^x` for `0 ≤ x ≤ 1` (`None` otherwise): the Taylor polynomial of
/// degree 20 in interval arithmetic plus the Lagrange remainder `e^ξ x^21/21! ≤ 3 x^21/21!`.
pub fn exp_upper(x: f64) -> Option<f64> {
    if !(0.0..=1.0).contains(&x) {
        return None;
    }
    let xi = I::pt(x);
    let (mut term, mut sum) = (I::pt(1.0), I::pt(1.0));
    for n in 1..=20 {
        term = term.mul(xi).div_n(n);
        sum = sum.add(term);
    }
    let rem = up_mul(3.0, term.mul(xi).div_n(21).hi);
    Some(up_add(sum.hi, rem))
}

#[cfg(test)]
mod tests;
