//! Live certification (issue 8): every finished episode is validated and gets its tube at once
//! (the same [`Certifier`] as `playsafe certify`), and the shared cover of Init is redone, so
//! the certificate grows while people play. `playsafe certify` on the recorded dataset
//! reproduces the same certificate.

use std::path::PathBuf;
use std::time::Instant;

use playsafe_certify::blend::{fill, BlendOptions, Parent, BLEND_NAME};
use playsafe_certify::format::CertSource;
use playsafe_certify::record;
use playsafe_certify::{assemble, suggestable, Certifier, Rejected, Report, Tubed};
use playsafe_certify::{write_certificate, CertifyOptions};
use playsafe_dataset::Episode;
use playsafe_plants::Scenario;

use crate::protocol::{CoverMapMsg, CoverageMsg, EllipseMsg, ServerMsg, ShareMsg};

/// Output-tube samples sent to the page: one every this many steps.
const TUBE_STRIDE: usize = 5;

/// The shared certification state of one scenario.
pub struct Live {
    scenario: Scenario,
    options: CertifyOptions,
    tubed: Vec<Tubed>,
    rejected: Vec<Rejected>,
    episodes: usize,
    report: Option<Report>,
    cert_out: Option<PathBuf>,
    blending: Option<LiveBlending>,
    /// The blends of the current cover (their sources cite the blends' dataset).
    blends: Vec<Tubed>,
    /// The Init offsets of the episodes that were not certified: the suggestions keep away
    /// from them ([`AVOID_RADIUS`]).
    failed: Vec<Vec<f64>>,
}

/// For a `p`-D Init, a start whose episode was not certified keeps the next suggestions
/// ([`playsafe_coverage::suggest_boxes`]) out of the box of this fraction of Init's
/// half-widths around it, as if it were covered, so that players are not sent to the same
/// hard start again and again. Only the suggestions see it; the proof does not.
pub const AVOID_RADIUS: f64 = 0.5;

/// The suggestions keep away from at most this many of the latest failed starts.
pub const MAX_FAILED: usize = 256;

/// Live blending (DESIGN.md §2.3, `playsafe play --blend`): while the plays leave Init
/// uncovered, blends of them fill the gaps. After each certified play the blends are formed
/// afresh from all plays so far ([`playsafe_certify::blend::fill`]); the valid ones the cover
/// uses are written, whole and atomically, to `out`, which the live certificate cites.
pub struct LiveBlending {
    /// The blends' dataset (inside the dataset root when a live certificate is written).
    pub out: PathBuf,
    /// Its name in the certificate (relative to the dataset root).
    pub cited: String,
    /// How blends are formed (its budget: per certified play).
    pub options: BlendOptions,
}

fn ellipse_msg(e: &playsafe_coverage::Ellipse) -> EllipseMsg {
    EllipseMsg {
        center: e.center,
        m: e.m,
    }
}

impl Live {
    /// An empty state; the certificate is rewritten to `cert_out` after each certification.
    pub fn new(scenario: Scenario, cert_out: Option<PathBuf>) -> Self {
        Self {
            scenario,
            options: CertifyOptions::default(),
            tubed: Vec::new(),
            rejected: Vec::new(),
            episodes: 0,
            report: None,
            cert_out,
            blending: None,
            blends: Vec::new(),
            failed: Vec::new(),
        }
    }

    /// Blends live ([`LiveBlending`]).
    pub fn with_blending(mut self, blending: LiveBlending) -> Self {
        self.blending = Some(blending);
        self
    }

