//! Robot bags in (issue 24): `playsafe dataset info --bag` lists a bag's topics, and
//! `playsafe import --bag FILE --topic T` turns one topic's poses into the tracks that
//! `playsafe_certify::import` fits nominals to (crate `playsafe-bag` reads the bag).
//!
//! A topic's poses are in the robot's frame; `--origin X,Y[,θ]` says where the scenario's
//! origin lies in that frame and which way its `X` axis points, so a sample at `p` is at
//! `R(−θ)(p − (X, Y))` in the scenario. `--split-gap S` starts a new track wherever two
//! samples are more than `S` seconds apart (one long teleoperation bag, many episodes);
//! `--episodes-from TOPIC` keeps the samples between each start and stop marker of `TOPIC`
//! (by log time, [`playsafe_bag::markers`]), one track per episode, split further by
//! `--split-gap` if given.

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use nalgebra::DVector;
use playsafe_bag::{episodes, read_markers, read_poses, topics, Pick, StampSource};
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
        if path.is_dir() {
            let n = playsafe_bag::rosbag2::files(path).map_or(0, |f| f.len());
            println!("files      {n} (a rosbag2 directory, read in split order)");
        }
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

/// What `playsafe import --bag` reads: one topic of a bag, and how (module docs).
pub struct BagTopic<'a> {
    /// The bag.
    pub path: &'a Path,
    /// The pose topic.
    pub topic: &'a str,
    /// Which pose of a message (`--child-frame`, `--pose-index`).
    pub pick: Pick<'a>,
    /// Where the scenario's origin lies in the bag's frame.
    pub origin: Origin,
    /// `--split-gap` (s).
    pub split_gap: Option<f64>,
    /// `--episodes-from`: the topic of start and stop markers.
    pub episodes_from: Option<&'a str>,
    /// `--recover`.
    pub recover: bool,
}

/// The tracks of one topic of a bag, in the scenario's output coordinates (module docs).
pub fn tracks(bag: &BagTopic<'_>) -> Result<Vec<Track>, Failure> {
    let &BagTopic {
        path,
        topic,
        pick,
        origin,
        split_gap,
        episodes_from,
        recover,
    } = bag;
    if let Some(g) = split_gap {
        if !(g.is_finite() && g > 0.0) {
            return Err(Failure::Input(anyhow!(
                "--split-gap {}: must be a positive number of seconds",
                num(g)
            )));
        }
    }
    let limits = crate::limits::read_limits()?;
    let poses = read_poses(path, topic, &pick, &limits, MAX_IMPORT_SAMPLES, recover)
        .map_err(|e| Failure::Input(anyhow!("{e}")))?;
    let file = path.display().to_string();
    // With markers: which episode each sample is in (`None`: between episodes, dropped).
    let episode_of: Option<Vec<Option<usize>>> = match episodes_from {
        None => None,
        Some(marker_topic) => {
            let (markers, damage) = read_markers(path, marker_topic, &limits, recover)
                .map_err(|e| Failure::Input(anyhow!("{e}")))?;
            if let Some(d) = damage {
                eprintln!(
                    "playsafe: warning: {}: markers read up to damage: {}",
                    safe(&file),
                    safe(&d)
                );
            }
            let eps = episodes(&markers);
            if eps.is_empty() {
                return Err(Failure::Input(anyhow!(
                    "{file}: topic {marker_topic}: {} marker(s) and no start: no episode to import",
                    markers.len()
                )));
            }
            let of: Vec<Option<usize>> = poses
                .samples
                .iter()
                .map(|s| eps.iter().position(|e| e.holds(s.log_time)))
                .collect();
            let kept = of.iter().filter(|e| e.is_some()).count();
            println!(
                "{}: topic {}: {} episode{} ({}), {} of {} poses inside them",
                safe(&file),
                safe(marker_topic),
                eps.len(),
                if eps.len() == 1 { "" } else { "s" },
                eps.iter()
                    .map(|e| match e.markers {
                        (a, Some(b)) => format!("markers {a}–{b}"),
                        (a, None) => format!("marker {a} to the end"),
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
                kept,
                poses.samples.len()
            );
            if eps.last().is_some_and(|e| e.to.is_none()) {
                eprintln!(
                    "playsafe: warning: {}: topic {}: the last episode has no stop marker; it runs to the end of the bag",
                    safe(&file),
                    safe(marker_topic)
                );
            }
            Some(of)
        }
    };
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
    let mut last_episode = None;
    for (i, s) in poses.samples.iter().enumerate() {
        let episode = episode_of.as_ref().map(|of| of[i]);
        if episode == Some(None) {
            // Between episodes: dropped, and the track in progress ends.
            if let Some(t) = current.take() {
                out.push(close(t, first_index, last_index));
            }
            continue;
        }
        let y = origin.apply([s.pose.x, s.pose.y]);
        let at = format!("message {}", s.index);
        if let Some(t) = &mut current {
            let prev = *t.times.last().expect("a track has a sample");
            let gap = s.t - prev;
            if episode != last_episode || split_gap.is_some_and(|g| gap > g) {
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
        last_episode = episode;
    }
    if let Some(t) = current {
        out.push(close(t, first_index, last_index));
    }
    if out.is_empty() {
        return Err(Failure::Input(anyhow!(
            "{file}: topic {topic}: no poses{}",
            if episodes_from.is_some() {
                " inside the marked episodes"
            } else {
                ""
            }
        )));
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
