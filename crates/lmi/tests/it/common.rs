//! Test helpers: an exact rational re-check of a tube, as the independent checker does it
//! (DESIGN.md §4), and the rigid-object core.

#![allow(dead_code)]

use nalgebra::DMatrix;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};
use playsafe_lmi::Tube;

/// An exact rational matrix, row-major.
pub type RMat = Vec<Vec<BigRational>>;

/// The exact value of a float.
pub fn rat(x: f64) -> BigRational {
    BigRational::from_float(x).expect("finite")
}

/// The exact values of a float matrix.
pub fn rmat(m: &DMatrix<f64>) -> RMat {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| rat(m[(i, j)])).collect())
        .collect()
}

fn zeros(r: usize, c: usize) -> RMat {
    vec![vec![BigRational::zero(); c]; r]
}

fn mul(a: &RMat, b: &RMat) -> RMat {
    let (r, k, c) = (a.len(), b.len(), b[0].len());
    let mut out = zeros(r, c);
    for i in 0..r {
        for l in 0..k {
            if a[i][l].is_zero() {
                continue;
            }
            for j in 0..c {
                if !b[l][j].is_zero() {
                    out[i][j] += &a[i][l] * &b[l][j];
                }
            }
        }
    }
    out
}

fn tr(a: &RMat) -> RMat {
    (0..a[0].len())
        .map(|j| (0..a.len()).map(|i| a[i][j].clone()).collect())
        .collect()
}

/// Positive definiteness by exact Gaussian elimination: all pivots (ratios of leading principal
/// minors) positive.
pub fn exact_pd(mut m: RMat) -> bool {
    for k in 0..m.len() {
        let (top, bottom) = m.split_at_mut(k + 1);
        let pivot = &top[k];
        if !pivot[k].is_positive() {
            return false;
        }
        for row in bottom {
            if row[k].is_zero() {
                continue;
            }
            let f = &row[k] / &pivot[k];
            for (x, p) in row.iter_mut().zip(pivot).skip(k + 1) {
                *x -= &f * p;
            }
        }
    }
    true
}

/// `[s² I, M; Mᵀ, P]` exactly.
fn gain_block(p: &RMat, map: &RMat, s: f64) -> RMat {
    let (r, n) = (map.len(), p.len());
    let s2 = rat(s) * rat(s);
    let mut out = zeros(r + n, r + n);
    for i in 0..r {
        out[i][i] = s2.clone();
        for j in 0..n {
            out[i][r + j] = map[i][j].clone();
            out[r + j][i] = map[i][j].clone();
        }
    }
    for i in 0..n {
        for j in 0..n {
            out[r + i][r + j] = p[i][j].clone();
        }
    }
    out
}

/// Re-checks a tube exactly: `P ≻ 0`, `−((A+BK)ᵀP + P(A+BK) + 2αP) ≻ 0`, the claimed gains
/// `[σ² I, C; Cᵀ, P] ≻ 0`, `[σ_u² I, K; Kᵀ, P] ≻ 0`, the budgets and `Πᵀ P Π ≺ I/τ`.
/// `a` may be given exactly (e.g. with `1/10` instead of the float `0.1`).
pub fn exact_check(
    a: &RMat,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
    t: &Tube,
) -> Result<(), String> {
    let n = a.len();
    let p = rmat(&t.p);
    if (0..n).any(|i| (0..n).any(|j| p[i][j] != p[j][i])) {
        return Err("P is not symmetric".into());
    }
    if !exact_pd(p.clone()) {
        return Err("P is not positive definite".into());
    }
    let k = rmat(&t.k);
    let bk = mul(&rmat(b), &k);
    let acl: RMat = (0..n)
        .map(|i| (0..n).map(|j| &a[i][j] + &bk[i][j]).collect())
        .collect();
    let w = mul(&tr(&acl), &p);
    let two_alpha = rat(t.alpha) * rat(2.0);
    let m: RMat = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| -(&w[i][j] + &w[j][i] + &two_alpha * &p[i][j]))
                .collect()
        })
        .collect();
    if !exact_pd(m) {
        return Err("decay LMI fails exactly".into());
    }
    if !exact_pd(gain_block(&p, &rmat(c), t.sigma_y)) {
        return Err("[σ_y² I, C; Cᵀ, P] fails exactly".into());
    }
    if !exact_pd(gain_block(&p, &k, t.sigma_u)) {
        return Err("[σ_u² I, K; Kᵀ, P] fails exactly".into());
    }
    if !(t.sigma_y <= t.rho_y && t.sigma_u <= t.rho_u) {
        return Err("a claimed gain exceeds its budget".into());
    }
    let pir = rmat(pi);
    let pp = mul(&mul(&tr(&pir), &p), &pir);
    let inv_tau = BigRational::one() / rat(t.tau);
    let cover: RMat = (0..pp.len())
        .map(|i| {
            (0..pp.len())
                .map(|j| {
                    let d = if i == j {
                        inv_tau.clone()
                    } else {
                        BigRational::zero()
                    };
                    d - &pp[i][j]
                })
                .collect()
        })
        .collect();
    if !exact_pd(cover) {
        return Err("Πᵀ P Π ≺ I/τ fails exactly".into());
    }
    Ok(())
}

/// The rigid object's linear core (DESIGN.md §2, eq. (17)): per axis `p' = v`,
/// `v' = −p + 0.1 v + w`, states `(p_x, v_x, p_y, v_y)`, `y = (p_x, p_y)`, `Π = Cᵀ`.
pub fn rigid_core() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(4, 4);
    let mut b = DMatrix::zeros(4, 2);
    let mut c = DMatrix::zeros(2, 4);
    for ax in 0..2 {
        a[(2 * ax, 2 * ax + 1)] = 1.0;
        a[(2 * ax + 1, 2 * ax)] = -1.0;
        a[(2 * ax + 1, 2 * ax + 1)] = 0.1;
        b[(2 * ax + 1, ax)] = 1.0;
        c[(ax, 2 * ax)] = 1.0;
    }
    let pi = c.transpose();
    (a, b, c, pi)
}

/// The rigid-object `A` with `0.1` read as the exact `1/10` (a checker's own model).
pub fn rigid_a_exact() -> RMat {
    let mut a = rmat(&rigid_core().0);
    let tenth = BigRational::new(1.into(), 10.into());
    a[1][1] = tenth.clone();
    a[3][3] = tenth;
    a
}

/// The quadrotor's flat core (DESIGN.md §2): four integrators per axis, `q = [η; η'; η''; η''']`
/// with `η ∈ R²` (interleaved), `ω = η''''`, `y = η`, `Π = Cᵀ`, `N = 8`.
pub fn quadrotor_chain() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(8, 8);
    for i in 0..6 {
        a[(i, i + 2)] = 1.0;
    }
    let mut b = DMatrix::zeros(8, 2);
    b[(6, 0)] = 1.0;
    b[(7, 1)] = 1.0;
    let c = DMatrix::identity(2, 8);
    let pi = c.transpose();
    (a, b, c, pi)
}
