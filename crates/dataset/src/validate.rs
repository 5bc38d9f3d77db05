//! The validity rules of an episode (DESIGN.md §6, `FORMAT.md` "Validity rules"), shared by the
//! writer (which checks a whole [`Episode`] before writing anything) and the reader (which
//! checks message by message as they arrive).

use crate::error::Problem;
use crate::model::{Episode, EpisodeEnd, EpisodeStart, Sample};

/// Relative tolerance of `t_k = k·h`: `|t − k·h| ≤ T_TOL·max(1, |t|)`.
pub const T_TOL: f64 = 1e-9;

/// Describes a non-finite value the way errors print it.
fn non_finite(v: f64) -> &'static str {
    if v.is_nan() {
        "is NaN"
    } else if v > 0.0 {
        "is inf"
    } else {
        "is -inf"
    }
}

/// Checks that every element is finite, naming the first offender as `name[i]`.
pub(crate) fn check_finite(name: &str, v: &[f64]) -> Result<(), Problem> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(Problem::field(format!("{name}[{i}]"), non_finite(v[i]))),
        None => Ok(()),
    }
}

/// Checks length and finiteness of a vector field.
fn check_vec(name: &str, v: &[f64], len: usize, dim: &str) -> Result<(), Problem> {
    if v.len() != len {
        return Err(Problem::field(
            name,
            format!("has length {}, expected {dim} = {len}", v.len()),
        ));
    }
    check_finite(name, v)
}

/// Checks a start message on its own: dims ≥ 1, `h` finite and positive, `x0` of length `n`,
/// finite numbers, `settings` an object, `scenario` not empty.
pub(crate) fn check_start(s: &EpisodeStart) -> Result<(), Problem> {
    let located = |p: Problem| p.in_episode(Some(s.episode));
    if s.scenario.is_empty() {
        return Err(located(Problem::field("scenario", "is empty")));
    }
    for (name, d) in [
        ("dims.n", s.dims.n),
        ("dims.nq", s.dims.nq),
        ("dims.m", s.dims.m),
    ] {
        if d == 0 {
            return Err(located(Problem::field(name, "is 0 (must be at least 1)")));
        }
    }
    if !s.h.is_finite() {
        return Err(located(Problem::field("h", non_finite(s.h))));
    }
    if s.h <= 0.0 {
        return Err(located(Problem::field(
            "h",
            format!("= {:?} (must be positive)", s.h),
        )));
    }
    if !s.settings.is_object() {
        return Err(located(Problem::field("settings", "is not a JSON object")));
    }
    check_vec("x0", &s.x0, s.dims.n, "n").map_err(located)?;
    if let Some(d) = &s.init_offset {
        check_finite("init_offset", d).map_err(located)?;
    }
    Ok(())
}

/// Checks sample `s` of the episode started by `start`, given the `k` expected next and the
/// previous sample (if any). `start` must have passed [`check_start`].
pub(crate) fn check_sample(
    start: &EpisodeStart,
    expected_k: u64,
    prev: Option<&Sample>,
    s: &Sample,
) -> Result<(), Problem> {
    let located = |p: Problem| p.in_episode(Some(start.episode)).at_step(Some(s.k));
    if let Some(p) = prev {
        if p.u.is_none() {
            return Err(located(Problem::order(format!(
                "sample k = {} follows the terminal sample k = {} (u and omega null); \
                 expected the end message",
                s.k, p.k
            ))));
        }
    }
    if s.k != expected_k {
        let after = match prev {
            Some(p) => format!("follows k = {}", p.k),
            None => "is the episode's first sample".to_string(),
        };
        return Err(located(Problem::order(format!(
            "sample k = {} {after}, expected k = {expected_k} (k must run 0, 1, 2, ...)",
            s.k
        ))));
    }
    if !s.t.is_finite() {
        return Err(located(Problem::field("t", non_finite(s.t))));
    }
    // k as f64 is exact below 2^53; beyond that no real episode goes.
    let kh = s.k as f64 * start.h;
    if (s.t - kh).abs() > T_TOL * s.t.abs().max(1.0) {
        return Err(located(Problem::field(
            "t",
            format!(
                "= {:?} but k·h = {} · {:?} = {:?} (must agree to within {T_TOL:e}·max(1, |t|))",
                s.t, s.k, start.h, kh
            ),
        )));
    }
    let d = start.dims;
    check_vec("x", &s.x, d.n, "n").map_err(located)?;
    check_vec("q", &s.q, d.nq, "nq").map_err(located)?;
    check_vec("y", &s.y, d.m, "m").map_err(located)?;
    match (&s.u, &s.omega) {
        (Some(u), Some(w)) => {
            check_vec("u", u, d.m, "m").map_err(located)?;
            check_vec("omega", w, d.m, "m").map_err(located)?;
        }
        (None, None) => {}
        (Some(_), None) => {
            return Err(located(Problem::field(
                "omega",
                "is null but u is not (both are given for k < K, both null at k = K)",
            )))
        }
        (None, Some(_)) => {
            return Err(located(Problem::field(
                "u",
                "is null but omega is not (both are given for k < K, both null at k = K)",
            )))
        }
    }
    if s.k == 0 {
        if let Some(i) = (0..d.n).find(|&i| start.x0[i].to_bits() != s.x[i].to_bits()) {
            return Err(located(Problem::field(
                format!("x[{i}]"),
                format!(
                    "= {:?} differs from the start message's x0[{i}] = {:?}",
                    s.x[i], start.x0[i]
                ),
            )));
        }
    }
    Ok(())
}