    /// The blends of the current cover, formed afresh from all plays (see [`LiveBlending`]);
    /// none when blending is off, the plays cover Init, or nothing valid helps. A failure to
    /// write the blends' dataset keeps the previous blends.
    fn refill(&mut self) {
        let Some(b) = &self.blending else { return };
        let pool: Vec<Parent> = self.tubed.iter().map(Parent::of).collect();
        let filled = match fill(
            &self.scenario,
            &pool,
            &self.options,
            &b.options,
            &b.cited,
            &mut |_| {},
        ) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("live blending failed: {e}");
                return;
            }
        };
        let valid: Vec<&playsafe_certify::blend::Blend> = filled.valid().collect();
        let used: Vec<&playsafe_certify::blend::Blend> = filled
            .chosen
            .iter()
            .filter_map(|&i| i.checked_sub(pool.len()))
            .map(|i| valid[i])
            .collect();
        if used.is_empty() {
            self.blends.clear();
            return;
        }
        let mut episodes: Vec<Episode> = used.iter().filter_map(|b| b.episode.clone()).collect();
        for (i, e) in episodes.iter_mut().enumerate() {
            e.start.episode = i as u64;
            e.end.episode = i as u64;
        }
        if let Err(e) = record::write_dataset(
            &b.out,
            &self.scenario,
            &episodes,
            playsafe_dataset::Replace::Regular,
        ) {
            eprintln!("{}: could not write the live blends: {e}", b.out.display());
            return;
        }
        let sha256 = match std::fs::read(&b.out) {
            Ok(bytes) => playsafe_certify::format::sha256_hex(&bytes),
            Err(e) => {
                eprintln!(
                    "{}: could not read the live blends back: {e}",
                    b.out.display()
                );
                return;
            }
        };
        self.blends = used
            .iter()
            .enumerate()
            .filter_map(|(i, blend)| {
                let mut t = blend.tube.as_ref().ok()?.clone();
                t.candidate.source = CertSource {
                    file: b.cited.clone(),
                    sha256: sha256.clone(),
                    episode: i as u64,
                    kind: playsafe_dataset::SourceKind::External.to_string(),
                    name: BLEND_NAME.to_string(),
                };
                Some(t)
            })
            .collect();
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Certifies one finished episode (recorded in `source.file`) and redoes the cover.
    /// Returns the `certified` message and the new coverage.
    pub fn add(
        &mut self,
        player: u64,
        episode: &Episode,
        source: CertSource,
    ) -> (ServerMsg, CoverageMsg) {
        self.episodes += 1;
        let id = episode.id();
        let certifier = match Certifier::new(&self.scenario, &self.options) {
            Ok(c) => c,
            Err(e) => return (rejected(id, player, e.to_string()), self.coverage()),
        };
        let msg = match certifier.tube(episode, source) {
            Ok(t) => {
                let msg = certified(id, player, &t, self.scenario.h);
                self.tubed.push(t);
                let started = Instant::now();
                let covered = self.report.as_ref().is_some_and(|r| r.proof.complete());
                if !covered {
                    self.refill();
                }
                let all: Vec<Tubed> = self.tubed.iter().chain(&self.blends).cloned().collect();
                match assemble(
                    &self.scenario,
                    &all,
                    &self.rejected,
                    self.episodes,
                    &self.options,
                    started,
                ) {
                    Ok(report) => {
                        if let Some(path) = &self.cert_out {
                            // Best effort: the dataset is the record; the certificate can be
                            // regenerated from it with `playsafe certify`.
                            let _ = write_certificate(&report.certificate, path);
                        }
                        self.report = Some(report);
                    }
                    Err(e) => eprintln!("live cover failed: {e}"),
                }
                msg
            }
            Err(r) => {
                let msg = rejected(id, player, r.reason.clone());
                self.rejected.push(r);
                if let Some(d) = &episode.start.init_offset {
                    self.failed.push(d.clone());
                }
                msg
            }
        };
        (msg, self.coverage())
    }

    /// The shared coverage state.
    pub fn coverage(&self) -> CoverageMsg {
        let boxed = playsafe_certify::box_domain(&self.scenario).ok().flatten();
        let (fraction, complete, ellipses, next) = match &self.report {
            Some(r) => (
                r.proof.covered_fraction(),
                r.proof.complete(),
                // In p ≥ 3 dimensions the map stands for the ellipsoids.
                match boxed {
                    Some(_) => Vec::new(),
                    None => r
                        .certificate
                        .trajectories
                        .iter()
                        .map(|t| EllipseMsg {
                            center: [t.ellipse.center[0], t.ellipse.center[1]],
                            m: [
                                [t.ellipse.m[0][0], t.ellipse.m[0][1]],
                                [t.ellipse.m[1][0], t.ellipse.m[1][1]],
                            ],
                        })
                        .collect(),
                },
                r.suggestion.clone(),
            ),
            None => (0.0, false, Vec::new(), Some(self.scenario.init.center())),
        };
        let proof = match self.report.as_ref().map(|r| &r.proof) {
            Some(playsafe_certify::Cover::Boxes(p)) => Some(p),
            _ => None,
        };
        let gaps = match (&boxed, proof) {
            (Some(d), Some(p)) => self.gaps(d, p),
            _ => next.iter().cloned().collect(),
        };
        // The page's suggestion is the one the server hands out first.
        let next = gaps.first().cloned().or(next);
        let map = boxed.map(|d| map_msg(&self.scenario, &d, proof));
        CoverageMsg {
            gaps,
            dim: self.scenario.init.dim(),
            map,
            fraction,
            complete,
            valid_episodes: self.tubed.len(),
            // The blends the cover uses (the greedy cover may leave some of them out).
            blends: self.report.as_ref().map_or(0, |r| {
                r.certificate
                    .trajectories
                    .iter()
                    .filter(|t| t.source.name == BLEND_NAME)
                    .count()
            }),
            shares: self
                .report
                .as_ref()
                .map(|r| {
                    playsafe_certify::shares::shares(&r.certificate)
                        .into_iter()
                        .map(|s| ShareMsg {
                            kind: s.kind,
                            name: s.name,
                            trajectories: s.trajectories,
                            share: s.share,
                        })
                        .collect()
                })
                .unwrap_or_default(),
            episodes: self.episodes,
            largest_radius: self
                .tubed
                .iter()
                .map(|t| t.tube.tau.sqrt() * t.r0)
                .fold(0.0, f64::max),
            ellipses,
            next,
        }
    }

    /// The next [`GAPS`] starts for a `p`-D Init ([`playsafe_coverage::suggest_boxes`]): the
    /// tubes' ellipsoids, and the latest [`MAX_FAILED`] failed starts as boxes of
    /// [`AVOID_RADIUS`] half-widths (for the ranking only).
    fn gaps(
        &self,
        d: &playsafe_coverage::BoxDomain,
        proof: &playsafe_coverage::BoxProof,
    ) -> Vec<Vec<f64>> {
        let half = self.scenario.init.half_widths();
        let recent = self.failed.len().saturating_sub(MAX_FAILED);
        let avoid = self.failed[recent..]
            .iter()
            .map(|c| playsafe_coverage::Ellipsoid {
                center: c.clone(),
                m: (0..c.len())
                    .map(|i| {
                        (0..c.len())
                            .map(|j| {
                                if i == j {
                                    (AVOID_RADIUS * half[i]).powi(-2)
                                } else {
                                    0.0
                                }
                            })
                            .collect()
                    })
                    .collect(),
            });
        let es: Vec<playsafe_coverage::Ellipsoid> = self
            .tubed
            .iter()
            .chain(&self.blends)
            .filter_map(|t| t.ellipsoid.clone())
            .chain(avoid)
            .collect();
        playsafe_coverage::suggest_boxes(d, &es, proof, GAPS)
    }

    /// Binds the live certificate to finished files (DESIGN.md §4.1): a recording gets its
    /// footer when it is finished (on rotation and on shutdown), which changes its SHA-256, so
    /// every source citing one of `finished` (`(file as cited, its final sha256)`) is given
    /// the final hash and the certificate is rewritten. The episodes' bytes are unchanged, so
    /// the proof is too; `playsafe check --data` then binds the certificate to the files as
    /// they are on disk. Returns the number of trajectories rebound.
    pub fn rebind(&mut self, finished: &[(String, String)]) -> usize {
        let find = |file: &str| {
            finished
                .iter()
                .find(|(f, _)| f == file)
                .map(|(_, h)| h.clone())
        };
        for t in &mut self.tubed {
            if let Some(h) = find(&t.candidate.source.file) {
                t.candidate.source.sha256 = h;
            }
        }
        let mut n = 0;
        if let Some(report) = &mut self.report {
            for t in &mut report.certificate.trajectories {
                if let Some(h) = find(&t.source.file) {
                    if t.source.sha256 != h {
                        t.source.sha256 = h;
                        n += 1;
                    }
                }
            }
            if n > 0 {
                if let Some(path) = &self.cert_out {
                    if let Err(e) = write_certificate(&report.certificate, path) {
                        eprintln!(
                            "{}: could not rewrite the live certificate: {e}",
                            path.display()
                        );
                    }
                }
            }
        }
        n
    }

    /// The current certificate, if any tube exists.
    pub fn report(&self) -> Option<&Report> {
        self.report.as_ref()
    }

    /// Whether the scenario can be played and certified live: a 2-D Init or a box Init in
    /// `p ≥ 3` dimensions, which have a suggestion for the next start
    /// ([`playsafe_certify::suggestable`]); not an Init over a heading.
    pub fn supported(&self) -> Result<(), String> {
        suggestable(&self.scenario).map_err(|e| e.to_string())
    }
}

