//! Measured, printed, not asserted beyond sanity (README "Running the controller on your
//! robot"): code and table sizes, the compiled object's sections (`size -A`), the time per
//! `ps_step` (C) and `step` (Rust) on this machine. Run with `--nocapture` to see them.

use std::process::Command;
use std::time::Instant;

use playsafe_export::{export_c, export_rust};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::*;

/// `.text` and `.rodata` bytes of an object file from `size -A`, if `size` is installed.
fn sections(obj: &std::path::Path) -> Option<(u64, u64)> {
    let out = Command::new("size").arg("-A").arg(obj).output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let get = |name: &str| -> u64 {
        text.lines()
            .filter(|l| {
                l.split_whitespace()
                    .next()
                    .is_some_and(|n| n.starts_with(name))
            })
            .filter_map(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            .sum()
    };
    Some((get(".text"), get(".rodata")))
}

/// Nanoseconds per `ps_step` call: 10⁶ calls on 1024 pre-drawn (trajectory, k, state)
/// triples.
fn time_per_step(lib: &Lib, cert: &playsafe_certify::Certificate) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cases: Vec<(usize, usize, Vec<f64>)> = (0..1024)
        .map(|_| {
            let t = rng.gen_range(0..cert.trajectories.len());
            let k = rng.gen_range(0..cert.trajectories[t].goal_step);
            let mut x = cert.trajectories[t].q[k].clone();
            x.resize(lib.nx, 0.1);
            (t, k, x)
        })
        .collect();
    let n = 1_000_000;
    let start = Instant::now();
    let (mut acc, mut u) = (0.0, vec![0.0; lib.nu]);
    for i in 0..n {
        let (t, k, x) = &cases[i % cases.len()];
        assert_eq!(lib.step_into(*t, *k, x, &mut u), PS_OK);
        acc += u[0];
    }
    assert!(acc.is_finite());
    start.elapsed().as_nanos() as f64 / n as f64
}

#[test]
fn sizes_and_time_per_step() {
    for path in sampled_certificates() {
        let (bytes, cert, s) = load(&path);
        let lib = export_c(&bytes, &s).expect("export");
        let plant = s.plant.plant();
        let built = Lib::build(&lib, plant.state_dim(), plant.input_dim());
        let mut args = CFLAGS.to_vec();
        args.extend(["-c", "-o", "ps.o", "playsafe_controller.c"]);
        cc(&args, built.dir.path());
        let secs = sections(&built.dir.path().join("ps.o"));
        let ns = time_per_step(&built, &cert);
        let (text, rodata) = secs.map_or(("size not installed".into(), String::new()), |(t, r)| {
            (format!("{t}"), format!("{r}"))
        });
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        println!(
            "{name} (C): {} trajectories; .c {} bytes, .h {} bytes; tables {} bytes; -O2 object: .text {text} bytes, .rodata {rodata} bytes; ps_step {ns:.1} ns per call (through FFI, test build)",
            cert.trajectories.len(),
            lib.source.len(),
            lib.header.len(),
            lib.table_bytes,
        );
        let krate = export_rust(&bytes, &s).expect("export");
        let rust = Lib::build_rust(&krate, plant.state_dim(), plant.input_dim());
        let ns = time_per_step(&rust, &cert);
        println!(
            "{name} (Rust): lib.rs {} bytes, tables.rs {} bytes; tables {} bytes; step {ns:.1} ns per call (release, through the test shim's FFI)",
            krate.lib_rs.len(),
            krate.tables_rs.len(),
            krate.table_bytes,
        );
    }
}
