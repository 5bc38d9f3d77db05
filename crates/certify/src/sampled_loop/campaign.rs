//! Campaigns of sampled runs (module `sampled_loop`): the settings `D_run = scale · D`, every
//! family from every initial state in parallel, and their tally.

use super::*;

/// One setting of a campaign: `D_run = scale · D`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    /// The multiple of the certified `D` (1 is the certificate itself).
    pub scale: f64,
    /// `D_run`.
    pub disturbance: f64,
}

impl Setting {
    /// Whether this setting is inside the certificate (`D_run ≤ D`).
    pub fn certified(&self) -> bool {
        self.scale <= 1.0
    }
}

/// The settings of a campaign at `scales` of the certificate's `D`.
pub fn settings(lp: &SampledLoop, scales: &[f64]) -> Vec<Setting> {
    scales
        .iter()
        .map(|&scale| Setting {
            scale,
            disturbance: scale * lp.sampled().disturbance,
        })
        .collect()
}

/// One run of a campaign with where it sits.
#[derive(Clone, Debug, PartialEq)]
pub struct CampaignRun {
    /// Index into the campaign's settings.
    pub setting: usize,
    /// Index into the initial states.
    pub state: usize,
    /// The run.
    pub run: SampledRun,
}

/// Flies every initial state under every family at every setting (rayon), in the order
/// setting, family, state; `progress` is called after each run. The state error is the
/// certificate's `E` throughout, random and adversarial alternating over the runs
/// (`(state + family) % 2`, so that each state meets both kinds); each run's seed is
/// [`run_seed`]`(seed, setting, family, state)`.
pub fn campaign(
    lp: &SampledLoop,
    states: &[(SampleKind, Vec<f64>)],
    settings: &[Setting],
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Vec<CampaignRun> {
    let jobs: Vec<(usize, usize, usize)> = (0..settings.len())
        .flat_map(|s| {
            (0..Family::ALL.len()).flat_map(move |f| (0..states.len()).map(move |i| (s, f, i)))
        })
        .collect();
    jobs.par_iter()
        .map(|&(s, f, i)| {
            let exposure = Exposure {
                family: Family::ALL[f],
                disturbance: settings[s].disturbance,
                noise: if (i + f) % 2 == 0 {
                    NoiseKind::Random
                } else {
                    NoiseKind::Adversarial
                },
                state_error: lp.sampled().state_error,
                seed: run_seed(seed, s, f, i),
            };
            let run = lp.run(&states[i].1, &exposure);
            progress();
            CampaignRun {
                setting: s,
                state: i,
                run,
            }
        })
        .collect()
}

/// The aggregate of one family at one setting.
#[derive(Clone, Debug, PartialEq)]
pub struct Tally {
    /// The family.
    pub family: Family,
    /// Index into the settings.
    pub setting: usize,
    /// Runs.
    pub runs: usize,
    /// Runs with a violation.
    pub violations: usize,
    /// Smallest Goal depth at `t_{k_g}` over the runs that flew to `t_{k_g}` (negative: some
    /// output outside Goal then; `+∞` if none did).
    pub goal_margin: f64,
    /// Smallest clearance to Unsafe over the runs.
    pub unsafe_margin: f64,
    /// Smallest margin of a commanded input.
    pub input_margin: f64,
    /// The largest `‖δ_d‖` applied.
    pub max_disturbance: f64,
    /// Index into the campaign runs of the first failing run, if any.
    pub first_failure: Option<usize>,
}

/// Aggregates a campaign per setting and family (settings outer, families in
/// [`Family::ALL`] order).
pub fn tally(runs: &[CampaignRun], settings: usize) -> Vec<Tally> {
    let mut out = Vec::new();
    for s in 0..settings {
        for family in Family::ALL {
            let mut t = Tally {
                family,
                setting: s,
                runs: 0,
                violations: 0,
                goal_margin: f64::INFINITY,
                unsafe_margin: f64::INFINITY,
                input_margin: f64::INFINITY,
                max_disturbance: 0.0,
                first_failure: None,
            };
            for (i, r) in runs.iter().enumerate() {
                if r.setting != s || r.run.exposure.family != family {
                    continue;
                }
                t.runs += 1;
                if r.run.run.violation.is_some() {
                    t.violations += 1;
                    t.first_failure.get_or_insert(i);
                }
                if let Some(g) = r.run.goal_margin {
                    t.goal_margin = t.goal_margin.min(g);
                }
                t.unsafe_margin = t.unsafe_margin.min(r.run.run.min_clearance);
                t.input_margin = t.input_margin.min(r.run.run.min_input_margin);
                t.max_disturbance = t.max_disturbance.max(r.run.max_disturbance);
            }
            out.push(t);
        }
    }
    out
}
