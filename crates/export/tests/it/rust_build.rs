//! Building the generated `no_std` crate in the tests: for the host, behind a small C-ABI shim
//! (`ps_select`, `ps_step`, `ps_goal_step` with the C library's return codes) compiled as a
//! `cdylib`, so the very loader and tests of the C library check the Rust crate the same way;
//! and for the bare-metal target `thumbv7em-none-eabihf` when its standard library is
//! installed (`rustup target add thumbv7em-none-eabihf`; `scripts/install-deps.sh` does).
//!
//! Builds run `cargo --offline` (the crate's one dependency, `libm`, is a dev-dependency of
//! `playsafe-export`, so it is in the local registry) in content-addressed folders under
//! `CARGO_TARGET_TMPDIR`, one at a time, so repeated runs are incremental and parallel tests
//! never share a half-written folder.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

use playsafe_certify::format::sha256_hex;
use playsafe_export::RustCrate;

/// The bare-metal target the crate is built for.
pub const THUMB: &str = "thumbv7em-none-eabihf";

/// One nested cargo build at a time (the tests of this binary run in parallel threads).
static BUILD: Mutex<()> = Mutex::new(());

/// Holds the one-build-at-a-time lock while the guard lives.
pub fn build_lock() -> std::sync::MutexGuard<'static, ()> {
    BUILD.lock().unwrap_or_else(|e| e.into_inner())
}

const SHIM: &str = r#"//! A C-ABI shim over the generated crate, for the tests only.
#![allow(clippy::missing_safety_doc)]
use core::ffi::c_int;
use playsafe_controller as ps;

#[no_mangle]
pub unsafe extern "C" fn ps_select(x0: *const f64, traj: *mut usize) -> c_int {
    if x0.is_null() || traj.is_null() {
        return 6;
    }
    match ps::select(&*(x0 as *const [f64; ps::NX])) {
        Ok(t) => {
            *traj = t;
            0
        }
        Err(e) => e.code(),
    }
}

#[no_mangle]
pub unsafe extern "C" fn ps_step(traj: usize, k: usize, x: *const f64, u: *mut f64) -> c_int {
    if x.is_null() || u.is_null() {
        return 6;
    }
    match ps::step(traj, k, &*(x as *const [f64; ps::NX])) {
        Ok(v) => {
            core::ptr::copy_nonoverlapping(v.as_ptr(), u, ps::NU);
            0
        }
        Err(e) => e.code(),
    }
}

#[no_mangle]
pub extern "C" fn ps_goal_step(traj: usize) -> usize {
    ps::goal_step(traj).unwrap_or(0)
}
"#;

/// Writes `contents` to `path` unless it already holds exactly that (an unchanged mtime keeps
/// cargo's build incremental).
fn put(path: &Path, contents: &str) {
    if std::fs::read_to_string(path).is_ok_and(|old| old == contents) {
        return;
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, contents).unwrap();
}

/// The folder of the crate's content, with the crate in `controller/` and the shim in
/// `shim/`; the second value is the shim's library name.
fn lay_out(krate: &RustCrate) -> (PathBuf, String) {
    let all: String = krate.files().iter().map(|(_, c)| *c).collect();
    let id = sha256_hex(all.as_bytes())[..16].to_string();
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("export-rust")
        .join(&id);
    for (rel, contents) in krate.files() {
        put(&base.join("controller").join(rel), contents);
    }
    let name = format!("ps_shim_{id}");
    put(
        &base.join("shim/Cargo.toml"),
        &format!(
            "[package]\nname = \"{name}\"\nversion = \"0.0.0\"\nedition = \"2021\"\npublish = false\n\n\
             [lib]\npath = \"lib.rs\"\ncrate-type = [\"cdylib\"]\n\n\
             [dependencies]\nplaysafe-controller = {{ path = \"../controller\" }}\n\n[workspace]\n"
        ),
    );
    put(&base.join("shim/lib.rs"), SHIM);
    (base, name)
}

