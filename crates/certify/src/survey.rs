//! Certification at scale (DESIGN.md §2, §2.2; BENCHMARKS.md "Throughput"): the datasets are
//! **streamed** episode by episode, every episode is validated and tubed in parallel (rayon),
//! and only a compact [`TubeSummary`] — its covered ellipse and where it came from — is kept per
//! valid episode. The cover of Init is then computed from the summaries, and the few chosen
//! tubes are re-derived by a second streaming pass over their files ([`finalize`]). Memory is
//! bounded by the summaries (≈ 0.3 KiB per episode) and the episodes in flight, not by the
//! dataset; a file larger than memory is fine.
//!
//! The first pass is a [`Survey`]. A survey of one [`Shard`] (a deterministic slice of the
//! episodes) is a *partial certificate* ([`crate::shard`]); merging the partials of all shards
//! gives exactly the survey of the whole input, so sharded-then-merged certification equals
//! unsharded certification.

use std::collections::HashMap;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering as AtomicOrdering};
use std::sync::{Arc, Mutex};

use playsafe_coverage::{Ellipse, Ellipsoid};
use playsafe_dataset::{Episode, EpisodeStream, ReadOptions};
use playsafe_plants::Scenario;
use rayon::iter::{ParallelBridge, ParallelIterator};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::CertifyError;
use crate::format::{lower_hex, CertSource};
use crate::heading::{HeadingInit, HeadingTube};
use crate::split::{Order, Shard};
use crate::tube::{Certifier, CertifyOptions, Rejected, Tubed};
use crate::validate::Candidate;

/// What certification keeps of one valid episode: its covered ellipse of Init offsets
/// `{d : ‖Π (d − d_i)‖_P ≤ r_0}` (DESIGN.md §2.2) and enough to find it again.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TubeSummary {
    /// Where the episode is.
    pub order: Order,
    /// Its source (file, SHA-256, episode id, kind, name).
    pub source: CertSource,
    /// The covered ellipse.
    pub ellipse: Ellipse,
    /// `√τ · r_0`, the radius of the disk of offsets the tube covers.
    pub radius: f64,
    /// The tube's decay rate `α`.
    pub alpha: f64,
    /// For an Init over a heading, what its slabs' `ρ` need (DESIGN.md §2.2 "Heading slabs").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<HeadingTube>,
    /// For an Init in `p ≥ 3` dimensions, the whole covered ellipsoid (DESIGN.md §2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ellipsoid: Option<Ellipsoid>,
}

/// An episode without a tube, with the first reason.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RejectedAt {
    /// Where the episode is.
    pub order: Order,
    /// `file#episode`.
    pub episode: String,
    /// The first reason.
    pub reason: String,
}

/// One input file as surveyed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SurveyedFile {
    /// The file's name in the certificate: relative to the dataset root when the options
    /// have one ([`CertifyOptions::data_root`]), else the path as given.
    pub path: String,
    /// SHA-256 of the whole file, lowercase hex.
    pub sha256: String,
    /// Episodes in the file (all of them, whatever the shard).
    pub episodes: usize,
}

/// The first pass of certification: every offered episode validated and tubed, summarised.
///
/// An *empty* episode (no step, [`Episode::is_empty`]) is not offered: it is counted in
/// [`Survey::empty`] only, never tubed and never rejected, so `offered + empty` is the number
/// of episodes read (in the shard).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Survey {
    /// The input files, in order.
    pub files: Vec<SurveyedFile>,
    /// The slice surveyed (`None`: all episodes).
    pub shard: Option<Shard>,
    /// Episodes offered (in the shard): the non-empty ones, each valid or rejected.
    pub offered: usize,
    /// Empty episodes read (in the shard) and not offered. Absent from a partial certificate
    /// without any (and from one written before empty episodes were counted apart, whose
    /// `offered` still counts them, as rejected).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub empty: usize,
    /// The valid episodes' summaries, ordered by [`Order`].
    pub tubes: Vec<TubeSummary>,
    /// The episodes without a tube, ordered by [`Order`].
    pub rejected: Vec<RejectedAt>,
}

/// A reader that hashes what passes through it (the certificate records each dataset's
/// SHA-256, DESIGN.md §4, computed in the same single read as the episodes).
struct Hashing<R> {
    inner: R,
    state: Arc<Mutex<(Sha256, u64)>>,
}

