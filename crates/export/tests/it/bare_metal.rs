//! The generated `no_std` crate on an emulated Cortex-M4F (QEMU's `mps2-an386` board): a tiny
//! firmware written here (vector table, reset handler enabling the FPU, ARM semihosting, all
//! by hand: no cortex-m crates) draws deterministic pseudo-random cases, calls `step` and
//! `select` on the target, and prints each case's inputs and outputs as hex bit patterns; the
//! host recomputes every case with the Rust reference and asserts what `equality.rs` asserts
//! of the host builds. Skipped, loudly, where the target's standard library or
//! `qemu-system-arm` is missing (`scripts/install-embedded-test.sh` installs both).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use nalgebra::DVector;
use playsafe_certify::format::sha256_hex;
use playsafe_certify::{Certificate, Controller, ControllerError};
use playsafe_export::{export_rust, RustCrate};
use playsafe_plants::{InitDomain, Scenario};

use crate::common::*;
use crate::equality::relative;
use crate::firmware::{FIRMWARE, LINK_X};
use crate::rust_build::{build_lock, build_thumb, thumb_installed, THUMB};

/// `step` cases drawn near the nominal per certificate.
const N_STEP: usize = 10_000;
/// `select` cases drawn in and around Init per certificate.
const N_SELECT: usize = 500;
/// QEMU is killed after this long.
const QEMU_TIMEOUT: Duration = Duration::from_secs(60);

const QEMU: &str = "qemu-system-arm";

/// Writes `contents` to `path` unless it already holds exactly that (keeps cargo incremental).
fn put(path: &Path, contents: &str) {
    if std::fs::read_to_string(path).is_ok_and(|old| old == contents) {
        return;
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, contents).unwrap();
}

fn f64_array(v: &[f64]) -> String {
    let items: Vec<String> = v
        .iter()
        .map(|x| format!("f64::from_bits(0x{:016x})", x.to_bits()))
        .collect();
    format!("[{}]", items.join(", "))
}

/// Init's bounding box of offsets.
fn init_box(s: &Scenario) -> (Vec<f64>, Vec<f64>) {
    match &s.init.domain {
        InitDomain::Box { lower, upper } => (lower.clone(), upper.clone()),
        InitDomain::Disk { center, radius } => (
            center.iter().map(|c| c - radius).collect(),
            center.iter().map(|c| c + radius).collect(),
        ),
    }
}

/// Lays out the generated crate and the firmware beside it, builds the firmware (release)
/// and returns the ELF's path.
fn build_firmware(krate: &RustCrate, s: &Scenario) -> PathBuf {
    let (lo, hi) = init_box(s);
    let main_rs = FIRMWARE
        .replace("@NSTEP@", &N_STEP.to_string())
        .replace("@NSELECT@", &N_SELECT.to_string())
        .replace("@LO@", &f64_array(&lo))
        .replace("@HI@", &f64_array(&hi));
    let mut all: String = krate.files().iter().map(|(_, c)| *c).collect();
    all.push_str(&main_rs);
    all.push_str(LINK_X);
    let id = sha256_hex(all.as_bytes())[..16].to_string();
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("export-bare");
    let base = root.join(&id);
    for (rel, contents) in krate.files() {
        put(&base.join("controller").join(rel), contents);
    }
    let fw = base.join("firmware");
    put(
        &fw.join("Cargo.toml"),
        "[package]\nname = \"ps-firmware\"\nversion = \"0.0.0\"\nedition = \"2021\"\npublish = false\n\n\
         [[bin]]\nname = \"ps-firmware\"\npath = \"main.rs\"\ntest = false\nbench = false\n\n\
         [dependencies]\nplaysafe-controller = { path = \"../controller\" }\n\n\
         [profile.release]\npanic = \"abort\"\ndebug = false\n\n[workspace]\n",
    );
    put(&fw.join("main.rs"), &main_rs);
    put(&fw.join("link.x"), LINK_X);
    let target = root.join("target");
    let _one = build_lock();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "build",
            "--release",
            "--quiet",
            "--offline",
            "--target",
            THUMB,
        ])
        .current_dir(&fw)
        .env("CARGO_TARGET_DIR", &target)
        .env(
            "RUSTFLAGS",
            format!("-D warnings -C link-arg=-T{}", fw.join("link.x").display()),
        )
        .env_remove("CARGO_BUILD_TARGET")
        .output()
        .expect("run cargo");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && !stderr.contains("warning"),
        "building the firmware in {} failed or warned:\n{stderr}",
        fw.display()
    );
    let elf = target.join(THUMB).join("release/ps-firmware");
    let copy = base.join("ps-firmware.elf");
    std::fs::copy(&elf, &copy).expect("copy the firmware");
    copy
}

