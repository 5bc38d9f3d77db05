//! The tests of `read.rs`: bags written by the `mcap` crate, whole, split, damaged and cut.
use super::*;
use crate::cdr::tests::odometry;
use std::collections::BTreeMap;

const STRING_MSG: &str = "string data\n";

/// A bag with `/odom` (Odometry, one message per 0.1 s along x) and `/chatter` (String).
fn bag(stamps: &[(i32, u32)], damage: impl Fn(usize, &mut Vec<u8>)) -> tempfile::NamedTempFile {
    let file = tempfile::NamedTempFile::new().unwrap();
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(8 << 10))
        .create(std::io::BufWriter::new(file.reopen().unwrap()))
        .unwrap();
    let odom_schema = w
        .add_schema(
            "nav_msgs/msg/Odometry",
            "ros2msg",
            crate::ros2msg::tests::ODOMETRY.as_bytes(),
        )
        .unwrap();
    let odom = w
        .add_channel(odom_schema, "/odom", "cdr", &BTreeMap::new())
        .unwrap();
    let s = w
        .add_schema("std_msgs/msg/String", "ros2msg", STRING_MSG.as_bytes())
        .unwrap();
    let chatter = w
        .add_channel(s, "/chatter", "cdr", &BTreeMap::new())
        .unwrap();
    for (i, &(sec, ns)) in stamps.iter().enumerate() {
        let mut data = odometry(
            false,
            (sec, ns),
            [0.1 * i as f64, 0.5, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        );
        damage(i, &mut data);
        let log_time = 1_000_000_000 * (100 + i as u64);
        let header = |channel_id| mcap::records::MessageHeader {
            channel_id,
            sequence: i as u32,
            log_time,
            publish_time: log_time,
        };
        w.write_to_known_channel(&header(odom), &data).unwrap();
        let mut text = crate::cdr::tests::Writer::new(false);
        text.string("hello");
        w.write_to_known_channel(&header(chatter), &text.buf)
            .unwrap();
    }
    w.finish().unwrap();
    file
}

fn stamps(n: usize) -> Vec<(i32, u32)> {
    (0..n)
        .map(|i| (10 + (i / 10) as i32, (i % 10) as u32 * 100_000_000))
        .collect()
}

#[test]
fn a_bag_lists_its_topics_and_reads_the_poses_of_one() {
    let f = bag(&stamps(25), |_, _| {});
    let ts = topics(f.path(), &ReadLimits::DEFAULT, false).unwrap().0;
    assert_eq!(ts.len(), 2);
    assert_eq!(
        (
            ts[0].name.as_str(),
            ts[0].schema.as_str(),
            ts[0].messages,
            ts[0].readable
        ),
        ("/chatter", "std_msgs/msg/String", 25, false)
    );
    assert_eq!(
        (
            ts[1].name.as_str(),
            ts[1].message_encoding.as_str(),
            ts[1].readable
        ),
        ("/odom", "cdr", true)
    );
    assert_eq!(ts[1].span, Some((100_000_000_000, 124_000_000_000)));
    let p = read_poses(
        f.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false,
    )
    .unwrap();
    assert_eq!(p.stamps, StampSource::Header);
    assert_eq!(p.samples.len(), 25);
    let s = &p.samples[13];
    assert_eq!((s.index, s.pose.y), (13, 0.5));
    assert!(
        (s.t - 11.3).abs() < 1e-9 && (s.pose.x - 1.3).abs() < 1e-12,
        "{s:?}"
    );
}