/// Starts suggested at once for a `p`-D Init: the server hands them out in turn to the
/// players who start before the cover changes.
pub const GAPS: usize = 8;

/// Pixels per side of the coverage map of a `p`-D Init.
pub const MAP_SIDE: usize = 24;

/// The coverage map of a box Init in `p ≥ 3` dimensions over its first two offsets (for the
/// shipped scenarios the start position `X, Y`): each pixel's covered share of the other
/// offsets (`playsafe_coverage::CoverMap`), to 3 decimals, rounded down; all 0 before any
/// proof.
fn map_msg(
    scenario: &Scenario,
    d: &playsafe_coverage::BoxDomain,
    proof: Option<&playsafe_coverage::BoxProof>,
) -> CoverMapMsg {
    let axes = [0, 1];
    let map = proof.and_then(|p| playsafe_coverage::CoverMap::of(d, p, axes, [MAP_SIDE; 2]));
    CoverMapMsg {
        axes: axes.map(|a| scenario.init.vary_names.get(a).cloned().unwrap_or_default()),
        lower: [d.lower[0], d.lower[1]],
        upper: [d.upper[0], d.upper[1]],
        n: [MAP_SIDE; 2],
        covered: match map {
            Some(m) => m
                .covered
                .iter()
                .map(|v| (v * 1000.0).floor() / 1000.0)
                .collect(),
            None => vec![0.0; MAP_SIDE * MAP_SIDE],
        },
    }
}

