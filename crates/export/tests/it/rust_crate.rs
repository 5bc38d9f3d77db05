//! The generated `no_std` crate itself: deterministic, documented, the C library's tables, and
//! built for the bare-metal target `thumbv7em-none-eabihf` with nothing but soft-float helpers,
//! `libm` and one formatter call left for the linker — no panic, no allocation.

use std::process::Command;

use playsafe_certify::format::sha256_hex;
use playsafe_export::{export_c, export_rust};

use crate::common::*;
use crate::rust_build::{build_thumb, check_docs, thumb_installed, THUMB};

#[test]
fn the_rust_crate_is_deterministic_documented_and_holds_the_c_tables() {
    for path in sampled_certificates() {
        let (bytes, cert, s) = load(&path);
        let a = export_rust(&bytes, &s).expect("export");
        assert_eq!(a, export_rust(&bytes, &s).expect("export"));
        let c = export_c(&bytes, &s).expect("export");
        assert_eq!(a.table_bytes, c.table_bytes, "{}", path.display());
        let sampled = cert.sampled.as_ref().unwrap();
        for needle in [
            format!("pub const CERT_SHA256: &str = \"{}\";", sha256_hex(&bytes)),
            format!(
                "pub const PLAYSAFE_VERSION: &str = \"{}\";",
                env!("CARGO_PKG_VERSION")
            ),
            format!("pub const SCENARIO: &str = \"{}\";", s.name),
            format!("pub const PERIOD: f64 = {:?};", sampled.period),
            format!("pub const DISTURBANCE: f64 = {:?};", sampled.disturbance),
            format!("pub const STATE_ERROR: f64 = {:?};", sampled.state_error),
            format!("pub const NTRAJ: usize = {};", cert.trajectories.len()),
            "#![no_std]".to_string(),
            "#![forbid(unsafe_code)]".to_string(),
            "zero-order hold".to_string(),
            "# Init".to_string(),
            "# Usage".to_string(),
        ] {
            assert!(
                a.lib_rs.contains(&needle),
                "{}: lib.rs lacks {needle}",
                path.display()
            );
        }
        for text in [&a.lib_rs, &a.tables_rs] {
            for banned in [
                "unsafe ",
                "extern crate",
                "alloc::",
                "std::",
                "static mut",
                "Cell",
            ] {
                assert!(!text.contains(banned), "{}: {banned}", path.display());
            }
        }
        // The only dependency is libm.
        let deps = a
            .cargo_toml
            .split("[dependencies]")
            .nth(1)
            .and_then(|d| d.split("\n[").next())
            .expect("[dependencies]");
        let names: Vec<&str> = deps
            .lines()
            .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
            .collect();
        assert_eq!(names, ["libm = \"0.2\""], "{}", path.display());
        // Every number of the C tables appears, in the same order, in the Rust tables.
        let numbers = |text: &str, from: &str| -> Vec<String> {
            let body = &text[text.find(from).expect(from)..];
            body.lines()
                .filter(|l| l.trim_start().starts_with(['{', '[']))
                .map(|l| {
                    l.split('/')
                        .next()
                        .unwrap()
                        .replace(['{', '}', '[', ']', ' '], "")
                })
                .filter(|l| !l.is_empty())
                .collect()
        };
        assert_eq!(
            numbers(&c.source, "ps_gain["),
            numbers(&a.tables_rs, "pub static GAIN"),
            "{}",
            path.display()
        );
    }
}

#[test]
fn the_rust_crates_documentation_builds_and_its_example_compiles() {
    // One certificate of each plant kind (point mass: a disk Init; rigid object: a box).
    for name in ["corridors", "rigid-object"] {
        let path = root().join(format!("certificates/{name}.sampled.cert.json"));
        let (bytes, _, s) = load(&path);
        check_docs(&export_rust(&bytes, &s).expect("export"));
    }
}

/// The symbols an object in `rlib` leaves undefined (`nm -u`).
fn undefined(rlib: &std::path::Path) -> Vec<String> {
    let out = Command::new("nm")
        .arg("-u")
        .arg(rlib)
        .output()
        .expect("nm (binutils) is needed to inspect the bare-metal build");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.trim().strip_prefix("U "))
        .map(str::to_string)
        .collect()
}

/// `.text*` and `.rodata*` bytes of the objects in `rlib` (`size -A`).
fn sections(rlib: &std::path::Path) -> (u64, u64) {
    let out = Command::new("size")
        .arg("-A")
        .arg(rlib)
        .output()
        .expect("size (binutils)");
    let text = String::from_utf8_lossy(&out.stdout);
    let sum = |prefix: &str| -> u64 {
        text.lines()
            .filter(|l| l.starts_with(prefix))
            .filter_map(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            .sum()
    };
    (sum(".text"), sum(".rodata"))
}

#[test]
fn the_rust_crate_builds_for_bare_metal_without_panic_or_allocation() {
    if !thumb_installed() {
        println!(
            "SKIPPED: the standard library of {THUMB} is not installed; \
             `rustup target add {THUMB}` (scripts/install-embedded-test.sh) installs it"
        );
        return;
    }
    for path in sampled_certificates() {
        let (bytes, _, s) = load(&path);
        let krate = export_rust(&bytes, &s).expect("export");
        let dir = tempfile::tempdir().unwrap();
        let rlib = build_thumb(&krate, dir.path());
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let u = undefined(&rlib);
        assert!(!u.is_empty(), "{name}: nm found no symbols in {rlib:?}");
        for sym in &u {
            let allowed = sym.starts_with("__aeabi_")
                || sym.contains("libm")
                || sym.contains("Formatter9write_str");
            assert!(
                allowed,
                "{name}: the {THUMB} build needs `{sym}` (allowed: soft-float helpers, libm, \
                 Formatter::write_str); all undefined: {u:?}"
            );
        }
        let (text, rodata) = sections(&rlib);
        assert!(
            rodata as usize >= krate.table_bytes,
            "{name}: .rodata {rodata} < tables {}",
            krate.table_bytes
        );
        println!(
            "{name}: {THUMB} release build: .text {text} bytes, .rodata {rodata} bytes \
             (tables {}); undefined: {}",
            krate.table_bytes,
            u.join(", ")
        );
    }
}
