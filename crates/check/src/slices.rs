//! Conditioned slices of the tube (DESIGN.md §2.1, "Quadrotor"; §4): a third enclosure of a
//! flat plant's band maps over one sub-interval's tube, used by `tube::check_band` only where
//! the naive ∩ centred (∩ polar) enclosure over the whole box leaves a band.
//!
//! The box `|e_j| ≤ r σ_q,j` ignores the correlations inside the tube ellipsoid
//! `{e : eᵀPe ≤ r²}`. Fix one coordinate `i` and cut its range into [`SLICES`] slices
//! `e_i = t ∈ [a, b]`; on each slice every other coordinate, and each row of `K e`, lies in a
//! narrow band around its conditional mean `β t`:
//!
//! **The bound.** Let `Σ = P⁻¹`. If, for a vector `v`, the exact matrix
//!
//! ```text
//! M = [[ s,   0,  e_iᵀ ],
//!      [ 0,   γ², vᵀ   ],
//!      [ e_i, v,  P    ]]
//! ```
//!
//! is positive semidefinite, then for every `e` and `t = e_i`, `u = vᵀe`:
//! `(−t/s, −u/γ², e)ᵀ M (−t/s, −u/γ², e) = eᵀPe − t²/s − u²/γ² ≥ 0` (for `γ > 0`; for `γ = 0`,
//! `M ⪰ 0` forces `v = 0`, so `u = 0`, and the first part alone gives `t²/s ≤ eᵀPe`). So on
//! the tube `eᵀPe ≤ r²`: `|vᵀe| ≤ γ √max(0, r² − t²/s)`. With `v = e_j − β_j e_i` this is
//! `e_j ∈ β_j t ± γ_j ρ`; with `v = K_lᵀ − βK_l e_i` it is `(K e)_l ∈ βK_l t ± γK_l ρ`, where
//! `ρ ≥ √max(0, r² − m/s)` and `m ≤ t²` on the slice. `M ⪰ 0` is decided exactly (module
//! `exact`, fraction-free LDLᵀ) on exactly the f64 numbers `s`, `β`, `γ` used afterwards;
//! how they were found (a plain f64 inverse of `P`) does not matter for soundness.
//!
//! **The enclosure.** A tube point `(q̄ + e, ω* + K e)` with `q̄` in the swept nominal box
//! `qb` and `e_i` in slice `[a, b]` lies in `B × W`, `B = qb + E`, `W = ω* + KE` with the
//! slice's boxes `E`, `KE` ([`slice_boxes`]). Over `B × W` each band component is enclosed by
//! the naive interval value ∩ the mean-value form `f(c) + Σ_v G_v (X_v − c_v)` (`c` the
//! midpoint of `B × W`, `G` the interval gradient over it: the segment from `c` stays in the
//! box). The slices cover `[−r σ_q,i, r σ_q,i] ∋ e_i`, so the hull over the slices encloses the
//! component over the whole tube ([`enclosures`]).

use crate::dual::Dual;
use crate::exact::{psd, D};
use crate::geometry::Budget;
use crate::interval::{up_mul, I};
use crate::plant::Flat;
use crate::tube::{meet, mid};

/// The number of slices of a coordinate's range `[−r σ_q,i, r σ_q,i]` (a power of two, so that
/// the relative cut points `2k/SLICES − 1` are exact).
pub const SLICES: u32 = 32;

/// The relative margin of `s` over `Σ_ii`.
const S_MARGIN: f64 = 1e-9;
/// The relative margin of each `γ²` over its conditional variance.
const G_MARGIN: f64 = 1e-6;
/// The absolute margin of each `γ²`, relative to the unconditioned variance.
const G_FLOOR: f64 = 1e-12;