fn rejected(id: u64, player: u64, reason: String) -> ServerMsg {
    ServerMsg::Certified {
        id,
        player,
        valid: false,
        reason: Some(reason),
        radius: 0.0,
        alpha: 0.0,
        tube: Vec::new(),
        ellipse: None,
    }
}

fn certified(id: u64, player: u64, t: &Tubed, h: f64) -> ServerMsg {
    let nominal = &t.candidate.nominal;
    let tube = (0..=t.goal_step)
        .step_by(TUBE_STRIDE)
        .chain(std::iter::once(t.goal_step))
        .map(|k| {
            let q = &nominal.q[k];
            let r = t.r0 * (-t.tube.alpha * k as f64 * h).exp() * t.tube.sigma_y;
            // The output is C q: (q0, q2) for the 4-state cores, (q0, q1) for the quadrotor.
            let (x, y) = if q.len() == 8 {
                (q[0], q[1])
            } else {
                (q[0], q[2])
            };
            [x, y, r]
        })
        .collect();
    ServerMsg::Certified {
        id,
        player,
        valid: true,
        reason: None,
        radius: t.tube.tau.sqrt() * t.r0,
        alpha: t.tube.alpha,
        tube,
        ellipse: Some(ellipse_msg(&t.ellipse)),
    }
}

