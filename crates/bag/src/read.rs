//! Reading a bag: the topics of an MCAP file (`playsafe dataset info --bag`) and the poses of
//! one topic (`playsafe import --bag`), through the dataset crate's capped record walk
//! ([`playsafe_dataset::walk_records`]). Every error names the file, and for a message its
//! topic, its index on the topic and the field.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use mcap::records::{op, Record};
use playsafe_dataset::ReadLimits;

use crate::cdr;
use crate::pose::{is_pose_type, poses, Pose};
use crate::ros2msg::Definitions;
use crate::BagError;

/// One topic of a bag.
#[derive(Clone, Debug, PartialEq)]
pub struct Topic {
    /// The topic name (`/odom`).
    pub name: String,
    /// Its schema's name (`nav_msgs/msg/Odometry`), empty without a schema.
    pub schema: String,
    /// The schema encoding (`ros2msg`, `protobuf`, `jsonschema`, …).
    pub schema_encoding: String,
    /// The message encoding (`cdr`, `protobuf`, `json`, …).
    pub message_encoding: String,
    /// Messages on it.
    pub messages: u64,
    /// Log times of its first and last message (ns), if it has messages.
    pub span: Option<(u64, u64)>,
    /// Whether `playsafe import --bag` reads it (a ROS 2 pose type in CDR).
    pub readable: bool,
}

/// Where the times of [`TopicPoses::samples`] come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StampSource {
    /// The messages' header stamps.
    Header,
    /// The MCAP log times (the type has no header).
    LogTime,
}

/// One pose sample of a topic.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Its time (s).
    pub t: f64,
    /// The pose.
    pub pose: Pose,
    /// The message's index on the topic (from 0), for messages.
    pub index: u64,
    /// The message's log time (ns).
    pub log_time: u64,
}

/// The poses of one topic, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicPoses {
    /// The topic.
    pub topic: Topic,
    /// Its samples.
    pub samples: Vec<Sample>,
    /// Where their times come from.
    pub stamps: StampSource,
    /// The damage a recovering read stopped at (`None`: the whole bag was read).
    pub damage: Option<String>,
}

/// The most schema bytes a bag may hold in all (each schema is kept for its channels).
pub const MAX_SCHEMA_BYTES: usize = 64 << 20;

#[derive(Default)]
pub(crate) struct Bag {
    schema_bytes: usize,
    /// By id: name, encoding, data.
    pub(crate) schemas: HashMap<u16, (String, String, Vec<u8>)>,
    /// By id: topic, schema id, message encoding.
    pub(crate) channels: HashMap<u16, (String, u16, String)>,
    counts: HashMap<u16, (u64, u64, u64)>,
}

pub(crate) fn bad(path: &Path, why: String) -> BagError {
    BagError::Bag {
        file: path.display().to_string(),
        why,
    }
}

/// Walks the bag, handing each message record `(channel, log time, data)` to `on_message`;
/// with `recover`, up to damage or a missing footer, which it returns.
pub(crate) fn walk(
    path: &Path,
    limits: &ReadLimits,
    recover: bool,
    mut on_message: impl FnMut(&Bag, u16, u64, &[u8]) -> Result<(), BagError>,
) -> Result<(Bag, Option<String>), BagError> {
    let mut bag = Bag::default();
    // The first error of `on_message`, which stops the walk.
    let mut failure: Option<BagError> = None;
    let end = playsafe_dataset::walk_records(path, limits, recover, |opcode, body, at| {
        if !matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
            return Ok(());
        }
        let record = mcap::parse_record(opcode, body)
            .map_err(|e| format!("the record at byte {at} is malformed: {e}"))?;
        match record {
            Record::Schema { header, data } => {
                bag.schema_bytes = bag.schema_bytes.saturating_add(data.len());
                if bag.schema_bytes > MAX_SCHEMA_BYTES {
                    return Err(format!(
                        "the schema record at byte {at} brings its schemas past {MAX_SCHEMA_BYTES} bytes in all"
                    ));
                }
                bag.schemas
                    .insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                bag.channels
                    .insert(c.id, (c.topic, c.schema_id, c.message_encoding));
            }
            Record::Message { header, data } => {
                let Some(_) = bag.channels.get(&header.channel_id) else {
                    return Err(format!(
                        "the message at byte {at} is on channel {}, which no channel record defines",
                        header.channel_id
                    ));
                };
                let c = bag
                    .counts
                    .entry(header.channel_id)
                    .or_insert((0, u64::MAX, 0));
                c.0 += 1;
                c.1 = c.1.min(header.log_time);
                c.2 = c.2.max(header.log_time);
                if let Err(e) = on_message(&bag, header.channel_id, header.log_time, &data) {
                    failure = Some(e);
                    return Err("stopped".into());
                }
            }
            _ => {}
        }
        Ok(())
    });
    if let Some(e) = failure {
        return Err(e);
    }
    let end = end.map_err(|e| bad(path, e.to_string()))?;
    Ok((bag, end.damage))
}

