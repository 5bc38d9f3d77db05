//! Shared by the export tests: the shipped sampled certificates, and the generated controller
//! built into a shared library loaded through `dlopen`: the C compiled with `cc`, the Rust
//! crate behind a C-ABI shim (`rust_build.rs`). Every test of the C API runs on both.

use std::ffi::{c_int, CString};
use std::path::{Path, PathBuf};
use std::process::Command;

use playsafe_certify::Certificate;
use playsafe_export::{export_c, export_rust, parse_certificate, write_c, CLibrary, RustCrate};
use playsafe_output::Replace;
use playsafe_plants::Scenario;

/// The flags the issue requires (no `-ffast-math`).
pub const CFLAGS: &[&str] = &[
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-O2",
    "-fPIC",
];

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every shipped sampled-data certificate of a 2-D Init (`certificates/*.sampled.cert.json`;
/// the export serves 2-D Inits, and refuses the others: `output.rs`), sorted.
pub fn sampled_certificates() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("certificates"))
        .expect("certificates/")
        .map(|e| e.expect("entry").path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with(".sampled.cert.json"))
        })
        .filter(|p| {
            let json: serde_json::Value =
                serde_json::from_slice(&std::fs::read(p).expect("certificate")).expect("json");
            json["scenario"]["init"]["vary"].as_array().map(Vec::len) == Some(2)
        })
        .collect();
    v.sort();
    let names: Vec<String> = v
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for want in [
        "point-mass",
        "rigid-object",
        "rigid-object-maze",
        "corridors",
    ] {
        assert!(
            names.contains(&format!("{want}.sampled.cert.json")),
            "shipped certificate {want}.sampled.cert.json missing: {names:?}"
        );
    }
    v
}

/// The language of a generated controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lang {
    /// `export_c`, compiled with `cc` and [`CFLAGS`].
    C,
    /// `export_rust`, the `no_std` crate, built by cargo behind the test shim.
    Rust,
}

/// Both languages, in the order the tests run them.
pub const LANGS: [Lang; 2] = [Lang::C, Lang::Rust];

/// Every shipped sampled certificate in every language.
pub fn cases() -> Vec<(PathBuf, Lang)> {
    sampled_certificates()
        .into_iter()
        .flat_map(|p| LANGS.map(|l| (p.clone(), l)))
        .collect()
}

/// A certificate's bytes, the certificate and its scenario.
pub fn load(path: &Path) -> (Vec<u8>, Certificate, Scenario) {
    let bytes = std::fs::read(path).expect("certificate");
    let cert = parse_certificate(&bytes).expect("parse");
    let s = Scenario::resolve(&cert.scenario.name, &root().join("datasets")).expect("scenario");
    (bytes, cert, s)
}

type Select = unsafe extern "C" fn(*const f64, *mut usize) -> c_int;
type Step = unsafe extern "C" fn(usize, usize, *const f64, *mut f64) -> c_int;
type Goal = unsafe extern "C" fn(usize) -> usize;

/// The compiled controller, loaded.
pub struct Lib {
    handle: *mut libc::c_void,
    select: Select,
    step: Step,
    goal: Goal,
    /// The folder holding the library (and the C sources; removed on drop).
    pub dir: tempfile::TempDir,
    /// The number of trajectories, the state and input dimensions.
    pub nx: usize,
    /// Plant input dimension.
    pub nu: usize,
}

