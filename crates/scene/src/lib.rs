//! # playsafe-scene
//!
//! A certificate as a scene for the viewers robotics people already use (issue 24):
//! one MCAP file that opens in Foxglove with no code.
//!
//! * `/playsafe/scene` — `foxglove.SceneUpdate` (protobuf, the published schema shipped as
//!   `schemas/foxglove.SceneUpdate.fds`). At time 0: Unsafe (red), Goal (green) and Init's
//!   output image (grey); per certified trajectory its nominal output path `C q*_k` and its
//!   output tube as a swept band, the union of the disks `‖y − C q*_k‖ ≤ r σ_y` with `r` the
//!   radius the certificate states during each step (`r_k = r_0 e^{−α k h}`, DESIGN.md §2; for
//!   a sampled certificate the §4.2 bound between samples, `playsafe_certify::radii`), with
//!   the disk drawn once a second, and, when Init's
//!   first two parameters are the outputs, the ellipse of Init offsets it covers; the
//!   checker's verdict as text. Then, at every step `t = k h`, each trajectory's tube disk
//!   `tube/<id>/now` at its nominal, so that playback shows the tubes shrinking along the
//!   nominals (each stays at its goal step once there).
//! * `/playsafe/nominal_<id>` — each nominal as a ROS 2 `nav_msgs/msg/Path` (CDR): one
//!   `PoseStamped` per step, stamped `k h`, pointed along the direction of travel (the car's
//!   heading `θ`).
//! * An MCAP metadata record `playsafe` naming the certificate (file, SHA-256), the scenario
//!   and the checker's verdict.
//!
//! The output plane `(y_1, y_2)` is the scene's `z = 0` plane in frame [`FRAME_ID`]; times are
//! seconds from the nominals' start (the epoch of the scene's clock). The band between samples
//! and at sharp turns is a picture; the disks `2 σ_y r_k` at the steps are the output images
//! of the certified sets.

pub mod draw;
pub mod proto;
pub mod ros2;

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::{MessageHeader, Metadata};
use playsafe_certify::Certificate;
use playsafe_plants::Scenario;

pub use draw::{scene, Scene, FRAME_ID, MAX_FRAMES};

/// The topic of the scene updates.
pub const SCENE_TOPIC: &str = "/playsafe/scene";

/// The topic of trajectory `id`'s nominal path (a valid ROS 2 name: no token starts with a
/// digit).
pub fn path_topic(id: usize) -> String {
    format!("/playsafe/nominal_{id}")
}

/// Why a scene could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The MCAP writer failed (in memory: a bug or exhaustion).
    #[error("writing the scene's MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A time does not fit a ROS 2 stamp (`int32` seconds).
    #[error("the nominals last {seconds} s, beyond what a ROS 2 stamp holds")]
    TooLong {
        /// The last time (s).
        seconds: f64,
    },
}

/// What the scene file holds, for the command's summary.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSummary {
    /// Trajectories drawn (those with outputs of the plane).
    pub trajectories: usize,
    /// Scene updates over time (after the first).
    pub frames: usize,
    /// The time between two of them (s).
    pub frame_step: f64,
    /// The last time drawn (s).
    pub duration: f64,
}

/// Names what the scene is of (the MCAP metadata record `playsafe`).
#[derive(Clone, Debug, PartialEq)]
pub struct Provenance {
    /// The certificate file as the user named it.
    pub certificate: String,
    /// Its SHA-256 (hex).
    pub sha256: String,
    /// The checker's verdict.
    pub verdict: String,
}

/// The MCAP bytes of the scene of `cert` (its scenario `scenario`).
pub fn scene_mcap(
    cert: &Certificate,
    scenario: &Scenario,
    provenance: &Provenance,
) -> Result<(Vec<u8>, SceneSummary), SceneError> {
    let s = scene(cert, scenario, &provenance.verdict);
    let end = s.frames.last().map_or(0, |f| f.0);
    if end > ros2::MAX_STAMP_NS {
        return Err(SceneError::TooLong {
            seconds: end as f64 * 1e-9,
        });
    }
    let options = mcap::WriteOptions::new()
        .library(format!(
            "playsafe export-scene {}",
            env!("CARGO_PKG_VERSION")
        ))
        .profile("");
    let mut w = options.create(Cursor::new(Vec::new()))?;
    let scene_schema = w.add_schema(
        "foxglove.SceneUpdate",
        "protobuf",
        proto::SCENE_UPDATE_DESCRIPTOR,
    )?;
    let path_schema = w.add_schema(
        "nav_msgs/msg/Path",
        "ros2msg",
        ros2::PATH_DEFINITION.as_bytes(),
    )?;
    let none = BTreeMap::new();
    let scene_channel = w.add_channel(scene_schema, SCENE_TOPIC, "protobuf", &none)?;
    let mut sequence = 0u32;
    let mut put = |w: &mut mcap::Writer<_>, channel_id, time: u64, data: &[u8]| {
        sequence += 1;
        w.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence,
                log_time: time,
                publish_time: time,
            },
            data,
        )
    };
    put(&mut w, scene_channel, 0, &proto::scene_update(&s.statics))?;
    for (id, poses) in &s.paths {
        let channel = w.add_channel(path_schema, &path_topic(*id), "cdr", &none)?;
        put(&mut w, channel, 0, &ros2::path(0, FRAME_ID, poses))?;
    }
    for (time, entities) in &s.frames {
        put(&mut w, scene_channel, *time, &proto::scene_update(entities))?;
    }
    w.write_metadata(&Metadata {
        name: "playsafe".into(),
        metadata: BTreeMap::from([
            ("certificate".into(), provenance.certificate.clone()),
            ("certificate_sha256".into(), provenance.sha256.clone()),
            ("scenario".into(), scenario.name.clone()),
            ("checker".into(), provenance.verdict.clone()),
            ("trajectories".into(), s.paths.len().to_string()),
            ("frame".into(), FRAME_ID.into()),
        ]),
    })?;
    w.finish()?;
    let bytes = w.into_inner().into_inner();
    Ok((
        bytes,
        SceneSummary {
            trajectories: s.paths.len(),
            frames: s.frames.len(),
            frame_step: s.frame_step,
            duration: end as f64 * 1e-9,
        },
    ))
}
