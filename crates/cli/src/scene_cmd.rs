//! `playsafe export-scene`: a certificate as a Foxglove scene in MCAP (issue 24; crate
//! `playsafe-scene`).

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use playsafe_output::Replace;
use playsafe_scene::{path_topic, scene_mcap, Provenance, SCENE_TOPIC};

use crate::Failure;

/// Arguments of `playsafe export-scene`.
#[derive(clap::Args)]
pub struct SceneArgs {
    /// The certificate.
    #[arg(long)]
    cert: PathBuf,
    /// The MCAP file to write (`.mcap`).
    #[arg(long)]
    out: PathBuf,
    /// Replace `--out` if it exists.
    #[arg(long)]
    force: bool,
}

/// Runs `playsafe export-scene`: the certificate is checked (its verdict goes into the scene)
/// and its scene written through the one safe path.
pub fn run(args: SceneArgs, datasets: &Path) -> Result<(), Failure> {
    let (cert, s) = crate::validate_cmd::load(&args.cert, datasets)?;
    let bytes = playsafe_output::read_capped(
        &args.cert,
        playsafe_certify::MAX_CERTIFICATE_BYTES,
        "a certificate",
    )
    .map_err(|e| Failure::Input(anyhow!("{}: {e}", args.cert.display())))?;
    let (verdict, _) = crate::report_cmd::verdict(&args.cert, &s, datasets);
    let provenance = Provenance {
        certificate: args.cert.display().to_string(),
        sha256: playsafe_certify::format::sha256_hex(&bytes),
        verdict: verdict.to_string(),
    };
    let (mcap, summary) = scene_mcap(&cert, &s, &provenance)
        .map_err(|e| Failure::Input(anyhow!("{}: {e}", args.cert.display())))?;
    playsafe_output::write_bytes(&args.out, &mcap, Replace::when(args.force))
        .map_err(|e| Failure::Input(e.into()))?;
    println!(
        "wrote {} ({} bytes): {} of {}, {} tube{}, {} frames every {} s up to {:.2} s",
        args.out.display(),
        mcap.len(),
        SCENE_TOPIC,
        s.name,
        summary.trajectories,
        if summary.trajectories == 1 { "" } else { "s" },
        summary.frames,
        summary.frame_step,
        summary.duration
    );
    match cert.trajectories.as_slice() {
        [] => {}
        [t] => println!("the nominal as nav_msgs/msg/Path on {}", path_topic(t.id)),
        [first, .., last] => println!(
            "the nominals as nav_msgs/msg/Path on {} … {}",
            path_topic(first.id),
            path_topic(last.id)
        ),
    }
    println!("checker: {verdict}");
    println!(
        "open it in Foxglove (a 3D panel shows {SCENE_TOPIC} in frame {})",
        playsafe_scene::FRAME_ID
    );
    Ok(())
}