impl<R: Read> Read for Hashing<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.0.update(&buf[..n]);
        s.1 += n as u64;
        Ok(n)
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

fn io_error(file: &Path, source: std::io::Error) -> CertifyError {
    CertifyError::Io {
        file: file.display().to_string(),
        source,
    }
}

/// What [`stream_file`] returns: the per-episode results with their positions (unordered),
/// the file's episode count (`None` when the stream stopped early) and its SHA-256.
type Streamed<T> = (Vec<(usize, T)>, Option<usize>, String);

/// Streams `file` (strictly), calling `each(position, episode)` on rayon's workers for every
/// episode whose position `keep` accepts; returns the results (unordered), the episode count
/// and the whole file's SHA-256. A damaged file, or an episode of another scenario, is an
/// error. With `wanted = Some(n)` the stream stops decoding after the `n`-th kept episode (the
/// rest of the file is only hashed): for a second pass over a file whose SHA-256 is known.
fn stream_file<T: Send>(
    file: &Path,
    limits: playsafe_dataset::ReadLimits,
    scenario: &Scenario,
    keep: &(dyn Fn(usize) -> bool + Sync),
    wanted: Option<usize>,
    each: &(dyn Fn(usize, Episode) -> T + Sync),
) -> Result<Streamed<T>, CertifyError> {
    let name = file.display().to_string();
    // A FIFO or device given as a dataset is refused, not read (it would block).
    let f = playsafe_output::open_regular(file).map_err(|e| io_error(file, e))?;
    let state = Arc::new(Mutex::new((Sha256::new(), 0u64)));
    let reader = Hashing {
        inner: std::io::BufReader::with_capacity(1 << 20, f),
        state: state.clone(),
    };
    let read = ReadOptions {
        limits,
        ..ReadOptions::default()
    };
    let mut stream = EpisodeStream::new(&name, reader, &read);
    let failed: Mutex<Option<CertifyError>> = Mutex::new(None);
    let stop = AtomicBool::new(false);
    let fail = |e: CertifyError| {
        stop.store(true, AtomicOrdering::Relaxed);
        let mut slot = failed.lock().unwrap_or_else(|e| e.into_inner());
        slot.get_or_insert(e);
    };
    let mut remaining = wanted.unwrap_or(usize::MAX);
    let results: Vec<(usize, T)> = std::thread::scope(|scope| {
        // One thread reads and decodes the file (the stream is sequential), a few episodes
        // ahead of rayon's workers, which validate and tube them: decoding overlaps the tubes
        // instead of taking turns with them.
        let (tx, rx) = std::sync::mpsc::sync_channel(2 * rayon::current_num_threads());
        let (stream, remaining, stop) = (&mut stream, &mut remaining, &stop);
        scope.spawn(move || {
            let mut position = 0usize;
            while *remaining > 0 && !stop.load(AtomicOrdering::Relaxed) {
                let Some(item) = stream.next() else { break };
                let p = position;
                position += 1;
                let kept = item.is_ok() && keep(p);
                if kept {
                    *remaining -= 1;
                }
                if tx.send((p, kept, item)).is_err() {
                    break;
                }
            }
        });
        rx.into_iter()
            .par_bridge()
            .filter_map(|(position, kept, item)| {
                if stop.load(AtomicOrdering::Relaxed) {
                    return None;
                }
                match item {
                    Err(e) => {
                        fail(e.into());
                        None
                    }
                    Ok(e) if e.start.scenario != scenario.name => {
                        fail(CertifyError::WrongScenario {
                            file: name.clone(),
                            found: e.start.scenario.clone(),
                            expected: scenario.name.clone(),
                        });
                        None
                    }
                    Ok(e) => kept.then(|| (position, each(position, e))),
                }
            })
            .collect()
    });
    if let Some(e) = failed.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    let episodes = if remaining == 0 && wanted.is_some() {
        None
    } else {
        let summary = stream.finish().map_err(CertifyError::from)?;
        if summary.meta.scenario_name != scenario.name {
            return Err(CertifyError::WrongScenario {
                file: name,
                found: summary.meta.scenario_name,
                expected: scenario.name.clone(),
            });
        }
        Some(summary.episodes)
    };
    // The reader may stop before the last bytes (nothing after the end magic is read, and an
    // early stop reads no further): hash the rest of the file too, so the SHA-256 is the
    // whole file's.
    let (mut hasher, read) = {
        let s = state.lock().unwrap_or_else(|e| e.into_inner());
        (s.0.clone(), s.1)
    };
    let mut rest = std::fs::File::open(file).map_err(|e| io_error(file, e))?;
    rest.seek(std::io::SeekFrom::Start(read))
        .map_err(|e| io_error(file, e))?;
    std::io::copy(&mut rest, &mut hasher).map_err(|e| io_error(file, e))?;
    Ok((results, episodes, lower_hex(&hasher.finalize())))
}