/// The sizes of `.text` and `.rodata` of `elf` (`size -A`), if `size` runs.
fn sizes(elf: &Path) -> Option<(u64, u64)> {
    let out = Command::new("size").arg("-A").arg(elf).output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let of = |name: &str| {
        text.lines().find_map(|l| {
            let mut w = l.split_whitespace();
            (w.next() == Some(name)).then(|| w.next()?.parse().ok())?
        })
    };
    Some((of(".text")?, of(".rodata")?))
}

/// Runs `elf` in QEMU (killed after [`QEMU_TIMEOUT`]); returns what it printed and the wall
/// time.
fn run_qemu(elf: &Path) -> (String, Duration) {
    let dir = elf.parent().unwrap();
    let (out_path, err_path) = (dir.join("qemu.stdout"), dir.join("qemu.stderr"));
    let start = Instant::now();
    let mut child = Command::new(QEMU)
        .args(["-M", "mps2-an386", "-nographic", "-monitor", "none"])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .expect("run qemu-system-arm");
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for qemu") {
            break status;
        }
        if start.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "QEMU ran {} for more than {QEMU_TIMEOUT:?}: killed",
                elf.display()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let wall = start.elapsed();
    // QEMU writes the semihosting console to stderr, its own messages too.
    let out =
        std::fs::read_to_string(&out_path).unwrap() + &std::fs::read_to_string(&err_path).unwrap();
    assert!(
        status.success(),
        "QEMU exited with {status} (firmware {}); the end of its output:\n{}",
        elf.display(),
        &out[out.len().saturating_sub(2000)..]
    );
    (out, wall)
}

/// The Rust reference of `step` (`equality.rs`: `sampled_input`, the function the sampled
/// loop flies).
fn reference(s: &Scenario, cert: &Certificate, traj: usize, k: usize, x: &[f64]) -> Vec<f64> {
    crate::equality::reference(s, cert, traj, k, x).expect("reference")
}

fn hex(w: &str) -> u64 {
    u64::from_str_radix(w, 16).unwrap_or_else(|e| panic!("bad hex {w:?}: {e}"))
}

/// What one certificate's firmware printed, checked.
struct Checked {
    steps: usize,
    step_ok: usize,
    worst: f64,
    exact: usize,
    select: [usize; 6],
    /// In-range `step` cases whose output is bit-identical to the x86-64 build of the crate.
    same_as_host: usize,
}

