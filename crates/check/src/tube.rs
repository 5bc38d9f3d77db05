//! The tube of one trajectory (DESIGN.md §2): per step the swept nominal set enclosed with
//! the interval Taylor enclosures of `e^{As}`, the input bound, safety, the defect and the
//! radius recursion, and finally the goal.

use crate::dual::Dual;
use crate::exact::q;
use crate::format::{Scenario, Traj};
use crate::geometry::{inside_goal, separated, Budget};
use crate::interval::{exp_enclosure, matvec, up_add, up_mul, Mat, I};
use crate::plant::{Band, Bound, Core, Flat};
use crate::slices::{self, Conditioner, Size};
use num_traits::Signed;

type R<T> = Result<T, String>;

/// Sub-intervals of each step for the swept-set enclosure.
const SUBSTEPS: u32 = 64;
/// Taylor degree of the `e^{As}` enclosure.
pub const DEGREE: u32 = 14;

/// The interval matrix of an f64 matrix.
pub fn im(m: &[Vec<f64>]) -> Mat {
    m.iter()
        .map(|r| r.iter().map(|&x| I::pt(x)).collect())
        .collect()
}

/// Enclosures of `(Φ(s), Γ(s))` at `s = h` and over each of the `SUBSTEPS` sub-intervals of
/// `[0, h]` (they depend only on the plant and `h`: computed once per certificate).
pub struct Flow {
    /// At `s = h`.
    pub end: (Mat, Mat),
    /// Over each sub-interval.
    pub subs: Vec<(Mat, Mat)>,
}

/// The [`Flow`] of the core matrix `a` and the step `h`.
pub fn flow(a: &[Vec<f64>], h: f64) -> R<Flow> {
    let end = exp_enclosure(a, h, h, DEGREE).ok_or("step h too large for the e^{Ah} enclosure")?;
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
            exp_enclosure(a, s0, s1, DEGREE).ok_or("step h too large for the e^{As} enclosure")?,
        );
    }
    Ok(Flow { end, subs })
}

/// An upper bound of `‖v‖_P = sqrt(vᵀPv)` for an interval vector (NaN if not finite).
pub fn p_norm_upper(p: &[Vec<I>], v: &[I]) -> f64 {
    let pv = matvec(p, v);
    pv.iter()
        .zip(v)
        .fold(I::pt(0.0), |s, (a, b)| s.add(a.mul(*b)))
        .sqrt_hi()
}

/// The nominal of one step: `q*_k` and `B ω*_k + c`, and the enclosure
/// `Φ q*_k + Γ (B ω*_k + c)` of `q̄_k(s)` for each enclosure `(Φ, Γ)` of a range of `s`.
pub struct Nominal {
    qk: Vec<I>,
    v: Vec<I>,
}

impl Nominal {
    /// Step `step` of trajectory `t`.
    pub fn new(core: &Core, t: &Traj, step: usize) -> Nominal {
        let w = &t.omega[step];
        let mut v: Vec<I> = core.c.iter().map(|&x| I::pt(x)).collect();
        for (j, &row) in core.b.iter().enumerate() {
            v[row] = v[row].add(I::pt(w[j]));
        }
        Nominal {
            qk: t.q[step].iter().map(|&x| I::pt(x)).collect(),
            v,
        }
    }

    /// The enclosure of `q̄_k(s)` for `s` in the range `(Φ, Γ)` encloses.
    pub fn at(&self, (phi, gam): &(Mat, Mat)) -> Vec<I> {
        let a = matvec(phi, &self.qk);
        let g = matvec(gam, &self.v);
        a.iter().zip(&g).map(|(x, y)| x.add(*y)).collect()
    }
}

