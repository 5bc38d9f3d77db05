//! Runs the `playsafe` binary from the tests.

/// The repository root (the folder holding `datasets/` and `certificates/`).
#[allow(dead_code)]
pub fn repo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// Runs the `playsafe` binary in the repository root (with no `PLAYSAFE_DATASETS`).
#[allow(dead_code)]
pub fn playsafe(args: &[&str]) -> std::process::Output {
    playsafe_in(&repo(), args)
}

/// Runs the `playsafe` binary in `dir` (with no `PLAYSAFE_DATASETS`).
#[allow(dead_code)]
pub fn playsafe_in(dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_playsafe"))
        .args(args)
        .current_dir(dir)
        .env_remove("PLAYSAFE_DATASETS")
        .output()
        .expect("run playsafe")
}