/// Runs `cc` with `args`; a missing compiler fails the test with a clear message.
pub fn cc(args: &[&str], cwd: &Path) {
    let out = Command::new("cc")
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run the C compiler `cc` ({e}): the export tests compile the generated C and need a C99 compiler on PATH")
        });
    assert!(
        out.status.success(),
        "cc {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "cc {args:?} printed diagnostics:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

impl Lib {
    /// Writes `lib` to a temporary folder, compiles it with [`CFLAGS`] `-shared` and loads it.
    pub fn build(lib: &CLibrary, nx: usize, nu: usize) -> Lib {
        let dir = tempfile::tempdir().expect("tempdir");
        write_c(lib, dir.path(), Replace::Never).expect("write");
        let mut args = CFLAGS.to_vec();
        args.extend(["-shared", "-o", "libps.so", "playsafe_controller.c", "-lm"]);
        cc(&args, dir.path());
        let so = dir.path().join("libps.so");
        Lib::load(dir, &so, nx, nu)
    }

    /// Builds `krate` behind the test shim and loads it.
    pub fn build_rust(krate: &RustCrate, nx: usize, nu: usize) -> Lib {
        let dir = tempfile::tempdir().expect("tempdir");
        let so = crate::rust_build::build_host(krate, dir.path());
        Lib::load(dir, &so, nx, nu)
    }

    /// Builds the controller of certificate bytes `bytes` for `s` in `lang` and loads it.
    pub fn export(bytes: &[u8], s: &Scenario, lang: Lang) -> Lib {
        let plant = s.plant.plant();
        let (nx, nu) = (plant.state_dim(), plant.input_dim());
        match lang {
            Lang::C => Lib::build(&export_c(bytes, s).expect("export"), nx, nu),
            Lang::Rust => Lib::build_rust(&export_rust(bytes, s).expect("export"), nx, nu),
        }
    }

    fn load(dir: tempfile::TempDir, so: &Path, nx: usize, nu: usize) -> Lib {
        let so = CString::new(so.to_str().unwrap()).unwrap();
        // SAFETY: dlopen/dlsym on a library we just built; the symbols' types are those the
        // generated header declares.
        unsafe {
            let handle = libc::dlopen(so.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL);
            assert!(!handle.is_null(), "dlopen failed");
            let sym = |name: &str| {
                let n = CString::new(name).unwrap();
                let p = libc::dlsym(handle, n.as_ptr());
                assert!(!p.is_null(), "dlsym {name}");
                p
            };
            Lib {
                select: std::mem::transmute::<*mut libc::c_void, Select>(sym("ps_select")),
                step: std::mem::transmute::<*mut libc::c_void, Step>(sym("ps_step")),
                goal: std::mem::transmute::<*mut libc::c_void, Goal>(sym("ps_goal_step")),
                handle,
                dir,
                nx,
                nu,
            }
        }
    }

    /// Generates and builds the controller of the certificate at `path` in `lang`.
    pub fn of(path: &Path, lang: Lang) -> (Lib, Certificate, Scenario) {
        let (bytes, cert, s) = load(path);
        (Lib::export(&bytes, &s, lang), cert, s)
    }

    /// `ps_select(x0)`: the return code and the trajectory.
    pub fn select(&self, x0: &[f64]) -> (c_int, Option<usize>) {
        assert_eq!(x0.len(), self.nx);
        let mut t = usize::MAX;
        // SAFETY: x0 has PS_NX entries.
        let rc = unsafe { (self.select)(x0.as_ptr(), &mut t) };
        (rc, (t != usize::MAX).then_some(t))
    }

    /// `ps_step(traj, k, x)`: the return code and `u_out` (pre-filled with a sentinel, to see
    /// that errors leave it untouched).
    pub fn step(&self, traj: usize, k: usize, x: &[f64]) -> (c_int, Vec<f64>) {
        assert_eq!(x.len(), self.nx);
        let mut u = vec![SENTINEL; self.nu];
        // SAFETY: x has PS_NX entries, u PS_NU.
        let rc = unsafe { (self.step)(traj, k, x.as_ptr(), u.as_mut_ptr()) };
        (rc, u)
    }

    /// `ps_step(traj, k, x)` into `u` (no allocation: for timing).
    pub fn step_into(&self, traj: usize, k: usize, x: &[f64], u: &mut [f64]) -> c_int {
        assert!(x.len() == self.nx && u.len() == self.nu);
        // SAFETY: x has PS_NX entries, u PS_NU.
        unsafe { (self.step)(traj, k, x.as_ptr(), u.as_mut_ptr()) }
    }

    /// `ps_step` with null pointers.
    pub fn step_null(&self) -> (c_int, c_int) {
        let x = vec![0.0; self.nx];
        let mut u = vec![0.0; self.nu];
        // SAFETY: the function checks for NULL before reading.
        unsafe {
            (
                (self.step)(0, 0, std::ptr::null(), u.as_mut_ptr()),
                (self.step)(0, 0, x.as_ptr(), std::ptr::null_mut()),
            )
        }
    }

    /// `ps_select` with a null `traj`.
    pub fn select_null(&self) -> c_int {
        let x = vec![0.0; self.nx];
        // SAFETY: the function checks for NULL before writing.
        unsafe { (self.select)(x.as_ptr(), std::ptr::null_mut()) }
    }

    /// `ps_goal_step(traj)`.
    pub fn goal_step(&self, traj: usize) -> usize {
        // SAFETY: no pointers.
        unsafe { (self.goal)(traj) }
    }
}

impl Drop for Lib {
    fn drop(&mut self) {
        // SAFETY: the handle came from dlopen and no function pointer outlives self.
        unsafe {
            libc::dlclose(self.handle);
        }
    }
}

/// What `u_out` is filled with before a call.
pub const SENTINEL: f64 = 12345.678;

/// The documented return codes.
pub const PS_OK: c_int = 0;
/// See the header.
pub const PS_NOT_SERVED: c_int = 1;
/// See the header.
pub const PS_NAN: c_int = 2;
/// See the header.
pub const PS_NOT_IN_INIT: c_int = 3;
/// See the header.
pub const PS_BAD_TRAJ: c_int = 4;
/// See the header.
pub const PS_BAD_K: c_int = 5;
/// See the header.
pub const PS_NULL: c_int = 6;
