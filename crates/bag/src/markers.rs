//! Episode markers (`playsafe import --bag … --episodes-from TOPIC`): a topic on which the
//! operator's station says when an episode starts and when it stops, as a teleoperation rig
//! records it next to the robot's poses.
//!
//! Read: `std_msgs/msg/Bool` (`true` starts, `false` stops), `std_msgs/msg/String` and JSON
//! `{"data": …}` with a bool or one of the words `start`, `begin`, `on`, `engage`, `engaged`
//! (start) or `stop`, `end`, `off`, `disengage`, `disengaged` (stop), in any case. A marker's
//! time is its MCAP log time: the recorder's clock, which every topic of a bag shares (header
//! stamps are the publishers' clocks, and a marker message seldom has a header).
//!
//! A start while an episode runs, or a stop while none runs, changes nothing (a button that
//! bounces); an episode still running at the end of the bag runs to its end.

use std::collections::HashMap;
use std::path::Path;

use playsafe_dataset::ReadLimits;

use crate::cdr::{self, Value};
use crate::read::{definitions, walk_topic, TopicMessage};
use crate::ros2msg::Definitions;
use crate::BagError;

/// The most markers a topic may hold (a start and a stop a second for over a week).
pub const MAX_MARKERS: usize = 1 << 20;

/// One start or stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Marker {
    /// Its MCAP log time (ns).
    pub log_time: u64,
    /// Its message's index on the topic (from 0).
    pub index: u64,
    /// `true`: an episode starts; `false`: it stops.
    pub start: bool,
}

/// One episode: from a start's log time to the next stop's (`None`: the end of the bag).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Episode {
    /// The start's log time (ns).
    pub from: u64,
    /// The stop's log time (ns), if a stop came.
    pub to: Option<u64>,
    /// The start's and the stop's message index on the marker topic.
    pub markers: (u64, Option<u64>),
}

impl Episode {
    /// Whether a message logged at `log_time` lies in the episode (start and stop included).
    pub fn holds(&self, log_time: u64) -> bool {
        log_time >= self.from && self.to.is_none_or(|to| log_time <= to)
    }
}

const STARTS: [&str; 5] = ["start", "begin", "on", "engage", "engaged"];
const STOPS: [&str; 5] = ["stop", "end", "off", "disengage", "disengaged"];

/// The marker a word or bool says, or why it says none.
fn meaning(v: &Value) -> Result<bool, String> {
    match v {
        Value::Bool(b) => Ok(*b),
        Value::Str(s) => {
            let w = s.trim().to_ascii_lowercase();
            if STARTS.contains(&w.as_str()) {
                Ok(true)
            } else if STOPS.contains(&w.as_str()) {
                Ok(false)
            } else {
                Err(format!(
                    "data = {s:?} is not a marker: a start is one of {}, a stop one of {}",
                    STARTS.join(", "),
                    STOPS.join(", ")
                ))
            }
        }
        other => Err(format!("data = {other:?} is neither a bool nor a word")),
    }
}

fn json_data(data: &[u8]) -> Result<Value, String> {
    let v: serde_json::Value =
        serde_json::from_slice(data).map_err(|e| format!("not JSON: {e}"))?;
    match v.get("data") {
        Some(serde_json::Value::Bool(b)) => Ok(Value::Bool(*b)),
        Some(serde_json::Value::String(s)) => Ok(Value::Str(s.clone())),
        Some(other) => Err(format!("data = {other} is neither a bool nor a word")),
        None => Err("no field data".into()),
    }
}

/// The markers of `topic_name`, in file order; their log times must not decrease. Errors name
/// the file, the topic, the message index and the field.
pub fn read_markers(
    path: &Path,
    topic_name: &str,
    limits: &ReadLimits,
    recover: bool,
) -> Result<(Vec<Marker>, Option<String>), BagError> {
    let mut defs: HashMap<(usize, u16), Definitions> = HashMap::new();
    let mut out: Vec<Marker> = Vec::new();
    let walked = walk_topic(path, topic_name, limits, recover, |m| {
        let TopicMessage {
            file_index: f,
            index: here,
            log_time,
            data,
            schema,
            schema_id,
            schema_encoding,
            schema_text: text,
            encoding,
        } = *m;
        let marker_error = |why: String| BagError::Pose {
            schema: schema.to_string(),
            why,
        };
        let value = match (schema_encoding, encoding) {
                ("ros2msg", "cdr") if schema == "std_msgs/msg/Bool" || schema == "std_msgs/msg/String" => {
                    let d = definitions(&mut defs, (f, schema_id), schema, text)?;
                    let v = cdr::decode(d, data)?;
                    v.field("data")
                        .cloned()
                        .ok_or_else(|| marker_error("no field data".into()))?
                }
                (_, "json") => json_data(data).map_err(marker_error)?,
                _ => {
                    return Err(marker_error(format!(
                        "not a marker type (schema encoding {schema_encoding:?}, message encoding {encoding:?}): episode markers are std_msgs/msg/Bool or std_msgs/msg/String in CDR, or JSON with a data field"
                    )))
                }
            };
        let start = meaning(&value).map_err(marker_error)?;
        if let Some(prev) = out.last() {
            if log_time < prev.log_time {
                return Err(marker_error(format!(
                        "its log time {} ns is before the previous marker's {} ns (message {}): log times must not decrease",
                        log_time, prev.log_time, prev.index
                    )));
            }
        }
        if out.len() >= MAX_MARKERS {
            return Err(marker_error(format!(
                "more than {MAX_MARKERS} markers on the topic, the most one read keeps"
            )));
        }
        out.push(Marker {
            log_time,
            index: here,
            start,
        });
        Ok(())
    });
    let (_, damage) = walked?;
    Ok((out, damage))
}

