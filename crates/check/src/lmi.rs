//! The matrix inequalities of one trajectory, exactly in rational arithmetic (DESIGN.md §2,
//! §4; check 3 of the crate docs), and the fields a certificate derives from `P` (§4.1).

use crate::exact::{ldl, mul, q, qi, Q};
use crate::format::Traj;
use crate::offsets::Pi;
use crate::plant::Core;

type R<T> = Result<T, String>;

/// The matrix of rationals an f64 matrix denotes.
pub fn qm(m: &[Vec<f64>]) -> Vec<Vec<Q>> {
    m.iter()
        .map(|r| r.iter().map(|&x| q(x)).collect())
        .collect()
}

/// The LMIs, exactly (check 3). The decay LMI only with `decay`: a sampled certificate does
/// not claim it (DESIGN.md §4.2).
pub fn check_lmis(core: &Core, t: &Traj, decay: bool) -> R<()> {
    let n = core.n;
    let p = qm(&t.p);
    let k = qm(&t.k);
    ldl(p.clone(), true)
        .map_err(|e| format!("P not positive definite: pivot {} = {:e}", e.index, e.value))?;
    if decay {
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
    }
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

/// Relative width of the window the stated ellipse matrix must lie in: `S ⪯ m ⪯ (1 + WIDTH) S`.
pub const ELLIPSE_WIDTH: f64 = 1e-9;

/// The stated covered ellipse `{d : (d − c)ᵀ m (d − c) ≤ 1}` (DESIGN.md §2, §4.1): derived from
/// `P` and `r_0` as `S = ΠᵀPΠ / r_0²` (`Π` the offset map, module `offsets`), so
/// exactly `S ⪯ m ⪯ (1 + ELLIPSE_WIDTH) S` — the stated set lies inside the proved one and is
/// the same up to rounding. (The centre is checked against `init_offset` with the start.)
pub fn check_ellipse(t: &Traj, pi: &Pi) -> R<()> {
    let m = &t.ellipse.m;
    let p = pi.len();
    if m.len() != p || m.iter().any(|r| r.len() != p) {
        return Err(format!("ellipse.m must be {p}×{p}"));
    }
    let r2 = q(t.r0) * q(t.r0);
    let form = pi.form(&t.p);
    let s = |i: usize, j: usize| form[i][j].to_q() / &r2;
    let wide = qi(1) + Q::new(1.into(), 1_000_000_000.into());
    let below: Vec<Vec<Q>> = (0..p)
        .map(|i| (0..p).map(|j| q(m[i][j]) - s(i, j)).collect())
        .collect();
    let above: Vec<Vec<Q>> = (0..p)
        .map(|i| (0..p).map(|j| &wide * s(i, j) - q(m[i][j])).collect())
        .collect();
    let derived: Vec<Vec<String>> = (0..p)
        .map(|i| {
            (0..p)
                .map(|j| format!("{:e}", form[i][j].approx() / (t.r0 * t.r0)))
                .collect()
        })
        .collect();
    let shown = format!("ellipse.m = {m:?}, but ΠᵀPΠ / r0² = {derived:?}");
    if let Some((i, j)) = (0..p)
        .flat_map(|i| (0..i).map(move |j| (i, j)))
        .find(|&(i, j)| m[i][j] != m[j][i])
    {
        return Err(format!(
            "ellipse.m is not exactly symmetric: m[{i}][{j}] = {:e} ≠ m[{j}][{i}] = {:e}",
            m[i][j], m[j][i]
        ));
    }
    if ldl(below, false).is_err() {
        return Err(format!(
            "{shown}: the stated covered ellipse is not inside the proved one (need m ⪰ ΠᵀPΠ / r0², exactly)"
        ));
    }
    if ldl(above, false).is_err() {
        return Err(format!(
            "{shown}: the stated covered ellipse is smaller than the proved one by more than rounding (need m ⪯ (1 + {ELLIPSE_WIDTH:e}) ΠᵀPΠ / r0²)"
        ));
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
