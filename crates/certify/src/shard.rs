//! Certification beyond one machine (README "Sharding"): `playsafe certify --shard I/N` writes
//! the [`Survey`] of one [`Shard`] as a **partial certificate**, and `playsafe merge` combines
//! the partials of all `N` shards into the survey of the whole input, then redoes the cover
//! proof and writes the certificate ([`crate::survey::finalize`]).
//!
//! A partial certificate proves nothing by itself and the checker does not read it: it records
//! the scenario, the options, the input files with their SHA-256s and episode counts, and one
//! [`crate::survey::TubeSummary`] per valid episode of the shard. Merging requires the same
//! scenario, options and files in every partial and each shard `0..N` exactly once; the merged
//! survey is then identical to the unsharded one, so the certificate is too.

use std::path::Path;

use playsafe_plants::Scenario;
use serde::{Deserialize, Serialize};

use crate::error::{CertifyError, PartialError};
use crate::format::sha256_hex;
use crate::split::Shard;
use crate::survey::Survey;
use crate::tube::CertifyOptions;

/// The format tag of partial certificates.
pub const PARTIAL_FORMAT: &str = "playsafe-partial/1";

/// A partial certificate: the survey of one shard (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartialCertificate {
    /// [`PARTIAL_FORMAT`].
    pub format: String,
    /// The scenario's name.
    pub scenario: String,
    /// SHA-256 of the scenario's TOML text, so that a merge cannot mix scenarios that share
    /// a name.
    pub scenario_sha256: String,
    /// The certification options, as [`options_key`] renders them.
    pub options: String,
    /// The shard's survey.
    pub survey: Survey,
}

/// The options as one comparable string (the α search and the cover settings).
pub fn options_key(options: &CertifyOptions) -> String {
    match &options.sampled {
        None => format!("{:?} {:?}", options.alpha, options.cover),
        Some(s) => format!("{:?} {:?} {s:?}", options.alpha, options.cover),
    }
}

impl PartialCertificate {
    /// The partial certificate of `survey`, which must be of one shard.
    pub fn new(
        scenario: &Scenario,
        options: &CertifyOptions,
        survey: Survey,
    ) -> Result<Self, CertifyError> {
        if survey.shard.is_none() {
            return Err(PartialError::NotAShard.into());
        }
        Ok(Self {
            format: PARTIAL_FORMAT.into(),
            scenario: scenario.name.clone(),
            scenario_sha256: sha256_hex(scenario.source_text.as_bytes()),
            options: options_key(options),
            survey,
        })
    }
}

/// Writes a partial certificate as JSON (floats in shortest round-trip form, so a merge reads
/// back the very ellipses the shard computed), atomically, through the safe output path as
/// [`crate::write_certificate`] does.
pub fn write_partial(
    partial: &PartialCertificate,
    path: &Path,
) -> Result<(), playsafe_output::OutputError> {
    crate::certificate::write_json(
        path,
        serde_json::to_string(partial),
        "serialise the partial certificate",
    )
}

/// The largest partial certificate [`read_partial`] reads (a regular file): about a million
/// tube summaries, and what a merge of several may hold stays well under 1 GiB.
pub const MAX_PARTIAL_BYTES: u64 = 256 << 20;

/// Reads a partial certificate written by [`write_partial`] (a regular file of at most
/// [`MAX_PARTIAL_BYTES`]).
pub fn read_partial(path: &Path) -> Result<PartialCertificate, CertifyError> {
    let text = playsafe_output::read_text_capped(
        path,
        MAX_PARTIAL_BYTES,
        "a partial certificate (split the run into more shards)",
    )
    .map_err(|source| CertifyError::Io {
        file: path.display().to_string(),
        source,
    })?;
    let p: PartialCertificate =
        serde_json::from_str(&text).map_err(|e| PartialError::Unreadable {
            path: path.to_path_buf(),
            why: e.to_string(),
        })?;
    if p.format != PARTIAL_FORMAT {
        return Err(PartialError::Format {
            path: path.to_path_buf(),
            found: p.format,
            expected: PARTIAL_FORMAT,
        }
        .into());
    }
    if p.survey.shard.is_none() {
        return Err(PartialError::NoShard {
            path: path.to_path_buf(),
        }
        .into());
    }
    Ok(p)
}