/// The episodes the markers say (module docs: repeated starts or stops change nothing).
pub fn episodes(markers: &[Marker]) -> Vec<Episode> {
    let mut out: Vec<Episode> = Vec::new();
    let mut open: Option<&Marker> = None;
    for m in markers {
        match (open, m.start) {
            (None, true) => open = Some(m),
            (Some(s), false) => {
                out.push(Episode {
                    from: s.log_time,
                    to: Some(m.log_time),
                    markers: (s.index, Some(m.index)),
                });
                open = None;
            }
            _ => {}
        }
    }
    if let Some(s) = open {
        out.push(Episode {
            from: s.log_time,
            to: None,
            markers: (s.index, None),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn m(t: u64, start: bool) -> Marker {
        Marker {
            log_time: t,
            index: t,
            start,
        }
    }

    #[test]
    fn starts_and_stops_make_episodes_and_bounces_change_nothing() {
        let e = episodes(&[
            m(1, false),
            m(2, true),
            m(3, true),
            m(5, false),
            m(6, false),
            m(8, true),
        ]);
        assert_eq!(
            e,
            vec![
                Episode {
                    from: 2,
                    to: Some(5),
                    markers: (2, Some(5))
                },
                Episode {
                    from: 8,
                    to: None,
                    markers: (8, None)
                },
            ]
        );
        assert!(e[0].holds(2) && e[0].holds(5) && !e[0].holds(6) && !e[0].holds(1));
        assert!(e[1].holds(u64::MAX));
        assert!(episodes(&[]).is_empty());
    }

    #[test]
    fn words_and_bools_mean_what_they_say() {
        for (v, want) in [
            (Value::Bool(true), Ok(true)),
            (Value::Str(" Start\n".into()), Ok(true)),
            (Value::Str("ENGAGED".into()), Ok(true)),
            (Value::Str("off".into()), Ok(false)),
        ] {
            assert_eq!(meaning(&v), want);
        }
        assert!(meaning(&Value::Str("t = 3 s".into()))
            .unwrap_err()
            .contains("not a marker"));
        assert!(meaning(&Value::Int(1)).is_err());
        assert_eq!(
            json_data(br#"{"data": "stop"}"#),
            Ok(Value::Str("stop".into()))
        );
        assert!(json_data(br#"{"data": 3}"#)
            .unwrap_err()
            .contains("neither"));
        assert!(json_data(b"{").unwrap_err().contains("not JSON"));
    }

    /// A bag with `/engaged` (Bool, CDR) and `/mode` (JSON) markers and `/chatter` (String).
    fn bag(marks: &[(u64, bool)], chatter: &str) -> tempfile::NamedTempFile {
        let file = tempfile::NamedTempFile::new().unwrap();
        let mut w = mcap::WriteOptions::new()
            .create(std::io::BufWriter::new(file.reopen().unwrap()))
            .unwrap();
        let none = BTreeMap::new();
        let b = w
            .add_schema("std_msgs/msg/Bool", "ros2msg", b"bool data")
            .unwrap();
        let engaged = w.add_channel(b, "/engaged", "cdr", &none).unwrap();
        let mode = w.add_channel(0, "/mode", "json", &none).unwrap();
        let s = w
            .add_schema("std_msgs/msg/String", "ros2msg", b"string data")
            .unwrap();
        let chat = w.add_channel(s, "/chatter", "cdr", &none).unwrap();
        for (i, &(t, start)) in marks.iter().enumerate() {
            let header = |channel_id| mcap::records::MessageHeader {
                channel_id,
                sequence: i as u32,
                log_time: t,
                publish_time: t,
            };
            // XCDR1 little endian: the header, then the bool.
            w.write_to_known_channel(&header(engaged), &[0, 1, 0, 0, u8::from(start)])
                .unwrap();
            let word = if start { "start" } else { "stop" };
            w.write_to_known_channel(&header(mode), format!(r#"{{"data":"{word}"}}"#).as_bytes())
                .unwrap();
            let mut text = crate::cdr::tests::Writer::new(false);
            text.string(chatter);
            w.write_to_known_channel(&header(chat), &text.buf).unwrap();
        }
        w.finish().unwrap();
        file
    }

    #[test]
    fn markers_are_read_from_ros2_and_json_topics() {
        let marks = [(10, true), (20, false), (30, true), (40, false)];
        let f = bag(&marks, "start");
        for topic in ["/engaged", "/mode", "/chatter"] {
            let (got, damage) = read_markers(f.path(), topic, &ReadLimits::DEFAULT, false).unwrap();
            assert!(damage.is_none());
            if topic == "/chatter" {
                assert!(got.iter().all(|m| m.start), "{topic}");
                continue;
            }
            let want: Vec<(u64, bool)> = got.iter().map(|m| (m.log_time, m.start)).collect();
            assert_eq!(want, marks, "{topic}");
            assert_eq!(episodes(&got).len(), 2, "{topic}");
        }
    }

    #[test]
    fn bad_marker_topics_name_the_message_and_the_value() {
        let f = bag(&[(10, true), (20, false)], "t = 3 s");
        let e = read_markers(f.path(), "/chatter", &ReadLimits::DEFAULT, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("topic /chatter, message 0") && e.contains("\"t = 3 s\" is not a marker"),
            "{e}"
        );
        let e = read_markers(f.path(), "/nope", &ReadLimits::DEFAULT, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no messages on topic /nope") && e.contains("/engaged"),
            "{e}"
        );
        // Log times going back.
        let f = bag(&[(10, true), (5, false)], "x");
        let e = read_markers(f.path(), "/engaged", &ReadLimits::DEFAULT, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("message 1") && e.contains("must not decrease"),
            "{e}"
        );
    }
}