/// The input bound of the 4-state plants on every command within `rho` of `ω*_k = w`
/// (`what` names `rho` in messages): `‖w‖ + rho ≤ max` (norm, exact) or
/// `lower_j ≤ w_j ± rho ≤ upper_j` (the point mass' box, exact, since `|x_j| ≤ ‖x‖₂`). The
/// quadrotor's bands are checked on the swept set.
pub fn check_input(bound: &Bound, w: &[f64], rho: f64, what: &str, step: usize) -> R<()> {
    match *bound {
        Bound::Norm(umax) => {
            let room = q(umax) - q(rho);
            if room.is_negative() || q(w[0]) * q(w[0]) + q(w[1]) * q(w[1]) > &room * &room {
                return Err(format!(
                    "input bound exceeded at step {step}: ‖ω‖ = {} + {what} = {rho} > {umax}",
                    w[0].hypot(w[1])
                ));
            }
        }
        Bound::Box(lo, hi) => {
            for j in 0..2 {
                if q(w[j]) - q(rho) < q(lo[j]) || q(w[j]) + q(rho) > q(hi[j]) {
                    return Err(format!(
                        "input bound exceeded at step {step}: ω_{j} = {} ± {what} = {rho} leaves [{}, {}]",
                        w[j], lo[j], hi[j]
                    ));
                }
            }
        }
        Bound::Band(..) => {}
    }
    Ok(())
}

/// Safety of one enclosure `qb` of the swept nominal of step `step`: its output box grown by
/// `g` (`what` names `g` in messages) is separated from every unsafe set.
pub fn check_safe(
    s: &Scenario,
    core: &Core,
    qb: &[I],
    g: f64,
    what: &str,
    step: usize,
    budget: &Budget,
) -> R<()> {
    let [o0, o1] = core.out;
    for (u, set) in s.unsafe_sets.iter().enumerate() {
        if !separated(set, qb[o0], qb[o1], g, budget)
            .map_err(|e| format!("step {step}, unsafe[{u}]: {e}"))?
        {
            return Err(format!(
                "swept output of step {step} grown by {what} = {g} meets unsafe[{u}]: box x ∈ [{}, {}], y ∈ [{}, {}]",
                qb[o0].lo, qb[o0].hi, qb[o1].lo, qb[o1].hi
            ));
        }
    }
    Ok(())
}

/// An upper bound of `‖d_k‖_P` for the defect `d_k = q̄_k(h) − q*_{k+1}`.
pub fn defect(flow: &Flow, nominal: &Nominal, pi: &[Vec<I>], t: &Traj, step: usize) -> f64 {
    let dk: Vec<I> = nominal
        .at(&flow.end)
        .iter()
        .zip(&t.q[step + 1])
        .map(|(e, &x)| e.sub(I::pt(x)))
        .collect();
    p_norm_upper(pi, &dk)
}

/// The next radius `r` must be finite and the defect `dn` small (`‖d_k‖_P < 10⁻³`).
pub fn check_defect(r: f64, dn: f64, step: usize) -> R<()> {
    if !(r.is_finite() && dn < 1e-3) {
        return Err(format!(
            "defect at step {step}: ‖d_k‖_P ≤ {dn:e} (radius {r:e})"
        ));
    }
    Ok(())
}

/// The goal (check 5): `C q*_{k_g}` grown by `r σ_y` inside Goal.
pub fn check_goal(s: &Scenario, core: &Core, t: &Traj, r: f64) -> R<()> {
    let kg = t.goal_step as usize;
    let [o0, o1] = core.out;
    let y = [t.q[kg][o0], t.q[kg][o1]];
    let g = up_mul(r, t.sigma_y);
    if !inside_goal(&s.goal, y, g) {
        return Err(format!(
            "goal: C q_{kg} = {y:?} grown by r σ_y = {g} (r = {r}) not inside Goal, step {kg}"
        ));
    }
    Ok(())
}