/// The conditioning data of one coordinate `i` (see the module docs): with `t = e_i`, on
/// `eᵀPe ≤ r²` and `ρ ≥ √max(0, r² − t²/s)`, `e_j ∈ beta[j] t ± gamma[j] ρ` and
/// `(K e)_l ∈ beta_k[l] t ± gamma_k[l] ρ`. Only built by [`Conditioning::new`], which verifies
/// each of these `N + 1` claims exactly.
#[derive(Clone, Debug)]
pub struct Conditioning {
    /// The conditioning coordinate `i`.
    pub i: usize,
    /// `s ≥ Σ_ii` (as the exact test requires).
    pub s: f64,
    /// `β_j ≈ Σ_ji / Σ_ii` (`β_i = 1`).
    pub beta: Vec<f64>,
    /// `γ_j`, `γ_j² ≳ Σ_jj − Σ_ji² / Σ_ii` (`γ_i = 0`).
    pub gamma: Vec<f64>,
    /// `βK_l ≈ (KΣ)_li / Σ_ii` for the two rows of `K`.
    pub beta_k: [f64; 2],
    /// `γK_l`, `γK_l² ≳ (KΣKᵀ)_ll − (KΣ)_li² / Σ_ii`.
    pub gamma_k: [f64; 2],
}