fn check(out: &str, cert: &Certificate, s: &Scenario, host: &Lib, name: &str) -> Checked {
    let plant = s.plant.plant();
    let (nx, nu, ntraj) = (
        plant.state_dim(),
        plant.input_dim(),
        cert.trajectories.len(),
    );
    let begin = out
        .lines()
        .position(|l| l.starts_with("BEGIN"))
        .unwrap_or_else(|| panic!("{name}: no BEGIN in the firmware's output:\n{out}"));
    let lines: Vec<&str> = out.lines().skip(begin).collect();
    let head: Vec<u64> = lines[0].split_whitespace().skip(1).map(hex).collect();
    assert_eq!(head, [nx as u64, nu as u64, ntraj as u64], "{name}: BEGIN");
    assert_eq!(
        lines.iter().filter(|l| l.trim() == "END").count(),
        1,
        "{name}: the firmware's output has no END (it stopped early)"
    );
    let mut c = Checked {
        steps: 0,
        step_ok: 0,
        worst: 0.0,
        exact: 0,
        select: [0; 6],
        same_as_host: 0,
    };
    let mut goals = 0;
    for line in &lines[1..] {
        let mut w = line.split_whitespace();
        let tag = w.next();
        let v: Vec<u64> = w.map(hex).collect();
        match tag {
            Some("G") => {
                let (t, kg) = (v[0] as usize, v[1] as usize);
                assert_eq!(kg, cert.trajectories[t].goal_step, "{name}: goal_step({t})");
                goals += 1;
            }
            Some("S") => {
                let (traj, k) = (v[0] as usize, v[1] as usize);
                let x: Vec<f64> = v[2..2 + nx].iter().map(|b| f64::from_bits(*b)).collect();
                let rc = v[2 + nx] as i32;
                let u: Vec<f64> = v[3 + nx..].iter().map(|b| f64::from_bits(*b)).collect();
                let at = format!("{name}: step({traj}, {k}, {x:?})");
                c.steps += 1;
                let want = if traj >= ntraj {
                    PS_BAD_TRAJ
                } else if k >= cert.trajectories[traj].goal_step {
                    PS_BAD_K
                } else if x.iter().any(|v| !v.is_finite()) {
                    PS_NAN
                } else {
                    let r = reference(s, cert, traj, k, &x);
                    if r.iter().all(|v| v.is_finite()) {
                        assert_eq!((rc, u.len()), (PS_OK, nu), "{at}: reference {r:?}");
                        let rel = relative(&u, &r);
                        assert!(
                            rel <= 1e-12,
                            "{at}: Cortex-M4F {u:?} vs reference {r:?} (relative {rel:e})"
                        );
                        c.worst = c.worst.max(rel);
                        c.exact +=
                            usize::from(u.iter().zip(&r).all(|(a, b)| a.to_bits() == b.to_bits()));
                        c.step_ok += 1;
                        let (hrc, hu) = host.step(traj, k, &x);
                        assert_eq!(hrc, PS_OK, "{at}: the host build");
                        c.same_as_host +=
                            usize::from(u.iter().zip(&hu).all(|(a, b)| a.to_bits() == b.to_bits()));
                        continue;
                    }
                    PS_NAN
                };
                assert_eq!((rc, u.len()), (want, 0), "{at}");
            }
            Some("I") => {
                let x: Vec<f64> = v[..nx].iter().map(|b| f64::from_bits(*b)).collect();
                let rc = v[nx] as i32;
                let t = v.get(nx + 1).map(|t| *t as usize);
                let at = format!("{name}: select({x:?})");
                match Controller::from_certificate(cert, s, &DVector::from_vec(x.clone())) {
                    Ok(ctl) => assert_eq!((rc, t), (PS_OK, Some(ctl.trajectory())), "{at}"),
                    Err(ControllerError::Uncovered(_)) => {
                        assert_eq!((rc, t), (PS_NOT_SERVED, None), "{at}")
                    }
                    Err(ControllerError::NotInInit(_)) => {
                        let code = if x.iter().all(|v| v.is_finite()) {
                            PS_NOT_IN_INIT
                        } else {
                            PS_NAN
                        };
                        assert_eq!((rc, t), (code, None), "{at}");
                    }
                    Err(e) => panic!("{at}: unexpected {e}"),
                }
                c.select[rc as usize] += 1;
            }
            Some("END") => break,
            _ => panic!("{name}: unexpected firmware output line {line:?}"),
        }
    }
    assert_eq!(goals, ntraj, "{name}: goal_step lines");
    c
}