/// The tube, step by step from the radius `r`, and the goal (checks 4–5).
pub fn check_tube(
    s: &Scenario,
    core: &Core,
    flow: &Flow,
    t: &Traj,
    bound: &Bound,
    mut r: f64,
    budget: &Budget,
) -> R<()> {
    let kg = t.goal_step as usize;
    let pi = im(&t.p);
    let decay = exp_neg_upper(t.alpha, s.h);
    // A flat plant's conditioning data, computed where first needed (module `slices`).
    let mut cond = Conditioner::new(&t.p, &t.k, budget);
    for step in 0..kg {
        let nominal = Nominal::new(core, t, step);
        let w = &t.omega[step];
        // Input, 4-state plants: ‖ω*_k‖ + r σ_u ≤ max, or the point mass' box.
        let ru = up_mul(r, t.sigma_u);
        check_input(bound, w, ru, "r σ_u", step)?;
        // A flat plant's tube around the swept nominal: |e_i| ≤ r σ_q[i], |(Ke)_j| ≤ r σ_u.
        let size = Size {
            r,
            gq: t.sigma_q.iter().map(|&x| up_mul(r, x)).collect(),
            ru,
        };
        // Safety (and a flat plant's input bands) on the swept set.
        let g = up_mul(r, t.sigma_y);
        for sub in &flow.subs {
            let qb = nominal.at(sub);
            if let Bound::Band(flat, bands) = bound {
                check_band(flat, bands, &qb, [w[0], w[1]], &size, &mut cond).map_err(|e| {
                    format!(
                        "{e} inside the tube at step {step} (t = {:.3} s)",
                        step as f64 * s.h
                    )
                })?;
            }
            check_safe(s, core, &qb, g, "r σ_y", step, budget)?;
        }
        // Radius recursion with the defect.
        let dn = defect(flow, &nominal, &pi, t, step);
        r = up_add(up_mul(decay, r), dn);
        check_defect(r, dn, step)?;
    }
    check_goal(s, core, t, r)
}

/// A flat plant's bands over one sub-interval's tube box: each component of [`Flat::band`]
/// within its band. Cheapest first: the naive enclosure alone (where that fits, so does any
/// intersection with it); then [`band_enclosures`]; then, coordinate by coordinate (the one
/// that last succeeded first), the conditioned slices of module `slices`, intersected into
/// the enclosures found so far (an intersection of sound enclosures is sound) until every
/// component fits. A failure names the tightest enclosure found.
pub(crate) fn check_band(
    flat: &Flat,
    bands: &[Band],
    qb: &[I],
    w: [f64; 2],
    size: &Size,
    cond: &mut Conditioner,
) -> R<()> {
    let leaves = |u: &[I]| {
        bands
            .iter()
            .zip(u)
            .position(|(b, u)| !(b.lo <= u.lo && u.hi <= b.hi))
    };
    let (gq, ru) = (&size.gq, size.ru);
    let grown: Vec<I> = qb
        .iter()
        .zip(gq)
        .map(|(x, &g)| *x + I::new(-g, g))
        .collect();
    if leaves(&flat.band(&grown, w.map(|x| I::pt(x) + I::new(-ru, ru)))).is_none() {
        return Ok(());
    }
    let mut u = band_enclosures(flat, qb, gq, w, ru, cond.k())?;
    let mut out = leaves(&u);
    for i in cond.order() {
        if out.is_none() {
            break;
        }
        cond.spend(i)?;
        let Some(c) = cond.get(i) else { continue };
        if let Some(s) = slices::enclosures(flat, c, qb, w, size) {
            for (u, s) in u.iter_mut().zip(s) {
                *u = slices::tighter(*u, s);
            }
            out = leaves(&u);
            if out.is_none() {
                cond.succeeded(i);
            }
        }
    }
    match out {
        None => Ok(()),
        Some(l) => {
            let (b, u) = (&bands[l], u[l]);
            Err(format!(
                "{} ∈ [{}, {}] leaves [{}, {}]{}",
                b.name, u.lo, u.hi, b.lo, b.hi, b.note
            ))
        }
    }
}

