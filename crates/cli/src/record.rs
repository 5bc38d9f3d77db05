//! Writing recorded episodes as dataset files (DESIGN.md §6); the episodes themselves come from
//! [`playsafe_certify::record`].

pub use playsafe_certify::record::{episode, Provenance};
use playsafe_dataset::Episode;
use playsafe_plants::Scenario;

/// Creates a new dataset file of `scenario` (and its folder), with the file-level metadata of
/// DESIGN.md §6; episodes are then written one by one.
pub fn create_dataset(
    path: &std::path::Path,
    scenario: &Scenario,
) -> Result<playsafe_dataset::DatasetWriter<std::io::BufWriter<std::fs::File>>, crate::Failure> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| anyhow::anyhow!("{}: cannot create folder: {e}", parent.display()))?;
    }
    let meta = playsafe_dataset::FileMeta {
        scenario_name: scenario.name.clone(),
        scenario_toml: scenario.source_text.clone(),
        program: "playsafe".into(),
        version: env!("CARGO_PKG_VERSION").into(),
    };
    Ok(playsafe_dataset::DatasetWriter::create(path, &meta)?)
}

/// Writes `episodes` of `scenario` as a new dataset file (creating its folder), with the
/// file-level metadata of DESIGN.md §6.
pub fn write_dataset(
    path: &std::path::Path,
    scenario: &Scenario,
    episodes: &[Episode],
) -> Result<(), crate::Failure> {
    let mut writer = create_dataset(path, scenario)?;
    for e in episodes {
        writer.write_episode(e)?;
    }
    writer.finish()?;
    Ok(())
}
