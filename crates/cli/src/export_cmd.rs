//! `playsafe export`: the certified sampled-data controller as code for the robot (issue 22,
//! DESIGN.md §4.2; crate `playsafe-export`).

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use playsafe_certify::MAX_CERTIFICATE_BYTES;
use playsafe_export::{export_c, export_rust, parse_certificate, write_c, write_rust};
use playsafe_output::Replace;
use playsafe_plants::Scenario;

use crate::Failure;

/// The language of the generated controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Lang {
    /// A C99 library: `playsafe_controller.h`, `playsafe_controller.c`.
    C,
    /// A `no_std` Rust crate (no alloc): `Cargo.toml`, `src/lib.rs`, `src/tables.rs`.
    Rust,
}

/// Arguments of `playsafe export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The sampled-data certificate (`playsafe certify --disturbance/--state-error`).
    #[arg(long)]
    cert: PathBuf,
    /// The language of the generated controller.
    #[arg(long, value_enum)]
    lang: Lang,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Overwrite the generated files if they exist.
    #[arg(long)]
    force: bool,
}

/// Runs `playsafe export`.
pub fn run(args: ExportArgs, datasets: &Path) -> Result<(), Failure> {
    let path = &args.cert;
    let bytes = playsafe_output::read_capped(path, MAX_CERTIFICATE_BYTES, "a certificate")
        .map_err(|e| Failure::Input(anyhow!("{}: {e}", path.display())))?;
    let cert = parse_certificate(&bytes)
        .map_err(|e| Failure::Input(anyhow!("{}: {e}", path.display())))?;
    let s = Scenario::resolve(&cert.scenario.name, datasets)?;
    let at = |e: playsafe_export::ExportError| Failure::Input(anyhow!("{}: {e}", path.display()));
    let replace = Replace::when(args.force);
    let (written, table_bytes) = match args.lang {
        Lang::C => {
            let lib = export_c(&bytes, &s).map_err(at)?;
            let w = write_c(&lib, &args.out, replace).map_err(|e| Failure::Input(e.into()))?;
            (w, lib.table_bytes)
        }
        Lang::Rust => {
            let krate = export_rust(&bytes, &s).map_err(at)?;
            let w = write_rust(&krate, &args.out, replace).map_err(|e| Failure::Input(e.into()))?;
            (w, krate.table_bytes)
        }
    };
    for p in &written {
        println!("wrote {}", p.display());
    }
    println!(
        "the controller of {} ({} trajectories, {} bytes of tables), certificate SHA-256 {}",
        s.name,
        cert.trajectories.len(),
        table_bytes,
        playsafe_certify::format::sha256_hex(&bytes)
    );
    Ok(())
}