/// `P⁻¹` in plain f64 (Cholesky `P = LLᵀ`, `P⁻¹ = L⁻ᵀ L⁻¹`, from `P`'s lower triangle), or
/// `None` unless `P` is square and every pivot and entry finite and positive where it must
/// be. Only a guess: whatever is used from it is verified exactly.
pub fn inverse(p: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = p.len();
    if p.iter().any(|r| r.len() != n) {
        return None;
    }
    let mut l = vec![vec![0.0; n]; n];
    for j in 0..n {
        let d = p[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        l[j][j] = d.sqrt();
        for i in j + 1..n {
            l[i][j] = (p[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / l[j][j];
        }
    }
    // L⁻¹ (lower triangular), row by row by forward substitution.
    let mut li: Vec<Vec<f64>> = Vec::with_capacity(n);
    for (i, li_row) in l.iter().enumerate() {
        let row = (0..n)
            .map(|c| {
                let known: f64 = (c..i).map(|k| li_row[k] * li[k][c]).sum();
                if c > i {
                    0.0
                } else {
                    (f64::from(u8::from(i == c)) - known) / li_row[i]
                }
            })
            .collect();
        li.push(row);
    }
    let s: Vec<Vec<f64>> = (0..n)
        .map(|a| {
            (0..n)
                .map(|b| (a.max(b)..n).map(|k| li[k][a] * li[k][b]).sum())
                .collect()
        })
        .collect();
    s.iter().flatten().all(|x| x.is_finite()).then_some(s)
}

impl Conditioning {
    /// The conditioning data of coordinate `i` for `P` (`N × N`, with its f64 [`inverse`]
    /// `sigma`) and `K` (`2 × N`), computed in f64 with the margins `s = Σ_ii (1 + 10⁻⁹)`,
    /// `γ² = (conditional variance)(1 + 10⁻⁶) + 10⁻¹² · (variance)`, then verified exactly
    /// ([`Conditioning::verify`]). `None` (no error) where a number is not finite, `Σ_ii ≤ 0`,
    /// a shape is wrong, or the exact test fails.
    pub fn new(p: &[Vec<f64>], sigma: &[Vec<f64>], k: &[Vec<f64>], i: usize) -> Option<Self> {
        let n = p.len();
        let square =
            |m: &[Vec<f64>], rows: usize| m.len() == rows && m.iter().all(|r| r.len() == n);
        if i >= n || !square(p, n) || !square(sigma, n) || !square(k, 2) {
            return None;
        }
        let sii = sigma[i][i];
        let s = sii * (1.0 + S_MARGIN);
        let gamma =
            |var: f64, scale: f64| (var * (1.0 + G_MARGIN) + G_FLOOR * scale).sqrt().next_up();
        let (mut beta, mut gam) = (vec![1.0; n], vec![0.0; n]);
        for j in (0..n).filter(|&j| j != i) {
            let sji = sigma[j][i];
            beta[j] = sji / sii;
            gam[j] = gamma(sigma[j][j] - sji * sji / sii, sigma[j][j]);
        }
        let ks: Vec<Vec<f64>> = k
            .iter()
            .map(|kl| {
                (0..n)
                    .map(|m| (0..n).map(|a| kl[a] * sigma[a][m]).sum())
                    .collect()
            })
            .collect();
        let kk = [0, 1].map(|l| (0..n).map(|m| ks[l][m] * k[l][m]).sum::<f64>());
        let beta_k = [0, 1].map(|l| ks[l][i] / sii);
        let gamma_k = [0, 1].map(|l| gamma(kk[l] - ks[l][i] * ks[l][i] / sii, kk[l]));
        let c = Conditioning {
            i,
            s,
            beta,
            gamma: gam,
            beta_k,
            gamma_k,
        };
        let numbers = [s, sii].into_iter().chain(beta_k).chain(gamma_k);
        let finite = numbers
            .chain(c.beta.iter().copied())
            .chain(c.gamma.iter().copied())
            .all(f64::is_finite);
        (finite && sii > 0.0 && c.verify(p, k)).then_some(c)
    }

    /// The exact test of every claim (see the module docs): for each `j ≠ i` the matrix `M`
    /// with `v = e_j − β_j e_i`, `γ = γ_j`, and for each row `l` of `K` with
    /// `v = K_lᵀ − βK_l e_i`, `γ = γK_l`, is positive semidefinite, in exact dyadic arithmetic
    /// on the f64 numbers as stored (`γ²` the exact square of the stored `γ`). False for a
    /// non-finite number, a negative `γ` or `s`, a wrong shape or a `P` not exactly symmetric.
    pub fn verify(&self, p: &[Vec<f64>], k: &[Vec<f64>]) -> bool {
        let (n, i) = (p.len(), self.i);
        let shapes = i < n
            && p.iter().all(|r| r.len() == n)
            && k.len() == 2
            && k.iter().all(|r| r.len() == n)
            && self.beta.len() == n
            && self.gamma.len() == n
            && (0..n).all(|a| (0..a).all(|b| p[a][b] == p[b][a]));
        // Signs: the stored `γ` (not only `γ²`) and `s` are what the slices use.
        let signs = self.s > 0.0 && self.gamma.iter().chain(&self.gamma_k).all(|&x| x >= 0.0);
        let numbers = [self.s].into_iter().chain(self.beta_k).chain(self.gamma_k);
        let finite = numbers
            .chain(self.beta.iter().copied())
            .chain(self.gamma.iter().copied())
            .chain(p.iter().flatten().copied())
            .chain(k.iter().flatten().copied())
            .all(f64::is_finite);
        if !(shapes && signs && finite) {
            return false;
        }
        let of = D::of;
        let mut claims: Vec<(f64, Vec<D>)> = Vec::new();
        for j in (0..n).filter(|&j| j != i) {
            let mut v = vec![of(0.0); n];
            v[j] = of(1.0);
            v[i] = of(-self.beta[j]);
            claims.push((self.gamma[j], v));
        }
        for (l, kl) in k.iter().enumerate() {
            let mut v: Vec<D> = kl.iter().map(|&x| of(x)).collect();
            v[i] = of(kl[i]).sub(&of(self.beta_k[l]));
            claims.push((self.gamma_k[l], v));
        }
        claims.into_iter().all(|(g, v)| {
            let mut m = vec![vec![of(0.0); n + 2]; n + 2];
            m[0][0] = of(self.s);
            m[1][1] = of(g).mul(&of(g));
            m[0][2 + i] = of(1.0);
            m[2 + i][0] = of(1.0);
            for (a, x) in v.iter().enumerate() {
                m[1][2 + a] = x.clone();
                m[2 + a][1] = x.clone();
                for b in 0..n {
                    m[2 + a][2 + b] = of(p[a][b]);
                }
            }
            psd(&m).is_ok()
        })
    }
}

/// The tube's size at one step: its radius `r` (`eᵀPe ≤ r²`), the per-coordinate half-widths
/// `gq[j] = r σ_q,j` (rounded up) and the feedback's bound `ru = r σ_u` (`‖K e‖ ≤ ru`).
pub struct Size {
    /// `r`.
    pub r: f64,
    /// `r σ_q,j`.
    pub gq: Vec<f64>,
    /// `r σ_u`.
    pub ru: f64,
}

/// One slice's boxes: `e ∈ E` (`E_i = [a, b]`) and `K e ∈ KE` for every tube error with
/// `e_i ∈ [a, b]`.
#[derive(Clone, Debug)]
pub struct SliceBox {
    /// The error box `E`.
    pub e: Vec<I>,
    /// The feedback box `KE`.
    pub ke: [I; 2],
}

/// The [`SLICES`] slices of coordinate `c.i` at the tube size `size`: `[−gq_i, gq_i]` cut at
/// `gq_i (2k/SLICES − 1)` (adjacent slices share their f64 ends, the first starts at `−gq_i`,
/// the last ends at `gq_i`, so they cover it), and on each, outward rounded,
/// `m = min t²` (rounded down), `ρ = √max(0, r² − m/s)` (rounded up),
/// `E_j = (β_j [a, b] ± γ_j ρ) ∩ [−gq_j, gq_j]`, `KE_l = (βK_l [a, b] ± γK_l ρ) ∩ [−ru, ru]`.
/// A slice with an empty box holds no tube error: `None`. `None` altogether (no slicing, not
/// an empty tube) for wrong shapes, a negative `s` or `γ`, or a NaN anywhere.
pub fn slice_boxes(c: &Conditioning, size: &Size) -> Option<Vec<Option<SliceBox>>> {
    let (n, i) = (c.beta.len(), c.i);
    let g = *size.gq.get(i)?;
    let signs = c.s > 0.0 && c.gamma.iter().chain(&c.gamma_k).all(|&x| x >= 0.0);
    if size.gq.len() != n || c.gamma.len() != n || !(g >= 0.0) || !signs {
        return None;
    }
    let edge = |k: u32| g * (f64::from(2 * k) / f64::from(SLICES) - 1.0);
    let band = |beta: f64, gamma: f64, ab: I, rho: f64, lim: f64| {
        let gr = up_mul(gamma, rho);
        meet(I::pt(beta) * ab + I::new(-gr, gr), I::new(-lim, lim))
    };
    let nan = |x: &I| x.lo.is_nan() || x.hi.is_nan();
    let mut slices = Vec::with_capacity(SLICES as usize);
    for k in 0..SLICES {
        let (a, b) = (edge(k), edge(k + 1));
        let m = if a <= 0.0 && 0.0 <= b {
            0.0
        } else {
            I::pt(a.abs().min(b.abs())).sq().lo
        };
        let rho = I::pt(size.r).sq().sub(I::pt(m).div(I::pt(c.s))).sqrt_hi();
        let ab = I::new(a, b);
        let e: Vec<I> = (0..n)
            .map(|j| {
                if j == i {
                    ab
                } else {
                    band(c.beta[j], c.gamma[j], ab, rho, size.gq[j])
                }
            })
            .collect();
        let ke = [0, 1].map(|l| band(c.beta_k[l], c.gamma_k[l], ab, rho, size.ru));
        if rho.is_nan() || e.iter().chain(&ke).any(nan) {
            return None;
        }
        let empty = |x: &I| x.lo > x.hi;
        let held = !(e.iter().chain(&ke).any(empty));
        slices.push(held.then_some(SliceBox { e, ke }));
    }
    Some(slices)
}

/// The enclosure of each component of [`Flat::band`] over the tube of one sub-interval
/// (swept nominal box `qb`, nominal input `w`, size `size`) conditioned on coordinate `c.i`:
/// the hull over the slices of `naive ∩ centred` on each slice's box (module docs). NaN for
/// a component where a slice gives NaN; `None` for wrong shapes (or if no slice is left).
pub fn enclosures(
    flat: &Flat,
    c: &Conditioning,
    qb: &[I],
    w: [f64; 2],
    size: &Size,
) -> Option<Vec<I>> {
    match (flat, qb.len()) {
        (Flat::Quad(_), 8) => hull::<10>(flat, c, qb, w, size),
        (Flat::Car(_), 4) => hull::<6>(flat, c, qb, w, size),
        _ => None,
    }
}

/// [`enclosures`] with `V = N + 2` variables (`q`, then `ω`).
fn hull<const V: usize>(
    flat: &Flat,
    c: &Conditioning,
    qb: &[I],
    w: [f64; 2],
    size: &Size,
) -> Option<Vec<I>> {
    let n = V - 2;
    let mut hull: Option<Vec<I>> = None;
    for sb in slice_boxes(c, size)?.into_iter().flatten() {
        if sb.e.len() != n {
            return None;
        }
        let x: [I; V] = std::array::from_fn(|v| {
            if v < n {
                qb[v] + sb.e[v]
            } else {
                I::pt(w[v - n]) + sb.ke[v - n]
            }
        });
        let d: [Dual<V>; V] = std::array::from_fn(|v| Dual::var(x[v], v));
        let over = flat.band(&d[..n], [d[n], d[n + 1]]);
        let cv: [f64; V] = std::array::from_fn(|v| mid(&x[v]));
        let cq: Vec<I> = cv[..n].iter().map(|&x| I::pt(x)).collect();
        let at_c = flat.band(&cq, [I::pt(cv[n]), I::pt(cv[n + 1])]);
        let here: Vec<I> = over
            .iter()
            .zip(at_c)
            .map(|(f, fc)| {
                let centred = (0..V).fold(fc, |s, v| s + f.d[v] * (x[v] - I::pt(cv[v])));
                meet(f.v, centred)
            })
            .collect();
        hull = Some(match hull {
            None => here,
            Some(h) => h.iter().zip(&here).map(|(a, b)| join(*a, *b)).collect(),
        });
    }
    hull
}

/// The hull of two enclosures (NaN if either is).
fn join(a: I, b: I) -> I {
    if [a.lo, a.hi, b.lo, b.hi].iter().any(|x| x.is_nan()) {
        return I::nan();
    }
    I::new(a.lo.min(b.lo), a.hi.max(b.hi))
}

/// The intersection of two enclosures of one quantity, where a NaN one (no enclosure) gives
/// no information: the other.
pub fn tighter(a: I, b: I) -> I {
    let nan = |x: I| x.lo.is_nan() || x.hi.is_nan();
    match (nan(a), nan(b)) {
        (true, _) => b,
        (_, true) => a,
        _ => meet(a, b),
    }
}

/// What computing and exactly verifying one coordinate's conditioning data costs, in slice
/// enclosures (measured: ~1.2 ms for a quadrotor coordinate's nine 10×10 exact tests in the
/// test build, against ~0.2 ms for one slice enclosure).
pub const CONDITIONING_UNITS: usize = 8;

/// The conditioning data of one trajectory, computed lazily per coordinate (once per
/// trajectory and coordinate: `P` and `K` are the trajectory's), with the coordinate that
/// last succeeded, tried first, and the certificate's work budget its slice enclosures are
/// charged to.
pub struct Conditioner<'a> {
    p: &'a [Vec<f64>],
    k: &'a [Vec<f64>],
    sigma: Option<Option<Vec<Vec<f64>>>>,
    cond: Vec<Option<Option<Conditioning>>>,
    last: Option<usize>,
    budget: &'a Budget,
}

impl<'a> Conditioner<'a> {
    /// For a trajectory's `P` (`N × N`) and `K` (`2 × N`), charging its slice enclosures to
    /// `budget`; nothing is computed yet.
    pub fn new(p: &'a [Vec<f64>], k: &'a [Vec<f64>], budget: &'a Budget) -> Self {
        Conditioner {
            p,
            k,
            sigma: None,
            cond: vec![None; p.len()],
            last: None,
            budget,
        }
    }

    /// Charges trying coordinate `i` to the certificate's budget ([`Budget::spend_slices`]):
    /// one slice enclosure, and [`CONDITIONING_UNITS`] more when its conditioning data is yet
    /// to be computed and verified.
    pub fn spend(&self, i: usize) -> Result<(), String> {
        let fresh = self.cond.get(i).is_some_and(Option::is_none);
        self.budget
            .spend_slices(1 + if fresh { CONDITIONING_UNITS } else { 0 })
    }

    /// `K`.
    pub fn k(&self) -> &'a [Vec<f64>] {
        self.k
    }

    /// The coordinates to try, the last successful one first.
    pub fn order(&self) -> Vec<usize> {
        let n = self.cond.len();
        self.last
            .into_iter()
            .chain((0..n).filter(|&i| Some(i) != self.last))
            .collect()
    }

    /// Remembers that coordinate `i` succeeded.
    pub fn succeeded(&mut self, i: usize) {
        self.last = Some(i);
    }

    /// The verified conditioning data of coordinate `i`, computed on first use; `None` where
    /// there is none (see [`Conditioning::new`]).
    pub fn get(&mut self, i: usize) -> Option<&Conditioning> {
        let (p, k) = (self.p, self.k);
        let sigma = self.sigma.get_or_insert_with(|| inverse(p)).as_ref()?;
        self.cond
            .get_mut(i)?
            .get_or_insert_with(|| Conditioning::new(p, sigma, k, i))
            .as_ref()
    }
}

#[cfg(test)]
mod tests;
