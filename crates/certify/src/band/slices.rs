//! Conditioned slices of the tube (DESIGN.md §2.1 "Quadrotor", issue 21 item 5): a sharper
//! enclosure of a flat band over the tube ellipsoid `{e : eᵀ P e ≤ r²}` than its bounding box.
//!
//! The box `|e_j| ≤ r σ_q,j`, `|(K e)_l| ≤ r σ_u` forgets how strongly the tube's coordinates
//! move together (the quadrotor's acceleration, jerk and `K e` almost in lockstep). Fix one
//! coordinate `e_i = t`: with `Σ = P⁻¹`, the slice of the ellipsoid is an ellipsoid centred on
//! `t Σ_{·i}/Σ_ii`, and for any vector `v`
//!
//! ```text
//! e_i²/s + (vᵀe)²/γ² ≤ eᵀ P e   whenever   [[s, 0, e_iᵀ], [0, γ², vᵀ], [e_i, v, P]] ⪰ 0,
//! ```
//!
//! which holds with `s = Σ_ii`, `v = e_j − β_j e_i`, `β_j = Σ_ji/Σ_ii`,
//! `γ_j² = Σ_jj − Σ_ji²/Σ_ii` (the conditional spread; for the rows of `K`, `v = K_lᵀ − βK_l e_i`
//! with `βK_l = (KΣ)_li/Σ_ii`, `γK_l² = (KΣKᵀ)_ll − (KΣ)_li²/Σ_ii`). So on the slice
//! `t ∈ [a, b]`, with `ρ = √(r² − min t²/s)`, `e_j ∈ β_j [a, b] ± γ_j ρ` and
//! `(K e)_l ∈ βK_l [a, b] ± γK_l ρ` — much narrower than the box where the correlation is
//! strong. `[−r σ_q,i, r σ_q,i]` is cut into [`SLICES`] parts; each part's band components are
//! enclosed by the naive evaluation ∩ the plain mean-value form over its box, and the hull over
//! the parts encloses the components over the whole tube.
//!
//! This is the synthesis side's f64 version, inflated like the checker's (`s` by `10⁻⁹`,
//! `γ²` by `10⁻⁶` relative plus `10⁻¹²` of the unconditional spread): the checker computes the
//! same numbers itself and proves the matrix inequality above exactly before using them.

use nalgebra::DMatrix;

use super::{Dual, FlatBand, Iv, Num};

/// How many parts the conditioned coordinate's range is cut into (the checker's number too).
pub const SLICES: usize = 32;

/// The tube ellipsoid conditioned on one coordinate `e_i` (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Conditioning {
    /// The conditioned coordinate `i`.
    pub i: usize,
    /// `s ≥ Σ_ii`.
    pub s: f64,
    /// `β_j = Σ_ji/Σ_ii` (`β_i = 1`).
    pub beta: Vec<f64>,
    /// `γ_j`, the spread of `e_j − β_j e_i` (`γ_i = 0`).
    pub gamma: Vec<f64>,
    /// `βK_l`, one per row of `K`.
    pub beta_k: Vec<f64>,
    /// `γK_l`, the spread of `(K e)_l − βK_l e_i`.
    pub gamma_k: Vec<f64>,
}

