//! The certified controller as code for the robot (issue 22; DESIGN.md §4.2): a sampled-data
//! certificate becomes a self-contained C99 library (`playsafe_controller.h`,
//! `playsafe_controller.c`, [`export_c`]) or a `no_std` Rust crate (`playsafe-controller`,
//! [`export_rust`]) that runs exactly the law the certificate covers — at sample `t_k = k h`
//! the measured state `x̂`, `q̂ = T(x̂)`, `ω_k = ω*_k + K (q̂ − q*_k)` and the plant input by the
//! plant's transform (`u = ω` for the point mass, `F = R(θ̂) ω` for the rigid object), held on
//! `[t_k, t_{k+1})` — and selects the serving trajectory by the rule of
//! [`playsafe_certify::Controller::from_certificate`].
//!
//! Only sampled-data certificates are exported: a continuous-time certificate (DESIGN.md §4)
//! covers a law no computer runs at a finite period. The generated code has no heap and no
//! global mutable state. The C uses only `<math.h>` (`sqrt`, `sin`, `cos`, `isfinite`),
//! `<stddef.h>` and `<stdint.h>`; the Rust crate only `core` and `libm`, without `unsafe`.
//! Both hold the same tables (`tables.rs`), whose numbers are written in Rust's shortest
//! round-trip form, so a correctly rounding compiler reads back the certificate's doubles bit
//! for bit. The same certificate bytes give the same output bytes.

mod c;
mod rust;
mod tables;

pub use rust::PACKAGE as RUST_PACKAGE;

use std::path::{Path, PathBuf};

use playsafe_certify::format::sha256_hex;
use playsafe_certify::sampled_loop::{SampledLoop, SampledLoopError};
use playsafe_certify::{cert_scenario, Certificate, CERT_FORMAT};
use playsafe_output::{OutputError, Replace};
use playsafe_plants::{PlantModel, Scenario};

/// The generated header's file name.
pub const HEADER_NAME: &str = "playsafe_controller.h";
/// The generated source's file name.
pub const SOURCE_NAME: &str = "playsafe_controller.c";

/// Why a certificate cannot be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The certificate is not valid JSON of the certificate format.
    #[error("not a playsafe certificate: {0}")]
    Parse(String),
    /// A continuous-time certificate (no `sampled` object, DESIGN.md §4).
    #[error("the certificate covers the continuous-time law; no finite-period implementation is certified; certify with --disturbance/--state-error (DESIGN.md §4.2)")]
    ContinuousTime,
    /// A plant kind without sampled-data certificates.
    #[error("the {kind} plant has no sampled-data certificate (DESIGN.md §4.2 covers the point mass and the rigid object, whose plant input is a static map of the core input); nothing to export")]
    UnsupportedPlant {
        /// The plant kind.
        kind: &'static str,
    },
    /// Certificate and scenario do not belong together.
    #[error("the certificate's scenario differs from the scenario `{scenario}` given (edited since certification?)")]
    WrongScenario {
        /// The scenario given.
        scenario: String,
    },
    /// The certificate's numbers do not fit what the export needs.
    #[error("malformed sampled certificate: {0}")]
    Malformed(String),
}

/// A generated C library.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CLibrary {
    /// `playsafe_controller.h`.
    pub header: String,
    /// `playsafe_controller.c`.
    pub source: String,
    /// Bytes of the `static const` tables: 8 per `double`, 4 per `uint32_t`.
    pub table_bytes: usize,
}

/// A generated `no_std` Rust crate (package [`RUST_PACKAGE`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RustCrate {
    /// `Cargo.toml`.
    pub cargo_toml: String,
    /// `src/lib.rs`: the documentation of the certified loop, the API and the law.
    pub lib_rs: String,
    /// `src/tables.rs`: the certificate's tables as `static` arrays.
    pub tables_rs: String,
    /// Bytes of the tables: 8 per `f64`, 4 per `u32`.
    pub table_bytes: usize,
}