/// The files of a bag read so far, each with what its walk found.
pub(crate) type Walked = Vec<(PathBuf, Bag)>;

/// Walks every file of the bag at `path` in order ([`crate::rosbag2::files`]: the file, or a
/// rosbag2 directory's), handing each message to `on_message(file, its index, bag so far,
/// channel, log time, data)`; with `recover`, stops at the first damage (later files would
/// leave a hole), which it returns.
pub(crate) fn walk_bag(
    path: &Path,
    limits: &ReadLimits,
    recover: bool,
    mut on_message: impl FnMut(&Path, usize, &Bag, u16, u64, &[u8]) -> Result<(), BagError>,
) -> Result<(Walked, Option<String>), BagError> {
    let files = crate::rosbag2::files(path)?;
    let several = files.len() > 1;
    let mut out = Vec::new();
    for (i, file) in files.into_iter().enumerate() {
        let (bag, damage) = walk(&file, limits, recover, |bag, channel, log_time, data| {
            on_message(&file, i, bag, channel, log_time, data)
        })?;
        let damage = damage.map(|d| {
            if several {
                format!("{}: {d} (the files after it are not read)", file.display())
            } else {
                d
            }
        });
        out.push((file, bag));
        if damage.is_some() {
            return Ok((out, damage));
        }
    }
    Ok((out, None))
}

/// The topics of the files walked, merged by name (counts added, spans joined).
fn merged_topics(walked: &Walked) -> Vec<Topic> {
    let mut out: Vec<Topic> = Vec::new();
    for (_, bag) in walked {
        for &id in bag.channels.keys() {
            let t = topic(bag, id);
            match out.iter_mut().find(|o| o.name == t.name) {
                None => out.push(t),
                Some(o) => {
                    o.messages += t.messages;
                    o.readable &= t.readable;
                    o.span = match (o.span, t.span) {
                        (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
                        (a, b) => a.or(b),
                    };
                }
            }
        }
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

fn topic(bag: &Bag, id: u16) -> Topic {
    let (name, schema_id, message_encoding) = bag.channels[&id].clone();
    let (schema, schema_encoding) = bag
        .schemas
        .get(&schema_id)
        .map(|s| (s.0.clone(), s.1.clone()))
        .unwrap_or_default();
    let (messages, first, last) = bag.counts.get(&id).copied().unwrap_or((0, 0, 0));
    Topic {
        readable: format_of(&schema, &schema_encoding, &message_encoding).is_ok(),
        name,
        schema,
        schema_encoding,
        message_encoding,
        messages,
        span: (messages > 0).then_some((first, last)),
    }
}

/// How the messages of a topic are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    /// ROS 2: `ros2msg` schema, CDR messages.
    Ros2,
    /// Foxglove's `foxglove.PoseInFrame` in protobuf.
    Protobuf,
    /// Foxglove's `foxglove.PosesInFrame` in protobuf.
    PosesProtobuf,
    /// Foxglove's `foxglove.PoseInFrame` or `PosesInFrame` (or any message of their shape) in
    /// JSON.
    Json,
}

/// Which pose of a message is the robot's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Pick<'a> {
    /// In a `tf2_msgs/msg/TFMessage`, the transforms of this child frame.
    pub child_frame: Option<&'a str>,
    /// In a `foxglove.PosesInFrame`, the pose at this index (`None`: a message must hold one).
    pub pose_index: Option<usize>,
}

/// The reader of a topic's messages, or why there is none.
fn format_of(
    schema: &str,
    schema_encoding: &str,
    message_encoding: &str,
) -> Result<Format, String> {
    match (schema_encoding, message_encoding) {
        ("ros2msg", "cdr") if is_pose_type(schema) => Ok(Format::Ros2),
        ("protobuf", "protobuf") if schema == crate::foxglove::POSE_IN_FRAME => Ok(Format::Protobuf),
        ("protobuf", "protobuf") if schema == crate::foxglove::POSES_IN_FRAME => {
            Ok(Format::PosesProtobuf)
        }
        (_, "json")
            if schema == crate::foxglove::POSE_IN_FRAME
                || schema == crate::foxglove::POSES_IN_FRAME
                || schema.is_empty() =>
        {
            Ok(Format::Json)
        }
        ("ros2msg", "cdr") => Err(format!(
            "{schema}: not a pose type: playsafe reads {} and tf2_msgs/msg/TFMessage",
            crate::pose::POSE_TYPES.iter().map(|t| t.0).collect::<Vec<_>>().join(", ")
        )),
        _ => Err(format!(
            "{schema} (schema encoding {schema_encoding:?}, message encoding {message_encoding:?}): playsafe reads ROS 2 pose messages (\"ros2msg\", \"cdr\") and {} and {} in protobuf or JSON",
            crate::foxglove::POSE_IN_FRAME,
            crate::foxglove::POSES_IN_FRAME
        )),
    }
}

/// The parsed `ros2msg` definitions of schema `key` (file index, schema id) of a walk, parsed
/// from `text` at its first message.
pub(crate) fn definitions<'d>(
    defs: &'d mut HashMap<(usize, u16), Definitions>,
    key: (usize, u16),
    schema: &str,
    text: &[u8],
) -> Result<&'d Definitions, BagError> {
    Ok(match defs.entry(key) {
        std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
        std::collections::hash_map::Entry::Vacant(e) => {
            e.insert(Definitions::parse(schema, &String::from_utf8_lossy(text))?)
        }
    })
}