impl Conditioning {
    /// The conditioning on `e_i` of the ellipsoid of shape `sigma = P⁻¹`, with feedback `k`;
    /// `None` unless its numbers are finite and `Σ_ii > 0`.
    pub fn of(sigma: &DMatrix<f64>, k: &DMatrix<f64>, i: usize) -> Option<Self> {
        let n = sigma.nrows();
        let sii = sigma[(i, i)];
        if !(sii > 0.0 && sii.is_finite()) {
            return None;
        }
        let spread = |var: f64, cov: f64| {
            let c = (var - cov * cov / sii).max(0.0) * (1.0 + 1e-6) + 1e-12 * var.abs();
            c.sqrt()
        };
        let beta: Vec<f64> = (0..n).map(|j| sigma[(j, i)] / sii).collect();
        let gamma: Vec<f64> = (0..n)
            .map(|j| {
                if j == i {
                    0.0
                } else {
                    spread(sigma[(j, j)], sigma[(j, i)])
                }
            })
            .collect();
        let ks = k * sigma;
        let ksk = &ks * k.transpose();
        let beta_k: Vec<f64> = (0..k.nrows()).map(|l| ks[(l, i)] / sii).collect();
        let gamma_k: Vec<f64> = (0..k.nrows())
            .map(|l| spread(ksk[(l, l)], ks[(l, i)]))
            .collect();
        let all = beta.iter().chain(&gamma).chain(&beta_k).chain(&gamma_k);
        if !all.clone().all(|x| x.is_finite()) {
            return None;
        }
        Some(Self {
            i,
            s: sii * (1.0 + 1e-9),
            beta,
            gamma,
            beta_k,
            gamma_k,
        })
    }

    /// The conditioning on every coordinate of the tube `(P, K)` (those that have one).
    pub fn all(p: &DMatrix<f64>, k: &DMatrix<f64>) -> Vec<Self> {
        let Some(sigma) = p.clone().cholesky().map(|c| c.inverse()) else {
            return Vec::new();
        };
        (0..p.nrows())
            .filter_map(|i| Self::of(&sigma, k, i))
            .collect()
    }

    /// The slices at radius `r` with box gains `e` (`|e_j| ≤ e_j`) and `g` (`|(K e)_l| ≤ g`):
    /// per part, the box of `e` and the box of `K e` (module docs); `None` for a part that
    /// holds no point of the ellipsoid.
    pub fn slices(&self, r: f64, e: &[f64], g: f64) -> Vec<Option<(Vec<Iv>, Vec<Iv>)>> {
        let span = e[self.i];
        (0..SLICES)
            .map(|part| {
                let at = |p: usize| -span + 2.0 * span * p as f64 / SLICES as f64;
                let t = Iv::new(
                    at(part),
                    if part + 1 == SLICES {
                        span
                    } else {
                        at(part + 1)
                    },
                );
                let least = if t.lo <= 0.0 && 0.0 <= t.hi {
                    0.0
                } else {
                    t.lo.abs().min(t.hi.abs()).powi(2)
                };
                // An empty part (no e of the ellipsoid has e_i there) gives `None`.
                let left = r * r - least / self.s;
                if left < 0.0 {
                    return None;
                }
                let rho = left.sqrt();
                let cond = |beta: f64, gamma: f64, cap: f64| {
                    (t.scale(beta) + Iv::sym(gamma * rho)).meet(Iv::sym(cap))
                };
                let eb = (0..e.len())
                    .map(|j| {
                        if j == self.i {
                            t
                        } else {
                            cond(self.beta[j], self.gamma[j], e[j])
                        }
                    })
                    .collect();
                let kb = self
                    .beta_k
                    .iter()
                    .zip(&self.gamma_k)
                    .map(|(&b, &c)| cond(b, c, g))
                    .collect();
                Some((eb, kb))
            })
            .collect()
    }
}