/// Runs the cargo that runs these tests with `args` in `dir`; fails the test with cargo's
/// output on an error or on any warning of the generated crate (built with `-D warnings`).
pub fn cargo(dir: &Path, args: &[&str], target_dir: &Path) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(args)
        .arg("--offline")
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", target_dir)
        .env("RUSTFLAGS", "-D warnings")
        .env("RUSTDOCFLAGS", "-D warnings")
        .env_remove("CARGO_BUILD_TARGET")
        .output()
        .expect("run cargo");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success(),
        "cargo {args:?} in {} failed:\n{stderr}",
        dir.display()
    );
    assert!(
        !stderr.contains("warning"),
        "cargo {args:?} in {} warned:\n{stderr}",
        dir.display()
    );
    stderr
}

/// Builds `krate` behind the C-ABI shim (release profile) and copies the shared library into
/// `dest`; returns its path.
pub fn build_host(krate: &RustCrate, dest: &Path) -> PathBuf {
    let _one = build_lock();
    let (base, name) = lay_out(krate);
    let target = base.parent().unwrap().join("target");
    cargo(
        &base.join("shim"),
        &["build", "--release", "--quiet"],
        &target,
    );
    let built = target
        .join("release")
        .join(format!("lib{name}.{}", std::env::consts::DLL_EXTENSION));
    let so = dest.join(built.file_name().unwrap());
    std::fs::copy(&built, &so).expect("copy the shim library");
    so
}

/// Builds a library crate with `lib_rs` as its `src/lib.rs` that depends on `krate` (as
/// `playsafe-controller`, by path), for the host and, with `target`, for that target;
/// fails the test on an error or a warning.
pub fn build_dependent(krate: &RustCrate, lib_rs: &str, target: Option<&str>) {
    let _one = build_lock();
    let (base, _) = lay_out(krate);
    let dependent = base.join("dependent");
    put(
        &dependent.join("Cargo.toml"),
        "[package]\nname = \"ps-dependent\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\
         publish = false\n\n[dependencies]\nplaysafe-controller = { path = \"../controller\" }\n\n\
         [workspace]\n",
    );
    put(&dependent.join("src/lib.rs"), lib_rs);
    let target_dir = base.parent().unwrap().join("target");
    let mut args = vec!["build", "--quiet"];
    if let Some(t) = target {
        args.extend(["--target", t]);
    }
    cargo(&dependent, &args, &target_dir);
}

/// Documents `krate` (broken intra-doc links are errors) and compiles its documentation's
/// example (`cargo test --doc`).
pub fn check_docs(krate: &RustCrate) {
    let _one = build_lock();
    let (base, _) = lay_out(krate);
    let target_dir = base.parent().unwrap().join("target");
    let dir = base.join("controller");
    cargo(&dir, &["doc", "--no-deps", "--quiet"], &target_dir);
    cargo(&dir, &["test", "--doc", "--quiet"], &target_dir);
}

/// Whether the standard library of [`THUMB`] is installed for the toolchain in use.
pub fn thumb_installed() -> bool {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    Command::new(rustc)
        .args(["--print", "target-libdir", "--target", THUMB])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()))
        .is_some_and(|d| has_core(&d))
}

fn has_core(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|mut it| {
        it.any(|e| e.is_ok_and(|e| e.file_name().to_string_lossy().starts_with("libcore-")))
    })
}

/// Builds `krate` alone for [`THUMB`] (release) and copies its `.rlib` into `dest`; returns
/// the copy's path.
pub fn build_thumb(krate: &RustCrate, dest: &Path) -> PathBuf {
    let _one = build_lock();
    let (base, _) = lay_out(krate);
    let target = base.parent().unwrap().join("target");
    cargo(
        &base.join("controller"),
        &["build", "--release", "--quiet", "--target", THUMB],
        &target,
    );
    let rlib = dest.join("libplaysafe_controller.rlib");
    std::fs::copy(
        target
            .join(THUMB)
            .join("release/libplaysafe_controller.rlib"),
        &rlib,
    )
    .expect("copy the rlib");
    rlib
}