/// One finished, recorded episode waiting for live certification.
pub struct LiveJob {
    /// The player who played it.
    pub player: u64,
    /// The recorded episode.
    pub episode: Episode,
    /// Where it was recorded (the certificate's source record).
    pub source: CertSource,
}

/// The live certification worker (issue 19): one thread certifying with the shared [`Live`]
/// state, fed through a bounded queue. When the queue is full an episode is not certified live
/// (it is recorded all the same; `playsafe certify` on the recordings includes it) and counted
/// in [`LiveQueue::skipped`], so a burst of finished episodes never grows memory or threads.
pub struct LiveQueue {
    tx: std::sync::mpsc::SyncSender<LiveJob>,
    live: std::sync::Arc<std::sync::Mutex<Live>>,
    stopping: std::sync::Arc<std::sync::atomic::AtomicBool>,
    skipped: std::sync::atomic::AtomicU64,
}

impl LiveQueue {
    /// Starts the worker: each job is certified with [`Live::add`] and `publish` gets the
    /// `certified` message and the new coverage.
    pub fn start(
        live: Live,
        queue: usize,
        publish: impl Fn(ServerMsg, CoverageMsg) + Send + 'static,
    ) -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel::<LiveJob>(queue.max(1));
        let live = std::sync::Arc::new(std::sync::Mutex::new(live));
        let stopping = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (state, stop) = (live.clone(), stopping.clone());
        std::thread::Builder::new()
            .name("playsafe-live".into())
            .spawn(move || {
                while let Ok(job) = rx.recv() {
                    let (certified, coverage) = {
                        let mut live = state.lock().unwrap_or_else(|e| e.into_inner());
                        // Checked under the lock: once `stop_and_rebind` has rebound the
                        // certificate, no job may rewrite it.
                        if stop.load(std::sync::atomic::Ordering::SeqCst) {
                            break;
                        }
                        live.add(job.player, &job.episode, job.source)
                    };
                    publish(certified, coverage);
                }
            })
            .expect("spawning the live certification thread");
        Self {
            tx,
            live,
            stopping,
            skipped: std::sync::atomic::AtomicU64::new(0),
        }
    }

    /// Queues `job`; `false` (and counted as skipped) when the queue is full or the worker
    /// is stopping.
    pub fn submit(&self, job: LiveJob) -> bool {
        if self.stopping.load(std::sync::atomic::Ordering::Relaxed) {
            return false;
        }
        match self.tx.try_send(job) {
            Ok(()) => true,
            Err(_) => {
                self.skipped
                    .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                false
            }
        }
    }

    /// Episodes recorded but not certified live because the queue was full.
    pub fn skipped(&self) -> u64 {
        self.skipped.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Stops certifying (queued jobs are dropped) and, once the job in progress is done — at
    /// most `wait` — rebinds the certificate to the `finished` files ([`Live::rebind`]).
    /// `None` when the job in progress outlasted `wait` (the live certificate then still cites
    /// the files' unfinished hashes; `playsafe certify` on the recordings makes a bound one).
    pub fn stop_and_rebind(
        &self,
        finished: &[(String, String)],
        wait: std::time::Duration,
    ) -> Option<usize> {
        self.stopping
            .store(true, std::sync::atomic::Ordering::SeqCst);
        let until = std::time::Instant::now() + wait;
        loop {
            match self.live.try_lock() {
                Ok(mut live) => return Some(live.rebind(finished)),
                Err(std::sync::TryLockError::Poisoned(p)) => {
                    return Some(p.into_inner().rebind(finished))
                }
                Err(std::sync::TryLockError::WouldBlock) => {
                    if std::time::Instant::now() >= until {
                        return None;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
            }
        }
    }
}
