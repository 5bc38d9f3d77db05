//! `playsafe export`: the certified sampled-data controller as code for the robot (issue 22,
//! DESIGN.md §4.2; crate `playsafe-export`).

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use playsafe_certify::MAX_CERTIFICATE_BYTES;
use playsafe_export::{export_c, parse_certificate, write_c};
use playsafe_output::Replace;
use playsafe_plants::Scenario;

use crate::Failure;

/// The language of the generated controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Lang {
    /// A C99 library: `playsafe_controller.h`, `playsafe_controller.c`.
    C,
    /// A `no_std` Rust crate (not built yet).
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
    if args.lang == Lang::Rust {
        return Err(Failure::Input(anyhow!(
            "--lang rust: the no_std Rust export is not built yet; use --lang c"
        )));
    }
    let path = &args.cert;
    let bytes = playsafe_output::read_capped(path, MAX_CERTIFICATE_BYTES, "a certificate")
        .map_err(|e| Failure::Input(anyhow!("{}: {e}", path.display())))?;
    let cert = parse_certificate(&bytes)
        .map_err(|e| Failure::Input(anyhow!("{}: {e}", path.display())))?;
    let s = Scenario::resolve(&cert.scenario.name, datasets)?;
    let lib =
        export_c(&bytes, &s).map_err(|e| Failure::Input(anyhow!("{}: {e}", path.display())))?;
    let written = write_c(&lib, &args.out, Replace::when(args.force))
        .map_err(|e| Failure::Input(e.into()))?;
    for p in &written {
        println!("wrote {}", p.display());
    }
    println!(
        "the controller of {} ({} trajectories, {} bytes of tables), certificate SHA-256 {}",
        s.name,
        cert.trajectories.len(),
        lib.table_bytes,
        playsafe_certify::format::sha256_hex(&bytes)
    );
    Ok(())
}
