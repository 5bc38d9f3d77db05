//! Robot bags in (issue 24): `playsafe dataset info --bag` lists a bag's topics, and
//! `playsafe import --bag FILE --topic T` turns one topic's poses into the tracks that
//! `playsafe_certify::import` fits nominals to (crate `playsafe-bag` reads the bag).
//!
//! A topic's poses are in the robot's frame; `--origin X,Y[,θ]` says where the scenario's
//! origin lies in that frame and which way its `X` axis points, so a sample at `p` is at
//! `R(−θ)(p − (X, Y))` in the scenario. `--split-gap S` starts a new track wherever two
//! samples are more than `S` seconds apart (one long teleoperation bag, many episodes).

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use nalgebra::DVector;
use playsafe_bag::{read_poses, topics, StampSource};
use playsafe_certify::import::Track;

use crate::display::{num, path as show, safe};
use crate::limits::MAX_IMPORT_SAMPLES;
use crate::Failure;

/// Where the scenario's origin lies in the bag's frame: `(X, Y, θ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Origin(pub [f64; 3]);

impl Origin {
    /// Parses `X,Y` or `X,Y,θ` (θ in radians).
    pub fn parse(s: &str) -> Result<Origin, Failure> {
        let v: Result<Vec<f64>, _> = s.split(',').map(|p| p.trim().parse::<f64>()).collect();
        match v.as_deref() {
            Ok([x, y]) if x.is_finite() && y.is_finite() => Ok(Origin([*x, *y, 0.0])),
            Ok([x, y, t]) if [x, y, t].iter().all(|v| v.is_finite()) => Ok(Origin([*x, *y, *t])),
            _ => Err(Failure::Input(anyhow!(
                "--origin {}: expected X,Y or X,Y,THETA (metres, radians), finite numbers",
                safe(s)
            ))),
        }
    }

    /// The scenario coordinates of a point `p` of the bag's frame.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let [ox, oy, t] = self.0;
        let (s, c) = t.sin_cos();
        let (dx, dy) = (p[0] - ox, p[1] - oy);
        [c * dx + s * dy, -s * dx + c * dy]
    }
}

/// `playsafe dataset info --bag`: each file's topics.
pub fn info(paths: &[PathBuf], recover: bool) -> Result<(), Failure> {
    let limits = crate::limits::read_limits()?;
    let mut bad = 0;
    for (i, path) in paths.iter().enumerate() {
        if i > 0 {
            println!();
        }
        let ts = match topics(path, &limits, recover) {
            Ok((t, damage)) => {
                if let Some(d) = damage {
                    eprintln!(
                        "playsafe: warning: {}: read up to damage: {}",
                        show(path),
                        safe(&d)
                    );
                }
                t
            }
            Err(e) => {
                eprintln!("playsafe: error: {}", safe(&e.to_string()));
                bad += 1;
                continue;
            }
        };
        println!("file       {}", show(path));
        println!("topics     {}", ts.len());
        println!(
            "{:<28} {:<44} {:<10} {:>8} {:>30}  import",
            "topic", "schema", "encoding", "messages", "log time span (s)"
        );
        for t in &ts {
            let span = t
                .span
                .map(|(a, b)| format!("{:.3}–{:.3}", a as f64 * 1e-9, b as f64 * 1e-9))
                .unwrap_or_else(|| "-".into());
            println!(
                "{:<28} {:<44} {:<10} {:>8} {:>30}  {}",
                safe(&t.name),
                safe(&format!("{} ({})", t.schema, t.schema_encoding)),
                safe(&t.message_encoding),
                t.messages,
                span,
                if t.readable { "yes" } else { "-" }
            );
        }
    }
    if bad > 0 {
        return Err(Failure::Input(anyhow!("{bad} file(s) could not be read")));
    }
    Ok(())
}

/// The tracks of one topic of a bag, in the scenario's output coordinates (module docs).
pub fn tracks(
    path: &Path,
    topic: &str,
    child_frame: Option<&str>,
    origin: Origin,
    split_gap: Option<f64>,
    recover: bool,
) -> Result<Vec<Track>, Failure> {
    if let Some(g) = split_gap {
        if !(g.is_finite() && g > 0.0) {
            return Err(Failure::Input(anyhow!(
                "--split-gap {}: must be a positive number of seconds",
                num(g)
            )));
        }
    }
    let limits = crate::limits::read_limits()?;
    let poses = read_poses(
        path,
        topic,
        child_frame,
        &limits,
        MAX_IMPORT_SAMPLES,
        recover,
    )
    .map_err(|e| Failure::Input(anyhow!("{e}")))?;
    let file = path.display().to_string();
    if let Some(d) = &poses.damage {
        eprintln!(
            "playsafe: warning: {}: read up to damage, {} poses before it: {}",
            safe(&file),
            poses.samples.len(),
            safe(d)
        );
    }
    match poses.stamps {
        StampSource::Header => println!(
            "{}: topic {}: times from the header stamps",
            safe(&file),
            safe(topic)
        ),
        StampSource::LogTime => println!(
            "{}: topic {}: times from the MCAP log times",
            safe(&file),
            safe(topic)
        ),
    }
    let mut out: Vec<Track> = Vec::new();
    let mut current: Option<Track> = None;
    let mut first_index = 0;
    let close = |t: Track, first: u64, last: u64| Track {
        label: format!("{file}, topic {topic}, messages {first}–{last}"),
        ..t
    };
    let mut last_index = 0;
    for s in &poses.samples {
        let y = origin.apply([s.pose.x, s.pose.y]);
        let at = format!("message {}", s.index);
        if let Some(t) = &mut current {
            let prev = *t.times.last().expect("a track has a sample");
            let gap = s.t - prev;
            if split_gap.is_some_and(|g| gap > g) {
                out.push(close(
                    current.take().expect("open"),
                    first_index,
                    last_index,
                ));
            } else if !(s.t > prev) {
                return Err(Failure::Input(anyhow!(
                    "{file}: topic {topic}, {at}: time {} s repeats the previous sample's (times must increase strictly within a track)",
                    num(s.t)
                )));
            }
        }
        let t = current.get_or_insert_with(|| {
            first_index = s.index;
            Track {
                label: String::new(),
                input_episode: None,
                times: Vec::new(),
                outputs: Vec::new(),
                whence: Vec::new(),
            }
        });
        t.times.push(s.t);
        t.outputs.push(DVector::from_vec(y.to_vec()));
        t.whence.push(at);
        last_index = s.index;
    }
    if let Some(t) = current {
        out.push(close(t, first_index, last_index));
    }
    if out.is_empty() {
        return Err(Failure::Input(anyhow!("{file}: topic {topic}: no poses")));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_origin_moves_and_turns_the_bag_frame() {
        let o = Origin::parse("1,2,1.5707963267948966")
            .ok()
            .expect("an origin");
        // The point one metre along the bag's y from the origin is on the scenario's X axis.
        let p = o.apply([1.0, 3.0]);
        assert!((p[0] - 1.0).abs() < 1e-12 && p[1].abs() < 1e-12, "{p:?}");
        assert_eq!(
            Origin::parse(" 0.5, -1 ").ok().expect("an origin"),
            Origin([0.5, -1.0, 0.0])
        );
        for bad in ["1", "1,2,3,4", "a,b", "1,NaN", ""] {
            assert!(Origin::parse(bad).is_err(), "{bad}");
        }
    }
}
