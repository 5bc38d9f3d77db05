//! Robot recordings in (issue 24): the pieces that turn a ROS 2 message of a bag into a
//! sampled pose, independent of how the bag is read.
//!
//! * [`ros2msg`] — ROS 2 message definitions (the `ros2msg` schema text of an MCAP channel:
//!   the type's fields and every type it uses), parsed into field lists with every size
//!   capped;
//! * [`cdr`] — the CDR encoding (XCDR1, both byte orders) decoded by those definitions into a
//!   [`cdr::Value`], refusing any count the message's bytes cannot hold before allocating;
//! * [`pose`] — the planar pose `(t, x, y, θ)` of the message types robots record their
//!   motion in: `nav_msgs/msg/Odometry`, `geometry_msgs/msg/PoseStamped`,
//!   `geometry_msgs/msg/PoseWithCovarianceStamped`, `geometry_msgs/msg/TransformStamped`
//!   and the transforms of `tf2_msgs/msg/TFMessage` (by child frame);
//! * [`foxglove`] — Foxglove's `foxglove.PoseInFrame` and `foxglove.PosesInFrame` (one pose
//!   picked) in protobuf (by their published field numbers, with a small capped wire reader)
//!   and in JSON, and schemaless JSON by its position fields;
//! * [`read`] — a bag's topics and one topic's poses, read through the dataset crate's capped
//!   MCAP record walk;
//! * [`rosbag2`] — a rosbag2 bag directory as its MCAP files in split order (every reader
//!   here takes a file or such a directory);
//! * [`markers`] — the start and stop markers of a topic (`std_msgs/msg/Bool`,
//!   `std_msgs/msg/String`, JSON) and the episodes they say.
//!
//! Every error names what it is about (the schema and line; the field and byte offset; the
//! message type and field), so a caller can add the topic and the message index.

pub mod cdr;
pub mod foxglove;
pub mod markers;
pub mod pose;
pub mod read;
pub mod ros2msg;
pub mod rosbag2;

pub use markers::{episodes, read_markers, Episode, Marker};
pub use read::{read_poses, topics, Pick, Sample, StampSource, Topic, TopicPoses};

/// Why a schema or a message cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BagError {
    /// A `ros2msg` schema that does not parse.
    #[error("schema {schema}: {why}")]
    Schema {
        /// The schema's name (`nav_msgs/msg/Odometry`).
        schema: String,
        /// What is wrong, with the line.
        why: String,
    },
    /// A message that does not decode by its schema.
    #[error("{0}")]
    Cdr(#[from] cdr::CdrError),
    /// A bag that cannot be read (not MCAP, damaged, no such topic).
    #[error("{file}: {why}")]
    Bag {
        /// The file.
        file: String,
        /// What is wrong.
        why: String,
    },
    /// A message of a topic that cannot be used.
    #[error("{file}: topic {topic}, message {index}: {error}")]
    Message {
        /// The file.
        file: String,
        /// The topic.
        topic: String,
        /// The message's index on the topic (from 0).
        index: u64,
        /// Why.
        error: Box<BagError>,
    },
    /// A decoded message without the pose its type should carry.
    #[error("{schema}: {why}")]
    Pose {
        /// The message type.
        schema: String,
        /// What is missing or wrong.
        why: String,
    },
}
