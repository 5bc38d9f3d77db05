//! One blend: the parents' nominals on one grid (retimed), their convex combination, the
//! nonlinear run, the recorded episode with its provenance and its tube (DESIGN.md §2.3).

use std::collections::HashSet;

use playsafe_dataset::SourceKind;
use playsafe_flat::blend::{blend, retime};
use playsafe_flat::Nominal;
use playsafe_plants::rollout::{rollout, Drive, StopAt};

use crate::format::CertSource;
use crate::record::{self, Provenance};
use crate::tube::Certifier;

use super::targets::{start_of, Scale, Target};
use super::{Blend, BlendOptions, Parent, BLEND_NAME};

/// A parent set as a key: the same set gives the same blend, so it is tried once.
pub(super) type SetKey = Vec<(usize, u64)>;

fn key(set: &[(usize, f64)]) -> SetKey {
    set.iter().map(|&(i, w)| (i, w.to_bits())).collect()
}

/// Tries `target`'s parent sets in order, skipping those `tried` before, until one blend is
/// valid (at most 3 reach the tube SDP): forms, runs, records and tubes it (episode `id`).
/// Returns the valid blend, or the last one tried with its reason (`None` if every set was
/// tried before), and the sets it tried.
pub(super) fn form(
    certifier: &Certifier,
    pool: &[Parent],
    target: Target,
    id: u64,
    blend_file: &str,
    opts: &BlendOptions,
    tried: &HashSet<SetKey>,
) -> (Option<Blend>, Vec<SetKey>) {
    let mut tubed = 0;
    let mut last: Option<Blend> = None;
    let mut now = Vec::new();
    for parents in &target.sets {
        let k = key(parents);
        if tried.contains(&k) {
            continue;
        }
        now.push(k);
        let b = try_set(
            certifier,
            pool,
            &target.point,
            parents,
            id,
            blend_file,
            opts,
            &mut tubed,
        );
        if b.tube.is_ok() || tubed >= 3 {
            return (Some(b), now);
        }
        last = Some(b);
    }
    (last, now)
}

/// One parent set's blend for `target` (see [`form`]); `tubed` counts the tube SDPs run.
#[allow(clippy::too_many_arguments)]
pub(super) fn try_set(
    certifier: &Certifier,
    pool: &[Parent],
    target: &[f64],
    parents: &[(usize, f64)],
    id: u64,
    blend_file: &str,
    opts: &BlendOptions,
    tubed: &mut usize,
) -> Blend {
    let scenario = certifier.scenario;
    let scale = Scale::of(scenario);
    let mut d = start_of(pool, parents);
    if scale.disk.is_none() {
        for ((x, lo), hi) in d.iter_mut().zip(&scale.lower).zip(&scale.upper) {
            *x = x.clamp(*lo, *hi);
        }
    }
    let mut out = Blend {
        target: target.to_vec(),
        d: d.clone(),
        parents: parents.to_vec(),
        episode: None,
        tube: Err(String::new()),
    };
    if !scale.contains(&d) {
        out.tube = Err(format!("its start {d:?} lies outside Init"));
        return out;
    }
    let nominal = match blended_nominal(certifier, pool, parents, opts) {
        Ok(n) => n,
        Err(e) => {
            out.tube = Err(e);
            return out;
        }
    };
    let run = match rollout(
        scenario,
        &d,
        Drive::Core(&nominal.omega),
        opts.max_step,
        StopAt::InputsEnd,
    ) {
        Ok(run) => run,
        Err(e) => {
            out.tube = Err(format!("nonlinear run: {e}"));
            return out;
        }
    };
    if let Err(e) = run.is_valid(scenario) {
        out.tube = Err(format!("nonlinear run: {e}"));
        return out;
    }
    let settings = serde_json::json!({
        "program": "playsafe certify --blend",
        "blend": {
            "parents": parents.iter().map(|&(i, w)| {
                let s = &pool[i].candidate.source;
                serde_json::json!({
                    "file": s.file,
                    "sha256": s.sha256,
                    "episode": s.episode,
                    "kind": s.kind,
                    "name": s.name,
                    "offset": pool[i].candidate.d,
                    "steps": pool[i].candidate.nominal.steps(),
                    "weight": w,
                })
            }).collect::<Vec<_>>(),
            "target_offset": target,
            "steps": nominal.steps(),
            "retime": {
                "smoothing": opts.retime.spline.smoothing,
                "knot_spacing": opts.retime.spline.knot_spacing,
                "tracking_poles": [-opts.retime.tracking.slowest, -opts.retime.tracking.fastest],
            },
            "rule": "the convex combination of the parents' held core inputs, each shorter parent first retimed along its own path to the longest one's length (DESIGN.md §2.3)",
        },
        "tracking_error": run.tracking_error(&nominal.q),
        "rk4_step": scenario.h / playsafe_plants::sim::substeps(scenario.h, opts.max_step) as f64,
    });
    let episode = record::episode(
        scenario,
        &run,
        id,
        &d,
        Provenance {
            source: SourceKind::External,
            name: BLEND_NAME,
            settings,
        },
    );
    let source = CertSource {
        file: blend_file.to_string(),
        sha256: String::new(),
        episode: id,
        kind: SourceKind::External.to_string(),
        name: BLEND_NAME.to_string(),
    };
    *tubed += 1;
    out.tube = certifier.tube(&episode, source).map_err(|r| r.reason);
    out.episode = Some(episode);
    out
}

/// The parents' nominals on one grid — the longest parent's length (at most `T_max / h`
/// steps), each shorter one retimed along its own path, a longer one cut — and their convex
/// combination.
fn blended_nominal(
    certifier: &Certifier,
    pool: &[Parent],
    parents: &[(usize, f64)],
    opts: &BlendOptions,
) -> Result<Nominal, String> {
    let scenario = certifier.scenario;
    let cap = (scenario.t_max / scenario.h + 1e-9).floor() as usize;
    let steps = parents
        .iter()
        .map(|&(i, _)| pool[i].candidate.nominal.steps())
        .max()
        .unwrap_or(0)
        .min(cap);
    let on_grid: Vec<Nominal> = parents
        .iter()
        .map(|&(i, _)| {
            let n = &pool[i].candidate.nominal;
            if n.steps() >= steps {
                Ok(Nominal {
                    h: n.h,
                    q: n.q[..=steps].to_vec(),
                    omega: n.omega[..steps].to_vec(),
                })
            } else {
                retime(&certifier.core, n, steps, &opts.retime).map_err(|e| e.to_string())
            }
        })
        .collect::<Result<_, String>>()?;
    let parts: Vec<(f64, &Nominal)> = parents.iter().map(|p| p.1).zip(on_grid.iter()).collect();
    blend(&parts).map_err(|e| e.to_string())
}