/// A rosbag2 directory split in two files: read in split order as one bag, message
/// indices running on; a second file going back in time is named.
#[test]
fn a_split_bag_directory_reads_as_one_bag() {
    let dir = tempfile::tempdir().unwrap();
    let first = bag(&stamps(25), |_, _| {});
    let later: Vec<(i32, u32)> = (0..5).map(|i| (20 + i, 0)).collect();
    let second = bag(&later, |_, _| {});
    std::fs::copy(first.path(), dir.path().join("run_0.mcap")).unwrap();
    std::fs::copy(second.path(), dir.path().join("run_1.mcap")).unwrap();
    std::fs::write(
        dir.path().join("metadata.yaml"),
        "rosbag2_bagfile_information: {}\n",
    )
    .unwrap();
    let ts = topics(dir.path(), &ReadLimits::DEFAULT, false).unwrap().0;
    let odom = ts.iter().find(|t| t.name == "/odom").unwrap();
    assert_eq!(odom.messages, 30);
    let p = read_poses(
        dir.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false,
    )
    .unwrap();
    assert_eq!(p.samples.len(), 30);
    assert_eq!(p.topic.messages, 30);
    assert_eq!((p.samples[25].index, p.samples[25].t), (25, 20.0));
    // The second file before the first: its first message is out of order.
    std::fs::copy(second.path(), dir.path().join("run_0.mcap")).unwrap();
    std::fs::copy(first.path(), dir.path().join("run_1.mcap")).unwrap();
    let e = read_poses(
        dir.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("run_1.mcap: topic /odom, message 5") && e.contains("must not decrease"),
        "{e}"
    );
}

#[test]
fn bad_bags_name_the_file_topic_message_and_field() {
    let f = bag(&stamps(5), |_, _| {});
    let e = read_poses(
        f.path(),
        "/imu",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("no messages on topic /imu") && e.contains("/chatter, /odom"),
        "{e}"
    );
    let e = read_poses(
        f.path(),
        "/chatter",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("topic /chatter, message 0") && e.contains("not a pose type"),
        "{e}"
    );
    // Stamps going back at message 3.
    let mut st = stamps(5);
    st[3] = (9, 0);
    let f = bag(&st, |_, _| {});
    let e = read_poses(
        f.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("message 3") && e.contains("must not decrease"),
        "{e}"
    );
    // Message 2 cut short: its field and byte.
    let f = bag(&stamps(5), |i, d| {
        if i == 2 {
            d.truncate(40)
        }
    });
    let e = read_poses(
        f.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("message 2") && e.contains("field pose.pose.position"),
        "{e}"
    );
    // A NaN position.
    let f = bag(&stamps(5), |i, d| {
        if i == 1 {
            let at = d.len() - 8 * (36 + 42 + 7);
            d[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        }
    });
    let e = read_poses(
        f.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("message 1") && e.contains("pose.pose.position.x = NaN"),
        "{e}"
    );
    // More poses than the caller keeps.
    let f = bag(&stamps(5), |_, _| {});
    let e = read_poses(
        f.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        3,
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("message 3") && e.contains("more than 3 poses"),
        "{e}"
    );
    // Not MCAP; cut short.
    let junk = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(junk.path(), b"not an mcap file at all").unwrap();
    let e = topics(junk.path(), &ReadLimits::DEFAULT, true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad magic"), "{e}");
    let whole = std::fs::read(f.path()).unwrap();
    std::fs::write(junk.path(), &whole[..whole.len() / 2]).unwrap();
    let e = topics(junk.path(), &ReadLimits::DEFAULT, false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&junk.path().display().to_string()) && e.contains("--recover"),
        "{e}"
    );
}

/// A bag whose writer was killed (cut short: no footer, a chunk cut) is read up to the
/// damage with `recover`, which is reported; without it, it is refused.
#[test]
fn a_bag_cut_short_is_read_up_to_the_damage_when_recovering() {
    let f = bag(&stamps(400), |_, _| {});
    let whole = std::fs::read(f.path()).unwrap();
    let cut = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(cut.path(), &whole[..whole.len() * 3 / 4]).unwrap();
    assert!(read_poses(
        cut.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        false
    )
    .is_err());
    let p = read_poses(
        cut.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        true,
    )
    .unwrap();
    assert!(p.damage.is_some());
    assert!(
        p.samples.len() > 10 && p.samples.len() < 400,
        "{}",
        p.samples.len()
    );
    // Every sample read is one of the whole bag's, in order.
    assert!(p
        .samples
        .iter()
        .enumerate()
        .all(|(i, s)| s.index == i as u64));
    let (ts, damage) = topics(cut.path(), &ReadLimits::DEFAULT, true).unwrap();
    assert!(damage.is_some() && ts.len() == 2);
    // The whole bag: no damage.
    let p = read_poses(
        f.path(),
        "/odom",
        &Pick::default(),
        &ReadLimits::DEFAULT,
        1000,
        true,
    )
    .unwrap();
    assert_eq!((p.damage, p.samples.len()), (None, 400));
}
