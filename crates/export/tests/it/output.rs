//! What the export writes and what it refuses: deterministic bytes, the header's documentation
//! (SHA-256 of the certificate file, version, loop constants), continuous-time certificates and
//! plants without sampled certificates refused (in both languages), the README's loops built.

use playsafe_certify::format::sha256_hex;
use playsafe_export::{export_c, export_rust, ExportError};

use crate::common::*;

#[test]
fn the_same_certificate_gives_the_same_bytes_and_a_documented_header() {
    for path in sampled_certificates() {
        let (bytes, cert, s) = load(&path);
        let a = export_c(&bytes, &s).expect("export");
        let b = export_c(&bytes, &s).expect("export");
        assert_eq!(a, b, "{}", path.display());
        let sampled = cert.sampled.as_ref().unwrap();
        let h = &a.header;
        for needle in [
            format!("#define PS_CERT_SHA256 \"{}\"", sha256_hex(&bytes)),
            format!(
                "#define PS_PLAYSAFE_VERSION \"{}\"",
                env!("CARGO_PKG_VERSION")
            ),
            format!("#define PS_SCENARIO \"{}\"", s.name),
            format!("#define PS_PERIOD {:?}", sampled.period),
            format!("#define PS_DISTURBANCE {:?}", sampled.disturbance),
            format!("#define PS_STATE_ERROR {:?}", sampled.state_error),
            format!("#define PS_NTRAJ {}", cert.trajectories.len()),
            "zero-order".to_string(),
            "USAGE.".to_string(),
            "INIT.".to_string(),
        ] {
            assert!(
                h.contains(&needle),
                "{}: header lacks {needle}",
                path.display()
            );
        }
        // Only the allowed headers, and nothing mutable at file scope.
        for text in [&a.header, &a.source] {
            for line in text.lines().filter(|l| l.starts_with("#include")) {
                assert!(
                    [
                        "#include <stddef.h>",
                        "#include <stdint.h>",
                        "#include <math.h>",
                        "#include \"playsafe_controller.h\""
                    ]
                    .contains(&line),
                    "{line}"
                );
            }
            for line in text.lines().filter(|l| l.starts_with("static ")) {
                assert!(line.starts_with("static const "), "{line}");
            }
            assert!(!text.contains("malloc"));
        }
    }
}

#[test]
fn continuous_time_certificates_are_refused() {
    let dir = root().join("certificates");
    for name in ["point-mass", "rigid-object", "quadrotor-2d", "car-sbend"] {
        let path = dir.join(format!("{name}.cert.json"));
        let (bytes, _, s) = load(&path);
        let e = export_c(&bytes, &s).expect_err("continuous-time certificate exported");
        assert!(matches!(e, ExportError::ContinuousTime), "{name}: {e}");
        assert!(e.to_string().contains("--disturbance/--state-error"), "{e}");
        assert!(matches!(
            export_rust(&bytes, &s),
            Err(ExportError::ContinuousTime)
        ));
    }
}

#[test]
fn other_plants_are_refused_by_kind() {
    // A quadrotor or car certificate made to look sampled is refused for its plant.
    let sampled: serde_json::Value = serde_json::from_slice(
        &std::fs::read(root().join("certificates/point-mass.sampled.cert.json")).unwrap(),
    )
    .unwrap();
    for (name, kind) in [("quadrotor-2d", "quadrotor-2d"), ("car-sbend", "car")] {
        let path = root().join(format!("certificates/{name}.cert.json"));
        let (bytes, _, s) = load(&path);
        let mut json: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        json["sampled"] = sampled["sampled"].clone();
        let bytes = serde_json::to_vec(&json).unwrap();
        match export_c(&bytes, &s) {
            Err(ExportError::UnsupportedPlant { kind: k }) => assert_eq!(k, kind),
            other => panic!("{name}: {other:?}"),
        }
        match export_rust(&bytes, &s) {
            Err(ExportError::UnsupportedPlant { kind: k }) => assert_eq!(k, kind),
            other => panic!("{name}: {other:?}"),
        }
    }
}

#[test]
fn a_certificate_for_another_scenario_is_refused() {
    let (bytes, _, _) = load(&root().join("certificates/point-mass.sampled.cert.json"));
    let (_, _, corridors) = load(&root().join("certificates/corridors.sampled.cert.json"));
    assert!(matches!(
        export_c(&bytes, &corridors),
        Err(ExportError::WrongScenario { .. })
    ));
    assert!(matches!(
        export_rust(&bytes, &corridors),
        Err(ExportError::WrongScenario { .. })
    ));
}

#[test]
fn the_readme_control_loop_compiles_against_the_generated_header() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let section = readme
        .split("### Running the controller on your robot")
        .nth(1)
        .expect("README section");
    let example = section
        .split("```c\n")
        .nth(1)
        .and_then(|rest| rest.split("```").next())
        .expect("the C example");
    let path = root().join("certificates/rigid-object.sampled.cert.json");
    let (bytes, _, s) = load(&path);
    let lib = export_c(&bytes, &s).expect("export");
    let dir = tempfile::tempdir().unwrap();
    playsafe_export::write_c(&lib, dir.path(), playsafe_output::Replace::Never).unwrap();
    std::fs::write(dir.path().join("example.c"), example).unwrap();
    let mut args = CFLAGS.to_vec();
    args.extend(["-c", "-o", "example.o", "example.c"]);
    cc(&args, dir.path());
}

#[test]
fn the_readme_rust_loop_builds_against_the_generated_crate() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let section = readme
        .split("### Running the controller on your robot")
        .nth(1)
        .expect("README section");
    let example = section
        .split("```rust\n")
        .nth(1)
        .and_then(|rest| rest.split("```").next())
        .expect("the Rust example");
    let path = root().join("certificates/rigid-object.sampled.cert.json");
    let (bytes, _, s) = load(&path);
    let krate = playsafe_export::export_rust(&bytes, &s).expect("export");
    // As a no_std library, for the host and (when installed) for the bare-metal target.
    let lib = format!("#![no_std]\n#![deny(warnings)]\n{example}");
    crate::rust_build::build_dependent(&krate, &lib, None);
    if crate::rust_build::thumb_installed() {
        crate::rust_build::build_dependent(&krate, &lib, Some(crate::rust_build::THUMB));
    }
}

#[test]
fn a_sampled_certificate_of_a_four_dimensional_init_is_refused_with_the_reason() {
    let path = root().join("certificates/point-mass-velocity.sampled.cert.json");
    let (bytes, _, s) = load(&path);
    for e in [
        export_c(&bytes, &s).unwrap_err(),
        export_rust(&bytes, &s).unwrap_err(),
    ] {
        assert!(e.to_string().contains("Init varies 4 coordinates"), "{e}");
    }
}