/// Checks the end message against the episode's samples (which passed [`check_sample`]).
pub(crate) fn check_end(
    start: &EpisodeStart,
    samples: &[Sample],
    end: &EpisodeEnd,
) -> Result<(), Problem> {
    let located = |p: Problem| p.in_episode(Some(start.episode));
    if end.episode != start.episode {
        return Err(located(Problem::field(
            "end.episode",
            format!(
                "= {} but the start message's episode is {}",
                end.episode, start.episode
            ),
        )));
    }
    let Some(last) = samples.last() else {
        return Err(located(Problem::order(
            "end message but no samples (an episode has at least the sample k = 0)",
        )));
    };
    if last.u.is_some() {
        return Err(located(Problem::order(format!(
            "end message follows sample k = {} which has inputs u and omega; the terminal \
             sample k = K must have u = omega = null",
            last.k
        ))));
    }
    if end.steps != last.k {
        return Err(located(Problem::field(
            "steps",
            format!(
                "= {} but the terminal sample is k = {} (steps must equal K)",
                end.steps, last.k
            ),
        )));
    }
    Ok(())
}

/// Checks a whole episode (what the writer does before writing anything).
pub(crate) fn check_episode(e: &Episode) -> Result<(), Problem> {
    check_start(&e.start)?;
    let mut prev: Option<&Sample> = None;
    for (i, s) in e.samples.iter().enumerate() {
        check_sample(&e.start, i as u64, prev, s)?;
        prev = Some(s);
    }
    check_end(&e.start, &e.samples, &e.end)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Dims, Outcome, SourceKind};

    fn episode(k: u64) -> Episode {
        let h = 0.1;
        let start = EpisodeStart {
            episode: 7,
            scenario: "point-mass".into(),
            source: SourceKind::Planner,
            source_name: "test".into(),
            settings: serde_json::json!({}),
            h,
            dims: Dims { n: 2, nq: 2, m: 1 },
            x0: vec![0.5, -0.0],
            init_offset: Some(vec![0.5]),
        };
        let samples = (0..=k)
            .map(|i| Sample {
                k: i,
                t: i as f64 * h,
                x: if i == 0 {
                    vec![0.5, -0.0]
                } else {
                    vec![1.0, 2.0]
                },
                q: vec![3.0, 4.0],
                y: vec![5.0],
                u: (i < k).then(|| vec![6.0]),
                omega: (i < k).then(|| vec![7.0]),
            })
            .collect();
        Episode {
            start,
            samples,
            end: EpisodeEnd {
                episode: 7,
                outcome: Outcome::Goal,
                steps: k,
            },
        }
    }

    fn err(e: &Episode) -> String {
        let p = check_episode(e).expect_err("should be rejected");
        format!("{:?}/{:?}: {}", p.episode, p.step, p.kind)
    }

    #[test]
    fn valid_episodes_pass() {
        check_episode(&episode(0)).unwrap();
        check_episode(&episode(5)).unwrap();
    }

    #[test]
    fn t_tolerance_is_relative() {
        let mut e = episode(3);
        e.samples[3].t += 2e-10;
        check_episode(&e).unwrap();
        e.samples[3].t += 2e-9;
        assert!(
            err(&e).starts_with("Some(7)/Some(3): field t = 0.3"),
            "{}",
            err(&e)
        );
    }

    #[test]
    fn rejections_name_episode_step_field() {
        let mut e = episode(3);
        e.samples[2].x[1] = f64::NAN;
        assert_eq!(err(&e), "Some(7)/Some(2): field x[1] is NaN");
        let mut e = episode(3);
        e.samples[1].omega.as_mut().unwrap()[0] = f64::NEG_INFINITY;
        assert_eq!(err(&e), "Some(7)/Some(1): field omega[0] is -inf");
        let mut e = episode(3);
        e.samples[1].q.push(1.0);
        assert_eq!(
            err(&e),
            "Some(7)/Some(1): field q has length 3, expected nq = 2"
        );
        let mut e = episode(3);
        e.samples[2].k = 5;
        assert!(err(&e).starts_with("Some(7)/Some(5): sample k = 5 follows k = 1"));
        let mut e = episode(3);
        e.samples[3].u = Some(vec![0.0]);
        assert!(
            err(&e).starts_with("Some(7)/Some(3): field omega is null but u is not"),
            "{}",
            err(&e)
        );
        let mut e = episode(3);
        e.samples[1].u = None;
        e.samples[1].omega = None;
        assert!(
            err(&e).contains("follows the terminal sample k = 1"),
            "{}",
            err(&e)
        );
        let mut e = episode(3);
        e.end.steps = 4;
        assert!(
            err(&e).starts_with("Some(7)/None: field steps = 4"),
            "{}",
            err(&e)
        );
        let mut e = episode(3);
        e.start.x0[1] = 0.0; // +0.0 vs the sample's -0.0: bitwise comparison
        assert!(
            err(&e).starts_with("Some(7)/Some(0): field x[1]"),
            "{}",
            err(&e)
        );
        let mut e = episode(3);
        e.start.init_offset = Some(vec![f64::INFINITY]);
        assert_eq!(err(&e), "Some(7)/None: field init_offset[0] is inf");
        let mut e = episode(3);
        e.start.dims.m = 0;
        assert!(err(&e).contains("dims.m is 0"));
        let mut e = episode(3);
        e.start.h = -0.1;
        assert!(err(&e).contains("field h = -0.1"));
        let mut e = episode(3);
        e.start.settings = serde_json::json!([1]);
        assert!(err(&e).contains("settings is not a JSON object"));
        let mut e = episode(3);
        e.samples.clear();
        assert!(err(&e).contains("no samples"));
        let mut e = episode(3);
        e.end.episode = 8;
        assert!(err(&e).contains("end.episode = 8"));
        let mut e = episode(3);
        e.samples.pop();
        assert!(err(&e).contains("end message follows sample k = 2 which has inputs"));
    }
}