/// Builds and runs the firmware of the certificate `bytes`, checks its output and returns the
/// report line; `holes`: the certificate leaves part of Init unserved.
fn on_the_target(
    name: &str,
    bytes: &[u8],
    cert: &Certificate,
    s: &Scenario,
    holes: bool,
) -> String {
    let krate = export_rust(bytes, s).expect("export");
    let elf = build_firmware(&krate, s);
    // The crate alone, as a user's firmware would get it (the shared helper: `-D warnings`).
    let rlib = build_thumb(&krate, elf.parent().unwrap());
    let rlib = std::fs::metadata(&rlib).expect("the rlib").len();
    let (out, wall) = run_qemu(&elf);
    let host = Lib::export(bytes, s, Lang::Rust);
    let c = check(&out, cert, s, &host, name);
    assert!(c.step_ok >= N_STEP, "{name}: {} step cases OK", c.step_ok);
    // The target computes the very doubles of the x86-64 build of the same crate (the
    // soft-float f64 of compiler-builtins and libm's pure-Rust sin/cos/sqrt are exact
    // functions of their inputs); any difference from the reference is libm's, not the MCU's.
    assert_eq!(
        c.same_as_host, c.step_ok,
        "{name}: the Cortex-M4F and the x86-64 build of the crate differ"
    );
    assert!(
        c.select[PS_OK as usize] > 0
            && c.select[PS_NOT_IN_INIT as usize] > 0
            && c.select[PS_NAN as usize] > 0
            && (!holes || c.select[PS_NOT_SERVED as usize] > 0),
        "{name}: select codes {:?}",
        c.select
    );
    let size = sizes(&elf).map_or("size unavailable".into(), |(t, r)| {
        format!(".text {t} B, .rodata {r} B")
    });
    format!(
        "{name} (Cortex-M4F, QEMU mps2-an386): {} step cases ({} in range), worst relative \
         difference {:e}, {} of {} bit-identical to the reference ({} to the x86-64 build of the \
         crate); select OK {}, NOT_SERVED {}, NAN {}, NOT_IN_INIT {}; firmware {size} (crate \
         rlib {rlib} B); QEMU wall time {:.2} s",
        c.steps,
        c.step_ok,
        c.worst,
        c.exact,
        c.step_ok,
        c.same_as_host,
        c.select[0],
        c.select[1],
        c.select[2],
        c.select[3],
        wall.as_secs_f64()
    )
}

fn qemu_installed() -> bool {
    Command::new(QEMU)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn bare_metal_step_and_select_on_a_cortex_m4f_equal_the_reference() {
    let mut missing = Vec::new();
    if !thumb_installed() {
        missing.push(format!("the {THUMB} target (rustup target add {THUMB})"));
    }
    if !qemu_installed() {
        missing.push(format!(
            "{QEMU} (apt-get install --no-install-recommends qemu-system-arm)"
        ));
    }
    if !missing.is_empty() {
        println!(
            "SKIPPED: the bare-metal Cortex-M4F test needs {}; scripts/install-embedded-test.sh installs both",
            missing.join(" and ")
        );
        // Past libtest's capture (it takes only `print!`/`eprint!`), so a skip shows in CI.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED: the bare-metal Cortex-M4F test needs {}",
            missing.join(" and ")
        );
        return;
    }
    let mut report = Vec::new();
    for path in sampled_certificates() {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let (bytes, cert, s) = load(&path);
        report.push(on_the_target(&name, &bytes, &cert, &s, false));
        // Cut to its first two trajectories the certificate covers Init only in part, so the
        // target's `select` must say NOT_SERVED exactly where the Rust controller does.
        let mut json: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        let trajs = json["trajectories"].as_array_mut().unwrap();
        if trajs.len() >= 3 {
            trajs.truncate(2);
            let bytes = serde_json::to_vec(&json).unwrap();
            let cert = playsafe_export::parse_certificate(&bytes).unwrap();
            let name = format!("{name} cut to 2 trajectories");
            report.push(on_the_target(&name, &bytes, &cert, &s, true));
        }
    }
    for line in &report {
        println!("{line}");
    }
}
