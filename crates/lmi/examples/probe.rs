use nalgebra::DMatrix;
use playsafe_lmi::*;
fn main() {
    // simple LCG
    let mut s: u64 = 12345;
    let mut r = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let (mut ok, mut ver, mut sol) = (0, 0, 0);
    for _ in 0..300 {
        let n = 2 + (r() * 2.0) as usize;
        let a = DMatrix::from_fn(n, n, |_, _| -2.0 + 4.0 * r());
        let b = DMatrix::from_fn(n, 1, |_, _| -1.5 + 3.0 * r());
        let mut c = DMatrix::zeros(1, n);
        c[(0, 0)] = 1.0;
        let pi = c.transpose();
        let alpha = 2.0 * r();
        let rho_y = 0.05 + 1.95 * r();
        let rho_u = 0.05 + 2.95 * r();
        match solve_tube(&TubeProblem {
            a: &a,
            b: &b,
            c: &c,
            pi: &pi,
            alpha,
            rho_y,
            rho_u,
        }) {
            Ok(_) => ok += 1,
            Err(LmiError::Verification(e)) => {
                ver += 1;
                if ver <= 3 {
                    println!("VER {e}\nA={a} B={b} α={alpha} ρ=({rho_y},{rho_u})");
                }
            }
            Err(e) => {
                sol += 1;
                if sol <= 3 {
                    println!("SOL {e}");
                }
            }
        }
    }
    println!("ok {ok} verification {ver} solver {sol}");
}