/// One message of the topic [`walk_topic`] reads, with its channel's schema.
#[derive(Clone, Copy)]
pub(crate) struct TopicMessage<'a> {
    /// The index of its file in the bag (schema ids are per file).
    pub file_index: usize,
    /// Its index on the topic (from 0, across the bag's files).
    pub index: u64,
    /// Its MCAP log time (ns).
    pub log_time: u64,
    /// The message bytes.
    pub data: &'a [u8],
    /// The schema's name, id, encoding and text (empty without a schema).
    pub schema: &'a str,
    pub schema_id: u16,
    pub schema_encoding: &'a str,
    pub schema_text: &'a [u8],
    /// The channel's message encoding.
    pub encoding: &'a str,
}

/// Walks the messages of `topic_name` in the bag at `path` ([`walk_bag`]), handing each to
/// `on`; an error of `on` is named by the file, the topic and the message's index
/// ([`BagError::Message`]), and a topic without messages is an error listing the bag's topics.
pub(crate) fn walk_topic(
    path: &Path,
    topic_name: &str,
    limits: &ReadLimits,
    recover: bool,
    mut on: impl FnMut(&TopicMessage<'_>) -> Result<(), BagError>,
) -> Result<(Walked, Option<String>), BagError> {
    let mut index: u64 = 0;
    let walked = walk_bag(
        path,
        limits,
        recover,
        |file, f, bag, channel, log_time, data| {
            let (name, schema_id, encoding) = &bag.channels[&channel];
            if name != topic_name {
                return Ok(());
            }
            let here = index;
            index += 1;
            let (schema, schema_encoding, text) = match bag.schemas.get(schema_id) {
                Some((a, b, c)) => (a.as_str(), b.as_str(), c.as_slice()),
                None => ("", "", &[][..]),
            };
            let m = TopicMessage {
                file_index: f,
                index: here,
                log_time,
                data,
                schema,
                schema_id: *schema_id,
                schema_encoding,
                schema_text: text,
                encoding,
            };
            on(&m).map_err(|error| BagError::Message {
                file: file.display().to_string(),
                topic: topic_name.into(),
                index: here,
                error: Box::new(error),
            })
        },
    );
    let (walked, damage) = walked?;
    if index == 0 {
        return Err(no_topic(&walked, path, topic_name));
    }
    Ok((walked, damage))
}

/// The error of a topic with no messages in the bag, listing the bag's topics.
pub(crate) fn no_topic(walked: &Walked, path: &Path, topic_name: &str) -> BagError {
    let mut names: Vec<String> = walked
        .iter()
        .flat_map(|(_, bag)| bag.channels.values().map(|c| c.0.clone()))
        .collect();
    names.sort();
    names.dedup();
    bad(
        path,
        format!(
            "no messages on topic {topic_name}; its topics: {}",
            if names.is_empty() {
                "none".into()
            } else {
                names.join(", ")
            }
        ),
    )
}

/// The topics of the bag at `path`, by name; with `recover`, of the part before any damage
/// (returned too).
pub fn topics(
    path: &Path,
    limits: &ReadLimits,
    recover: bool,
) -> Result<(Vec<Topic>, Option<String>), BagError> {
    let (walked, damage) = walk_bag(path, limits, recover, |_, _, _, _, _, _| Ok(()))?;
    Ok((merged_topics(&walked), damage))
}

/// The poses of `topic_name` (a ROS 2 pose type in CDR, a Foxglove pose message in protobuf or
/// JSON; for a `tf2_msgs/msg/TFMessage` those of `pick.child_frame`, for a
/// `foxglove.PosesInFrame` the pose at `pick.pose_index`), timed by their header stamps, which must not decrease; at most
/// `max_samples` of them (more is an error, found before they are kept). An error names the
/// file, the topic, the message index and the field. With `recover`, a damaged or unfinished
/// bag is read up to the damage ([`TopicPoses::damage`]).
pub fn read_poses(
    path: &Path,
    topic_name: &str,
    pick: &Pick<'_>,
    limits: &ReadLimits,
    max_samples: usize,
    recover: bool,
) -> Result<TopicPoses, BagError> {
    let mut defs: HashMap<(usize, u16), Definitions> = HashMap::new();
    let mut samples: Vec<Sample> = Vec::new();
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
        let pose_error = |why: String| BagError::Pose {
            schema: schema.to_string(),
            why,
        };
        let format = format_of(schema, schema_encoding, encoding).map_err(|why| {
            pose_error(if schema.is_empty() {
                format!("topic {topic_name} has no schema and is not JSON ({why})")
            } else {
                why
            })
        })?;
        if let (Some(i), Format::Ros2 | Format::Protobuf) = (pick.pose_index, format) {
            return Err(pose_error(format!(
                "--pose-index {i} picks a pose of a {}, but this type has one pose per message",
                crate::foxglove::POSES_IN_FRAME
            )));
        }
        let ps = match format {
            Format::Ros2 => {
                let d = definitions(&mut defs, (f, schema_id), schema, text)?;
                poses(schema, &cdr::decode(d, data)?, pick.child_frame)?
            }
            Format::Protobuf => vec![crate::foxglove::pose_protobuf(data)?],
            Format::PosesProtobuf => {
                vec![crate::foxglove::poses_protobuf(data, pick.pose_index)?]
            }
            Format::Json if schema.is_empty() => {
                vec![crate::foxglove::pose_json_any(data, pick.pose_index)?]
            }
            Format::Json => vec![crate::foxglove::pose_json(data, pick.pose_index)?],
        };
        for pose in ps {
            let t = pose.stamp.unwrap_or(log_time as f64 * 1e-9);
            if let Some(prev) = samples.last() {
                if t < prev.t {
                    return Err(pose_error(format!(
                            "its stamp {t:.9} s is before the previous message's {:.9} s (message {}): stamps must not decrease",
                            prev.t, prev.index
                        )));
                }
            }
            if samples.len() >= max_samples {
                return Err(pose_error(format!(
                    "more than {max_samples} poses on the topic, the most one read keeps"
                )));
            }
            samples.push(Sample {
                t,
                pose,
                index: here,
                log_time,
            });
        }
        Ok(())
    });
    let (walked, damage) = walked?;
    let topic = merged_topics(&walked)
        .into_iter()
        .find(|t| t.name == topic_name)
        .expect("found");
    Ok(TopicPoses {
        topic,
        stamps: if samples.iter().all(|s| s.pose.stamp.is_some()) {
            StampSource::Header
        } else {
            StampSource::LogTime
        },
        samples,
        damage,
    })
}

#[cfg(test)]
mod tests;