/// Enclosures of the components `f` of [`Flat::band`] over the tube box of one sub-interval:
/// `q = q̄ + e` with `q̄` in the swept nominal box `qb`, `|e_i| ≤ gq_i`, and `ω = w + K e`, so
/// `(q, ω)` lies in the box `(B, W)`, `B = qb ± gq`, `W = w ± ru` (`|(Ke)_j| ≤ r σ_u = ru`).
/// Each is the intersection of the naive enclosure `f(B, W)` and the centred (mean-value)
/// form composed through the feedback, with centre `c = (mid qb, w)`:
///
/// ```text
/// f ∈ f([c]) + Σ_i Gq_i (qb_i − c_i) + Σ_i (Gq_i + (Kᵀ Gω)_i) [−gq_i, gq_i],
/// ```
///
/// `Gq`, `Gω` the interval gradients over `(B, W)` (one [`Dual`] evaluation, whose values are
/// the naive enclosures): the mean value theorem on the segment from `c` to `(q̄ + e, w + K e)`,
/// which stays in the convex `(B, W)`; and with the plant's own [`Flat::polar`] form (the
/// car's `a`, `tan δ`). NaN bounds where a map is singular on the box.
pub fn band_enclosures(
    flat: &Flat,
    qb: &[I],
    gq: &[f64],
    w: [f64; 2],
    ru: f64,
    k: &[Vec<f64>],
) -> R<Vec<I>> {
    let both = match (flat, qb.len()) {
        (Flat::Quad(_), 8) => centred::<10>(flat, qb, gq, w, ru, k),
        (Flat::Car(_), 4) => centred::<6>(flat, qb, gq, w, ru, k),
        (_, n) => return Err(format!("tube box of {n} coordinates for this plant")),
    };
    let polar = flat.polar(qb, gq, w, ru);
    Ok(both
        .into_iter()
        .zip(polar)
        .map(|([a, b], p)| meet(meet(a, b), p))
        .collect())
}

/// The naive enclosure and the centred form of each component (see [`band_enclosures`]),
/// with `V = N + 2` variables (`q`, then `ω`); `gq` and the rows of `k` have `N` entries
/// (checked with the shapes).
fn centred<const V: usize>(
    flat: &Flat,
    qb: &[I],
    gq: &[f64],
    w: [f64; 2],
    ru: f64,
    k: &[Vec<f64>],
) -> Vec<[I; 2]> {
    let n = V - 2;
    let grown: Vec<Dual<V>> = (0..n)
        .map(|i| Dual::var(qb[i] + I::new(-gq[i], gq[i]), i))
        .collect();
    let wb = [0, 1].map(|j| Dual::var(I::pt(w[j]) + I::new(-ru, ru), n + j));
    let over_box = flat.band(&grown, wb);
    let c: Vec<f64> = qb.iter().map(mid).collect();
    let at_c = flat.band(
        &c.iter().map(|&x| I::pt(x)).collect::<Vec<_>>(),
        w.map(I::pt),
    );
    over_box
        .iter()
        .zip(at_c)
        .map(|(f, fc)| {
            let mut sum = fc;
            for i in 0..n {
                let through_k = (0..2).fold(f.d[i], |s, j| s + I::pt(k[j][i]) * f.d[n + j]);
                sum = sum + f.d[i] * (qb[i] - I::pt(c[i])) + through_k * I::new(-gq[i], gq[i]);
            }
            [f.v, sum]
        })
        .collect()
}

/// A point of the interval `x`: its midpoint (or `x.lo` should that round outside).
pub fn mid(x: &I) -> f64 {
    let m = 0.5 * x.lo + 0.5 * x.hi;
    if x.lo <= m && m <= x.hi {
        m
    } else {
        x.lo
    }
}

/// The intersection of two enclosures of one quantity (NaN if either is).
pub fn meet(a: I, b: I) -> I {
    if [a.lo, a.hi, b.lo, b.hi].iter().any(|x| x.is_nan()) {
        return I::nan();
    }
    I::new(a.lo.max(b.lo), a.hi.min(b.hi))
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

#[cfg(test)]
mod band_tests;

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