/// The first pass (see the module docs): streams `files` in order and validates and tubes
/// every episode of `shard` (all when `None`) in parallel, except the empty ones
/// ([`Episode::is_empty`]), which are only counted ([`Survey::empty`]); `progress` is called
/// once per episode processed. Errors: an unreadable or damaged file, or one of another
/// scenario.
pub fn survey(
    scenario: &Scenario,
    files: &[PathBuf],
    options: &CertifyOptions,
    shard: Option<Shard>,
    progress: &(dyn Fn() + Sync),
) -> Result<Survey, CertifyError> {
    let certifier = Certifier::new(scenario, options)?;
    let mut out = Survey {
        files: Vec::with_capacity(files.len()),
        shard,
        offered: 0,
        empty: 0,
        tubes: Vec::new(),
        rejected: Vec::new(),
    };
    let mut before = 0usize;
    for (fi, file) in files.iter().enumerate() {
        let label = name(file, options)?;
        let keep = |position: usize| shard.is_none_or(|s| s.takes(before + position));
        let each = |position: usize, e: Episode| {
            if e.is_empty() {
                // No step, no trajectory: counted apart, neither valid nor rejected.
                progress();
                return None;
            }
            let source = CertSource {
                file: label.clone(),
                sha256: String::new(),
                episode: e.id(),
                kind: e.start.source.to_string(),
                name: e.start.source_name.clone(),
            };
            let r = certifier
                .tube(&e, source)
                .map(|t| summarise(&t, certifier.heading.as_ref(), fi, position));
            progress();
            Some(r)
        };
        let (results, episodes, sha256) =
            stream_file(file, options.read_limits, scenario, &keep, None, &each)?;
        let episodes = episodes.expect("a full stream counts its episodes");
        before += episodes;
        for (position, r) in results {
            let Some(r) = r else {
                out.empty += 1;
                continue;
            };
            out.offered += 1;
            match r {
                Ok(mut t) => {
                    t.source.sha256 = sha256.clone();
                    out.tubes.push(t);
                }
                Err(r) => out.rejected.push(RejectedAt {
                    order: Order { file: fi, position },
                    episode: r.episode,
                    reason: r.reason,
                }),
            }
        }
        out.files.push(SurveyedFile {
            path: label,
            sha256,
            episodes,
        });
    }
    out.tubes.sort_by_key(|t| t.order);
    out.rejected.sort_by_key(|r| r.order);
    Ok(out)
}

/// The name a certificate gives `file`: relative to the dataset root of `options` if it has
/// one (DESIGN.md §4.1), else the path as given.
fn name(file: &Path, options: &CertifyOptions) -> Result<String, CertifyError> {
    match &options.data_root {
        Some(root) => crate::format::source_file(file, root)
            .map(|p| p.display().to_string())
            .map_err(CertifyError::OutsideRoot),
        None => Ok(file.display().to_string()),
    }
}

fn summarise(
    t: &Tubed,
    heading: Option<&HeadingInit>,
    file: usize,
    position: usize,
) -> TubeSummary {
    TubeSummary {
        heading: heading.map(|h| HeadingTube::new(&t.tube.p, &t.candidate.nominal.q[0], t.r0, h)),
        order: Order { file, position },
        source: t.candidate.source.clone(),
        ellipse: t.ellipse.clone(),
        ellipsoid: t.ellipsoid.clone(),
        radius: t.tube.tau.sqrt() * t.r0,
        alpha: t.tube.alpha,
    }
}