/// Each band component over the tube's conditioned slices on `cond.i`: the hull over the parts
/// of `naive ∩ centred` on the part's box `q ∈ qb + E`, `ω ∈ w + KE`; `None` where a part
/// reaches the flat maps' singularity.
pub fn enclose_sliced<const V: usize, B: FlatBand<V>>(
    band: &B,
    cond: &Conditioning,
    qb: &[Iv],
    r: f64,
    e: &[f64],
    w: &[f64],
    g: f64,
) -> Option<Vec<Iv>> {
    let n = B::N;
    let mut hull: Option<Vec<Iv>> = None;
    for (eb, kb) in cond.slices(r, e, g).into_iter().flatten() {
        let vars: Vec<Iv> = (0..n)
            .map(|i| qb[i] + eb[i])
            .chain(w.iter().zip(&kb).map(|(&w, &k)| Iv::pt(w) + k))
            .collect();
        let d: Vec<Dual<V>> = vars
            .iter()
            .enumerate()
            .map(|(v, &x)| Dual::var(x, v))
            .collect();
        let f = band.eval(&d[..n], &d[n..])?;
        let c: Vec<Iv> = vars.iter().map(|x| Iv::pt(x.mid())).collect();
        let fc = band.eval(&c[..n], &c[n..])?;
        let part: Vec<Iv> = f
            .iter()
            .zip(fc)
            .map(|(f, fc)| {
                let centred = (0..V).fold(fc, |acc, v| acc + f.g[v] * (vars[v] - c[v]));
                f.v.meet(centred)
            })
            .collect();
        hull = Some(match hull {
            None => part,
            Some(h) => h.iter().zip(part).map(|(h, p)| h.hull(p)).collect(),
        });
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{quad, uniform};
    use super::super::{enclose, QuadrotorBand};
    use super::*;
    use nalgebra::DVector;
    use proptest::prelude::*;

    /// `P = A Aᵀ + 0.1 I` from the entries of `A`.
    fn spd(n: usize, a: &[f64]) -> DMatrix<f64> {
        let a = DMatrix::from_row_slice(n, n, &a[..n * n]);
        &a * a.transpose() + DMatrix::identity(n, n) * 0.1
    }

    /// A point with `eᵀ P e = r² ‖u‖²`: `e = r L⁻ᵀ u`, `P = L Lᵀ`.
    fn on_ellipsoid(p: &DMatrix<f64>, r: f64, u: &DVector<f64>) -> DVector<f64> {
        let l = p.clone().cholesky().unwrap().l();
        l.transpose().solve_upper_triangular(u).unwrap() * r
    }

    /// The box gains `r √Σ_jj` and `r max_l √(KΣKᵀ)_ll` (what σ_q, σ_u bound).
    fn gains(p: &DMatrix<f64>, k: &DMatrix<f64>, r: f64) -> (Vec<f64>, f64) {
        let s = p.clone().cholesky().unwrap().inverse();
        let ksk = k * &s * k.transpose();
        let e = (0..p.nrows()).map(|j| r * s[(j, j)].sqrt() * (1.0 + 1e-9));
        let g = (0..k.nrows())
            .map(|l| ksk[(l, l)].sqrt())
            .fold(0.0, f64::max);
        (e.collect(), r * g * (1.0 + 1e-9))
    }

    proptest! {
        /// Every point of the ellipsoid lies in the slice that holds its `e_i`: `e` in its
        /// box of `e`, `K e` in its box of `K e`.
        #[test]
        fn slices_cover_the_ellipsoid(
            n in prop_oneof![Just(4usize), Just(8usize)],
            a in proptest::collection::vec(-1.0..1.0f64, 64),
            k in proptest::collection::vec(-5.0..5.0f64, 16),
            r in 0.01..3.0f64,
            u in proptest::collection::vec(-1.0..1.0f64, 8),
        ) {
            let p = spd(n, &a);
            let k = DMatrix::from_row_slice(2, n, &k[..2 * n]);
            let u = DVector::from_column_slice(&u[..n]);
            let u = if u.norm() > 1.0 { &u / u.norm() } else { u };
            let e = on_ellipsoid(&p, r, &u);
            let ke = &k * &e;
            let (gq, g) = gains(&p, &k, r);
            let all = Conditioning::all(&p, &k);
            prop_assert_eq!(all.len(), n);
            for c in &all {
                let slices = c.slices(r, &gq, g);
                let tol = 1e-9 * r;
                let hit = slices
                    .iter()
                    .flatten()
                    .find(|(eb, _)| eb[c.i].contains(e[c.i]))
                    .unwrap();
                for j in 0..n {
                    let b = hit.0[j];
                    prop_assert!(b.lo - tol <= e[j] && e[j] <= b.hi + tol, "e_{} = {} ∉ {:?}", j, e[j], b);
                }
                for l in 0..2 {
                    let b = hit.1[l];
                    prop_assert!(b.lo - tol <= ke[l] && ke[l] <= b.hi + tol, "(Ke)_{} = {} ∉ {:?}", l, ke[l], b);
                }
            }
        }
    }

    /// A tube whose acceleration, jerk and feedback move together (as the LMI's are): the
    /// sliced enclosure contains `Υ` at points of the tube and is strictly tighter than the
    /// box's naive ∩ centred one for `u2`.
    #[test]
    fn sliced_quadrotor_enclosure_is_sound_and_tighter() {
        let p_quad = quad();
        let band = QuadrotorBand::new(p_quad, &[1.962, -10.0], &[19.62, 10.0]).unwrap();
        // Σ with strong correlation between Ẍ (4), X⃛ (6) and the feedback's first row.
        let mut a = DMatrix::<f64>::identity(8, 8) * 0.05;
        for (i, j, v) in [
            (4, 6, 0.9),
            (6, 4, 0.9),
            (2, 4, 0.5),
            (5, 7, 0.9),
            (7, 5, 0.9),
        ] {
            a[(i, j)] = v;
        }
        let sigma = &a * a.transpose() + DMatrix::identity(8, 8) * 0.01;
        let p = sigma.clone().cholesky().unwrap().inverse();
        let mut k = DMatrix::zeros(2, 8);
        k[(0, 4)] = -3.0;
        k[(0, 6)] = -4.0;
        k[(1, 5)] = -3.0;
        k[(1, 7)] = -4.0;
        let r = 1.0;
        let (gq, g) = gains(&p, &k, r);
        let qb: Vec<Iv> = (0..8)
            .map(|i| Iv::around(0.0, 1e-3 * (i + 1) as f64))
            .collect();
        let w = [0.5, -0.2];
        let boxed = enclose(&band, &qb, &gq, &w, g, &k).unwrap();
        let all = Conditioning::all(&p, &k);
        let sliced: Vec<Vec<Iv>> = all
            .iter()
            .map(|c| enclose_sliced(&band, c, &qb, r, &gq, &w, g).unwrap())
            .collect();
        let best = sliced
            .iter()
            .map(|s| s[1].width())
            .fold(f64::INFINITY, f64::min);
        assert!(
            best < 0.8 * boxed[1].tight().width(),
            "sliced u2 width {best} vs box {:?}",
            boxed[1].tight()
        );
        let mut rnd = uniform(3);
        for _ in 0..2000 {
            let u = DVector::from_iterator(8, (0..8).map(|_| rnd()));
            let u = if u.norm() > 1.0 { &u / u.norm() } else { u };
            let e = on_ellipsoid(&p, r, &u);
            let q = DVector::from_iterator(
                8,
                (0..8).map(|i| qb[i].mid() + rnd() * qb[i].width() / 2.0 + e[i]),
            );
            let om = DVector::from_column_slice(&w) + &k * &e;
            let (uv, _) = p_quad.upsilon(&q, &om).unwrap();
            for s in &sliced {
                for j in 0..2 {
                    let tol = 1e-9 * (1.0 + uv[j].abs());
                    assert!(
                        s[j].lo - tol <= uv[j] && uv[j] <= s[j].hi + tol,
                        "{} ∉ {:?}",
                        uv[j],
                        s[j]
                    );
                }
            }
        }
    }

    /// A singular or non-finite `Σ` gives no conditioning.
    #[test]
    fn hostile_shapes_give_no_conditioning() {
        let k = DMatrix::zeros(2, 4);
        let mut s = DMatrix::<f64>::identity(4, 4);
        s[(1, 1)] = 0.0;
        assert!(Conditioning::of(&s, &k, 1).is_none());
        s[(1, 1)] = f64::NAN;
        assert!(Conditioning::of(&s, &k, 1).is_none());
        s[(1, 1)] = 1.0;
        s[(0, 2)] = f64::INFINITY;
        assert!(Conditioning::of(&s, &k, 0).is_none());
        let mut p = DMatrix::<f64>::identity(4, 4);
        p[(3, 3)] = -1.0;
        assert!(Conditioning::all(&p, &k).is_empty());
    }
}