/// Merges the partial certificates of all shards of one run (`names[i]` names `partials[i]`
/// in errors) into the survey of the whole input, checking that they belong together:
/// the scenario (name and TOML), the options, the same files with the same SHA-256s and
/// episode counts, and every shard `0..N` exactly once.
pub fn merge(
    scenario: &Scenario,
    options: &CertifyOptions,
    partials: &[PartialCertificate],
    names: &[String],
) -> Result<Survey, CertifyError> {
    let bad = |i: usize, why: String| {
        CertifyError::from(PartialError::Mismatch {
            name: names[i].clone(),
            why,
        })
    };
    let Some(first) = partials.first() else {
        return Err(PartialError::Empty.into());
    };
    let count = first.survey.shard.map_or(0, |s| s.count);
    // `count` is a size a file states: fewer partials than shards means some are missing,
    // said without allocating `count` (a hostile partial may state 10¹⁸).
    if count > partials.len() {
        let given: std::collections::BTreeSet<usize> = partials
            .iter()
            .filter_map(|p| p.survey.shard.filter(|s| s.count == count))
            .map(|s| s.index)
            .collect();
        let mut missing: Vec<String> = (0..count)
            .filter(|i| !given.contains(i))
            .take(10)
            .map(|i| format!("{i}/{count}"))
            .collect();
        if count - given.len() > missing.len() {
            missing.push(format!("… ({} in all)", count - given.len()));
        }
        return Err(PartialError::Missing {
            missing: missing.join(", "),
            count,
        }
        .into());
    }
    let key = options_key(options);
    let scenario_sha = sha256_hex(scenario.source_text.as_bytes());
    let mut seen: Vec<Option<usize>> = vec![None; count];
    for (i, p) in partials.iter().enumerate() {
        if p.scenario != scenario.name || p.scenario_sha256 != scenario_sha {
            return Err(bad(
                i,
                format!(
                    "made for scenario `{}` (TOML SHA-256 {}), not `{}` ({scenario_sha})",
                    p.scenario, p.scenario_sha256, scenario.name
                ),
            ));
        }
        if p.options != key {
            return Err(bad(
                i,
                format!("made with options `{}`, merging with `{key}`", p.options),
            ));
        }
        if p.survey.files != first.survey.files {
            return Err(bad(
                i,
                format!(
                    "its input files (paths, SHA-256s, episode counts) differ from those of {}",
                    names[0]
                ),
            ));
        }
        let Some(Shard { index, count: n }) = p.survey.shard else {
            return Err(bad(i, "no shard".into()));
        };
        if n != count {
            return Err(bad(
                i,
                format!("shard {index}/{n} in a merge of {count} shards"),
            ));
        }
        // A file may state any numbers: `--shard I/N` needs 0 ≤ I < N.
        if index >= n {
            return Err(bad(i, format!("shard {index}/{n}: I must be below N")));
        }
        if let Some(j) = seen[index] {
            return Err(bad(i, format!("shard {index}/{n} is also in {}", names[j])));
        }
        seen[index] = Some(i);
        let files = &first.survey.files;
        let starts: Vec<usize> = files
            .iter()
            .scan(0, |acc, f| {
                let at = *acc;
                *acc += f.episodes;
                Some(at)
            })
            .collect();
        let orders = p
            .survey
            .tubes
            .iter()
            .map(|t| t.order)
            .chain(p.survey.rejected.iter().map(|r| r.order));
        for o in orders {
            let inside = o.file < files.len() && o.position < files[o.file].episodes;
            if !inside || !(Shard { index, count: n }).takes(starts[o.file] + o.position) {
                return Err(bad(
                    i,
                    format!(
                        "episode {} of file {} is not in shard {index}/{n}",
                        o.position, o.file
                    ),
                ));
            }
        }
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(PartialError::Missing {
            missing: missing.join(", "),
            count,
        }
        .into());
    }
    let mut merged = Survey {
        files: first.survey.files.clone(),
        shard: None,
        offered: 0,
        empty: 0,
        tubes: Vec::new(),
        rejected: Vec::new(),
    };
    for p in partials {
        // Saturating: a hostile partial may state any count (the total check refuses it).
        merged.offered = merged.offered.saturating_add(p.survey.offered);
        merged.empty = merged.empty.saturating_add(p.survey.empty);
        merged.tubes.extend(p.survey.tubes.iter().cloned());
        merged.rejected.extend(p.survey.rejected.iter().cloned());
    }
    merged.tubes.sort_by_key(|t| t.order);
    merged.rejected.sort_by_key(|r| r.order);
    let mut orders: Vec<_> = merged.tubes.iter().map(|t| t.order).collect();
    orders.extend(merged.rejected.iter().map(|r| r.order));
    orders.sort_unstable();
    if let Some(w) = orders.windows(2).find(|w| w[0] == w[1]) {
        return Err(PartialError::Duplicate {
            file: w[0].file,
            position: w[0].position,
        }
        .into());
    }
    let total: usize = merged.files.iter().map(|f| f.episodes).sum();
    // Every episode of the files is offered or empty in exactly one shard.
    if merged.offered.checked_add(merged.empty) != Some(total) {
        return Err(PartialError::Count {
            offered: merged.offered.saturating_add(merged.empty),
            total,
        }
        .into());
    }
    Ok(merged)
}