/// The second pass: the full tubes of `chosen` (indices into `survey.tubes`), re-derived by
/// streaming their files again. The re-derived ellipse must equal the surveyed one bit for bit
/// and the file its recorded SHA-256; anything else is an error (the data changed).
pub(crate) fn rederive(
    scenario: &Scenario,
    survey: &Survey,
    chosen: &[usize],
    options: &CertifyOptions,
) -> Result<Vec<Tubed>, CertifyError> {
    let certifier = Certifier::new(scenario, options)?;
    let tube = |s: &TubeSummary, e: Episode| {
        let t = certifier.tube(&e, s.source.clone())?;
        if t.ellipse != s.ellipse || t.ellipsoid != s.ellipsoid {
            return Err(Refetched::Differs);
        }
        Ok(t)
    };
    refetch(scenario, survey, chosen, options, &tube)
}

/// The validated nominals of `which` (indices into `survey.tubes`), read again from their
/// files (no tube is synthesised): the parents a blend is formed from (DESIGN.md §2.3).
pub(crate) fn candidates(
    scenario: &Scenario,
    survey: &Survey,
    which: &[usize],
    options: &CertifyOptions,
) -> Result<Vec<Candidate>, CertifyError> {
    let certifier = Certifier::new(scenario, options)?;
    let nominal = |s: &TubeSummary, e: Episode| {
        crate::validate::validate(
            scenario,
            &certifier.core,
            &certifier.zoh,
            &e,
            s.source.clone(),
        )
        .map_err(|reason| {
            Refetched::Lost(Rejected {
                episode: format!("{}#{}", s.source.file, s.source.episode),
                reason,
            })
        })
    };
    refetch(scenario, survey, which, options, &nominal)
}

/// Why an episode read again does not give what the survey found.
enum Refetched {
    /// It is no longer valid.
    Lost(Rejected),
    /// Its ellipse differs from the surveyed one.
    Differs,
}

impl From<Rejected> for Refetched {
    fn from(r: Rejected) -> Self {
        Refetched::Lost(r)
    }
}

/// Streams the files of `chosen` (indices into `survey.tubes`) again and maps each chosen
/// episode through `each`, in the order of `chosen`; the files must still have their
/// surveyed SHA-256.
fn refetch<T: Send>(
    scenario: &Scenario,
    survey: &Survey,
    chosen: &[usize],
    options: &CertifyOptions,
    each: &(dyn Fn(&TubeSummary, Episode) -> Result<T, Refetched> + Sync),
) -> Result<Vec<T>, CertifyError> {
    let mut by_file: HashMap<usize, HashMap<usize, usize>> = HashMap::new();
    for &c in chosen {
        let o = survey.tubes[c].order;
        by_file.entry(o.file).or_default().insert(o.position, c);
    }
    let mut found: HashMap<usize, T> = HashMap::new();
    let mut file_indices: Vec<usize> = by_file.keys().copied().collect();
    file_indices.sort_unstable();
    for fi in file_indices {
        let wanted = &by_file[&fi];
        let meta = &survey.files[fi];
        let path = match &options.data_root {
            Some(root) => root.join(&meta.path),
            None => PathBuf::from(&meta.path),
        };
        let keep = |position: usize| wanted.contains_key(&position);
        let one = |position: usize, e: Episode| each(&survey.tubes[wanted[&position]], e);
        let (results, _, sha256) = stream_file(
            &path,
            options.read_limits,
            scenario,
            &keep,
            Some(wanted.len()),
            &one,
        )?;
        if sha256 != meta.sha256 {
            return Err(CertifyError::FileChanged {
                file: meta.path.clone(),
                now: sha256,
                surveyed: meta.sha256.clone(),
            });
        }
        for (position, r) in results {
            let c = wanted[&position];
            let s = &survey.tubes[c];
            let t = r.map_err(|r| match r {
                Refetched::Lost(r) => CertifyError::TubeLost {
                    episode: r.episode,
                    reason: r.reason,
                },
                Refetched::Differs => CertifyError::TubeDiffers {
                    file: s.source.file.clone(),
                    episode: s.source.episode,
                },
            })?;
            found.insert(c, t);
        }
    }
    chosen
        .iter()
        .map(|c| {
            found.remove(c).ok_or_else(|| {
                let s = &survey.tubes[*c];
                CertifyError::EpisodeLost {
                    file: s.source.file.clone(),
                    episode: s.source.episode,
                }
            })
        })
        .collect()
}
