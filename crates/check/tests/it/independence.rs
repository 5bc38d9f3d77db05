//! `playsafe-check` depends on no other playsafe crate (DESIGN.md §4).
use std::process::Command;

#[test]
fn depends_on_no_playsafe_crate() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(&root)
        .output()
        .expect("cargo metadata");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let pkg = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "playsafe-check")
        .expect("playsafe-check in the workspace");
    let deps: Vec<&str> = pkg["dependencies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["name"].as_str().unwrap())
        .collect();
    assert!(!deps.is_empty());
    for d in deps {
        assert!(!d.starts_with("playsafe"), "playsafe-check depends on {d}");
    }
}
