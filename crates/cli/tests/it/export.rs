//! `playsafe export` end to end (issue 22): the C library and the Rust crate written, the
//! refusals with exit 2.

use crate::common::{playsafe, repo};

#[test]
fn export_writes_the_c_library_and_refuses_what_it_cannot_export() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("controller");
    let out_s = out.to_str().unwrap();
    let sampled = repo().join("certificates/point-mass.sampled.cert.json");
    let sampled = sampled.to_str().unwrap();
    let o = playsafe(&["export", "--cert", sampled, "--lang", "c", "--out", out_s]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let h = std::fs::read_to_string(out.join("playsafe_controller.h")).unwrap();
    let c = std::fs::read_to_string(out.join("playsafe_controller.c")).unwrap();
    assert!(h.contains("int ps_step(") && c.contains("int ps_select("));
    // Again without --force: refused, naming the file, nothing changed.
    let o = playsafe(&["export", "--cert", sampled, "--lang", "c", "--out", out_s]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("playsafe_controller.h"));
    let o = playsafe(&[
        "export", "--cert", sampled, "--lang", "c", "--out", out_s, "--force",
    ]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        std::fs::read_to_string(out.join("playsafe_controller.c")).unwrap(),
        c
    );
    // The Rust crate: its three files, and the same refusal of existing files.
    let krate = tmp.path().join("crate");
    let krate_s = krate.to_str().unwrap();
    let rust = [
        "export", "--cert", sampled, "--lang", "rust", "--out", krate_s,
    ];
    let o = playsafe(&rust);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lib = std::fs::read_to_string(krate.join("src/lib.rs")).unwrap();
    assert!(lib.contains("#![no_std]") && lib.contains("pub fn step("));
    assert!(std::fs::read_to_string(krate.join("Cargo.toml"))
        .unwrap()
        .contains("name = \"playsafe-controller\""));
    assert!(krate.join("src/tables.rs").exists());
    let o = playsafe(&rust);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("Cargo.toml"));
    assert_eq!(
        std::fs::read_to_string(krate.join("src/lib.rs")).unwrap(),
        lib
    );
    // A continuous-time certificate (in either language), a missing file: exit 2 with the
    // reason.
    let other = tmp.path().join("other");
    let other = other.to_str().unwrap();
    let continuous = repo().join("certificates/point-mass.cert.json");
    for (args, needle) in [
        (
            vec![
                "export",
                "--cert",
                continuous.to_str().unwrap(),
                "--lang",
                "c",
                "--out",
                other,
            ],
            "continuous-time law",
        ),
        (
            vec![
                "export",
                "--cert",
                continuous.to_str().unwrap(),
                "--lang",
                "rust",
                "--out",
                other,
            ],
            "continuous-time law",
        ),
        (
            vec![
                "export",
                "--cert",
                "no-such.cert.json",
                "--lang",
                "c",
                "--out",
                other,
            ],
            "no-such.cert.json",
        ),
    ] {
        let o = playsafe(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(needle),
            "{args:?}"
        );
        assert!(!tmp.path().join("other").exists(), "{args:?} wrote output");
    }
}
