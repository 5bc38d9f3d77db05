use nalgebra::DMatrix;
use playsafe_lmi::*;
unsafe extern "C" {
    fn openblas_set_num_threads(n: i32);
}
fn main() {
    if std::env::var("ONE").is_ok() {
        unsafe { openblas_set_num_threads(1) };
    }
    let mut a = DMatrix::zeros(4, 4);
    for ax in 0..2 {
        a[(2 * ax, 2 * ax + 1)] = 1.0;
        a[(2 * ax + 1, 2 * ax)] = -1.0;
        a[(2 * ax + 1, 2 * ax + 1)] = 0.1;
    }
    let mut b = DMatrix::zeros(4, 2);
    b[(1, 0)] = 1.0;
    b[(3, 1)] = 1.0;
    let mut c = DMatrix::zeros(2, 4);
    c[(0, 0)] = 1.0;
    c[(1, 2)] = 1.0;
    let pi = c.transpose();
    let t0 = std::time::Instant::now();
    let mut st = 0.0;
    for i in 0..50 {
        let t = solve_tube(&TubeProblem {
            a: &a,
            b: &b,
            c: &c,
            pi: &pi,
            alpha: 0.5 + 0.001 * i as f64,
            rho_y: 0.3,
            rho_u: 0.8,
        })
        .unwrap();
        st += t.solve_time;
    }
    println!(
        "N=4 wall {:.3} ms/solve, clarabel {:.3} ms",
        t0.elapsed().as_secs_f64() * 20.0,
        st * 20.0
    );
    // N = 8 chain of integrators, 2 axes
    let mut a = DMatrix::zeros(8, 8);
    let mut b = DMatrix::zeros(8, 2);
    let mut c = DMatrix::zeros(2, 8);
    for ax in 0..2 {
        for j in 0..3 {
            a[(ax * 4 + j, ax * 4 + j + 1)] = 1.0;
        }
        b[(ax * 4 + 3, ax)] = 1.0;
        c[(ax, ax * 4)] = 1.0;
    }
    let pi = c.transpose();
    let t0 = std::time::Instant::now();
    let mut st = 0.0;
    for i in 0..20 {
        let t = solve_tube(&TubeProblem {
            a: &a,
            b: &b,
            c: &c,
            pi: &pi,
            alpha: 0.5 + 0.001 * i as f64,
            rho_y: 0.3,
            rho_u: 5.0,
        })
        .unwrap();
        st += t.solve_time;
        if i == 0 {
            println!("N=8 τ {} check {:?} it {}", t.tau, t.check, t.iterations);
        }
    }
    println!(
        "N=8 wall {:.3} ms/solve, clarabel {:.3} ms",
        t0.elapsed().as_secs_f64() * 50.0,
        st * 50.0
    );
}