impl RustCrate {
    /// The crate's files, as (path relative to the crate's folder, contents).
    pub fn files(&self) -> [(&'static str, &str); 3] {
        [
            ("Cargo.toml", &self.cargo_toml),
            ("src/lib.rs", &self.lib_rs),
            ("src/tables.rs", &self.tables_rs),
        ]
    }
}

/// Parses certificate bytes (the synthesis' certificate types, `playsafe-cert/1`).
pub fn parse_certificate(bytes: &[u8]) -> Result<Certificate, ExportError> {
    let cert: Certificate =
        serde_json::from_slice(bytes).map_err(|e| ExportError::Parse(e.to_string()))?;
    if cert.format != CERT_FORMAT {
        return Err(ExportError::Parse(format!(
            "format `{}`, expected `{CERT_FORMAT}`",
            cert.format
        )));
    }
    Ok(cert)
}

/// The tables of the sampled-data certificate `cert_bytes` for its scenario `scenario` (which
/// must still say what the certificate states, [`cert_scenario`]): refuses a continuous-time
/// certificate, a plant other than the point mass and the rigid object, and numbers of the
/// wrong shape.
fn prepare(cert_bytes: &[u8], scenario: &Scenario) -> Result<tables::Tables, ExportError> {
    let cert = parse_certificate(cert_bytes)?;
    if cert.sampled.is_none() {
        return Err(ExportError::ContinuousTime);
    }
    let kind = match scenario.plant {
        PlantModel::PointMass(_) => tables::Kind::PointMass,
        PlantModel::RigidObject(_) => tables::Kind::RigidObject,
        ref other => {
            return Err(ExportError::UnsupportedPlant {
                kind: other.plant().kind(),
            })
        }
    };
    if cert_scenario(scenario) != cert.scenario {
        return Err(ExportError::WrongScenario {
            scenario: scenario.name.clone(),
        });
    }
    // The sampled loop's own preconditions (period = h, D and E finite, every trajectory with
    // its sampled constants, shapes): what it flies is what is exported.
    SampledLoop::new(&cert, scenario, 10).map_err(|e| match e {
        SampledLoopError::NotSampled => ExportError::ContinuousTime,
        SampledLoopError::UnsupportedPlant { plant } => {
            ExportError::UnsupportedPlant { kind: plant }
        }
        SampledLoopError::Malformed(m) => ExportError::Malformed(m),
    })?;
    tables::tables(
        &cert,
        scenario,
        kind,
        &sha256_hex(cert_bytes),
        env!("CARGO_PKG_VERSION"),
    )
}

/// Generates the C99 library of the sampled-data certificate `cert_bytes` (the file's bytes:
/// the header records their SHA-256) for its scenario `scenario`; refuses what [`export_rust`]
/// refuses.
pub fn export_c(cert_bytes: &[u8], scenario: &Scenario) -> Result<CLibrary, ExportError> {
    Ok(c::generate(&prepare(cert_bytes, scenario)?))
}

/// Generates the `no_std` Rust crate of the sampled-data certificate `cert_bytes` for its
/// scenario `scenario`: the same tables and law as [`export_c`]'s library. Refuses a
/// continuous-time certificate, a plant other than the point mass and the rigid object, a
/// scenario that differs from the certificate's, and numbers of the wrong shape.
pub fn export_rust(cert_bytes: &[u8], scenario: &Scenario) -> Result<RustCrate, ExportError> {
    Ok(rust::generate(&prepare(cert_bytes, scenario)?))
}

/// Writes `files` (relative path, contents) into `dir`, each through `playsafe_output`
/// (unique temporary file, fsync, rename; DESIGN.md §7.1). Every target is checked before any
/// is written, so a refused file does not leave new files beside old ones.
fn write_files(
    dir: &Path,
    files: &[(&str, &str)],
    replace: Replace,
) -> Result<Vec<PathBuf>, OutputError> {
    let paths: Vec<PathBuf> = files.iter().map(|(rel, _)| dir.join(rel)).collect();
    for p in &paths {
        playsafe_output::create_folder_of(p)?;
        playsafe_output::check_target(p, replace)?;
    }
    for (p, (_, contents)) in paths.iter().zip(files) {
        playsafe_output::write_bytes(p, contents.as_bytes(), replace)?;
    }
    Ok(paths)
}

/// Writes `krate` into the folder `dir` (created if missing): `Cargo.toml`, `src/lib.rs`,
/// `src/tables.rs`, each through `playsafe_output`. Returns the paths written.
pub fn write_rust(
    krate: &RustCrate,
    dir: &Path,
    replace: Replace,
) -> Result<Vec<PathBuf>, OutputError> {
    write_files(dir, &krate.files(), replace)
}

/// Writes `lib` into the folder `dir` (created if missing) as [`HEADER_NAME`] and
/// [`SOURCE_NAME`], each through `playsafe_output` (unique temporary file, fsync, rename;
/// DESIGN.md §7.1). Returns the paths written.
pub fn write_c(lib: &CLibrary, dir: &Path, replace: Replace) -> Result<Vec<PathBuf>, OutputError> {
    write_files(
        dir,
        &[(HEADER_NAME, &lib.header), (SOURCE_NAME, &lib.source)],
        replace,
    )
}
