//! Robot bags in (issue 24): the fixture `tests/bags/teleop.mcap`, written by the Python writer
//! made for ROS 2 bags (`mcap-ros2-support`, `tests/bags/make_ros2_bags.py`), is listed by
//! `playsafe dataset info --bag`, imported from its `/odom` and its `/tf` topic into
//! rigid-object nominals, certified and found valid by the checker; so is
//! `tests/bags/foxglove.mcap` (Foxglove's `PoseInFrame` in protobuf and in JSON, written by
//! `mcap-protobuf-support` and `mcap`); bad bags and bad arguments are refused with exit 2,
//! naming the file, topic and message, and write nothing. With `PLAYSAFE_PYTHON` set (CI: a
//! venv with those writers), the fixtures are also made afresh by their scripts and imported.

use std::process::Output;

use crate::common::{playsafe, playsafe_in, repo};

const BAG: &str = "tests/bags/teleop.mcap";
const FOXGLOVE: &str = "tests/bags/foxglove.mcap";

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

#[test]
fn dataset_info_lists_the_topics_of_a_bag() {
    let o = playsafe(&["dataset", "info", "--bag", BAG]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    let line = |topic: &str| {
        out.lines()
            .find(|l| l.starts_with(topic))
            .unwrap_or_else(|| panic!("{topic} in {out}"))
            .to_string()
    };
    assert!(out.contains("topics     3"), "{out}");
    let odom = line("/odom ");
    assert!(
        odom.contains("nav_msgs/msg/Odometry (ros2msg)")
            && odom.contains(" 602 ")
            && odom.ends_with("yes"),
        "{odom}"
    );
    assert!(line("/tf ").contains("tf2_msgs/msg/TFMessage") && line("/tf ").ends_with("yes"));
    assert!(line("/chatter ").contains("std_msgs/msg/String") && line("/chatter ").ends_with('-'));
    assert!(odom.contains("1700000000.000–1700000022.000"), "{odom}");
    let o = playsafe(&["dataset", "info", "--bag", FOXGLOVE]);
    let (out, _) = text(&o);
    assert_eq!(code(&o), 0);
    let pose = out
        .lines()
        .find(|l| l.starts_with("/pose "))
        .expect("/pose");
    assert!(
        pose.contains("foxglove.PoseInFrame (protobuf)") && pose.ends_with("yes"),
        "{pose}"
    );
    let json = out
        .lines()
        .find(|l| l.starts_with("/pose_json "))
        .expect("/pose_json");
    assert!(json.contains(" json ") && json.ends_with("yes"), "{json}");
    // A file that is not MCAP: exit 2, the file named.
    let o = playsafe(&["dataset", "info", "--bag", "README.md"]);
    assert_eq!(code(&o), 2);
    assert!(
        text(&o).1.contains("README.md") && text(&o).1.contains("magic"),
        "{}",
        text(&o).1
    );
}

#[test]
fn a_ros2_bag_imports_certifies_and_checks() {
    // In a dataset folder of its own: the scenario and the imported episodes.
    let dir = tempfile::tempdir().unwrap();
    let scen = dir.path().join("rigid-object");
    std::fs::create_dir_all(scen.join("external")).unwrap();
    std::fs::copy(
        repo().join("datasets/rigid-object/scenario.toml"),
        scen.join("scenario.toml"),
    )
    .unwrap();
    let bag = repo().join(BAG);
    let bag = bag.to_str().unwrap();
    let import = |topic: &str, extra: &[&str], out: &str| {
        let mut args = vec![
            "import",
            "--datasets",
            ".",
            "--scenario",
            "rigid-object",
            "--bag",
            bag,
            "--topic",
            topic,
            "--origin",
            "3,4,0.5",
            "--split-gap",
            "1",
            "--out",
            out,
        ];
        args.extend(extra);
        playsafe_in(dir.path(), &args)
    };
    let import_from = |file: &str, topic: &str, out: &str| {
        let file = repo().join(file);
        playsafe_in(
            dir.path(),
            &[
                "import",
                "--datasets",
                ".",
                "--scenario",
                "rigid-object",
                "--bag",
                file.to_str().unwrap(),
                "--topic",
                topic,
                "--origin",
                "3,4,0.5",
                "--split-gap",
                "1",
                "--out",
                out,
            ],
        )
    };
    // Foxglove's PoseInFrame, protobuf and JSON: the same two runs.
    for (topic, out) in [
        ("/pose", "rigid-object/external/fox.mcap"),
        ("/pose_json", "rigid-object/external/foxj.mcap"),
    ] {
        let o = import_from(FOXGLOVE, topic, out);
        let (so, se) = text(&o);
        assert_eq!(code(&o), 0, "{topic}: {so}{se}");
        assert_eq!(so.matches("outcome goal").count(), 2, "{topic}: {so}");
    }
    let o = import("/odom", &[], "rigid-object/external/odom.mcap");
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(out.contains("times from the header stamps"), "{out}");
    assert!(
        out.contains("messages 0–300") && out.contains("messages 301–601"),
        "{out}"
    );
    assert_eq!(out.matches("outcome goal").count(), 2, "{out}");
    assert!(!out.contains("not a valid trajectory"), "{out}");
    // The robot's frame from /tf (the other frame, camera, is 0.1 m off).
    let o = import(
        "/tf",
        &["--child-frame", "base_link"],
        "rigid-object/external/tf.mcap",
    );
    assert_eq!(code(&o), 0, "{}{}", text(&o).0, text(&o).1);
    assert_eq!(text(&o).0.matches("outcome goal").count(), 2);
    let o = playsafe_in(
        dir.path(),
        &[
            "certify",
            "--datasets",
            ".",
            "--scenario",
            "rigid-object",
            "--out",
            "c.json",
        ],
    );
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(out.contains("100.00%"), "{out}");
    let o = playsafe_in(
        dir.path(),
        &["check", "--datasets", ".", "--strict", "c.json"],
    );
    assert_eq!(code(&o), 0, "{}{}", text(&o).0, text(&o).1);
    assert!(text(&o).0.contains(": valid"), "{}", text(&o).0);
}

#[test]
fn bad_bags_and_arguments_are_refused_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.mcap");
    let out = out.to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["import", "--scenario", "rigid-object", "--out", out];
        args.extend(extra);
        playsafe(&args)
    };
    let truncated = dir.path().join("cut.mcap");
    let whole = std::fs::read(repo().join(BAG)).unwrap();
    std::fs::write(&truncated, &whole[..whole.len() * 2 / 3]).unwrap();
    let cut = truncated.to_str().unwrap();
    for (args, words) in [
        (
            vec!["--bag", BAG, "--topic", "/imu"],
            vec!["no messages on topic /imu", "/chatter, /odom, /tf"],
        ),
        (
            vec!["--bag", BAG, "--topic", "/chatter"],
            vec!["topic /chatter, message 0", "not a pose type"],
        ),
        (
            vec!["--bag", BAG, "--topic", "/tf"],
            vec!["topic /tf, message 0", "child frame"],
        ),
        (
            vec!["--bag", BAG, "--topic", "/odom"],
            vec!["messages 0–601", "outside Init"],
        ),
        (
            vec!["--bag", BAG, "--topic", "/odom", "--origin", "3,x"],
            vec!["--origin 3,x"],
        ),
        (
            vec![
                "--bag",
                BAG,
                "--topic",
                "/odom",
                "--origin",
                "3,4,0.5",
                "--split-gap",
                "-1",
            ],
            vec!["--split-gap -1"],
        ),
        (
            vec!["--bag", cut, "--topic", "/odom", "--origin", "3,4,0.5"],
            vec!["cut.mcap"],
        ),
        (vec!["--bag", BAG], vec!["--topic"]),
        (
            vec!["--bag", BAG, "--topic", "/odom", "--flat-output", "x.csv"],
            vec!["cannot be used with"],
        ),
        (
            vec!["--bag", BAG, "--topic", "/odom", "--episode", "1"],
            vec!["cannot be used with"],
        ),
        (
            vec!["--flat-output", "x.csv", "--topic", "/odom"],
            vec!["--bag"],
        ),
    ] {
        let o = run(&args);
        let (so, se) = text(&o);
        assert_eq!(code(&o), 2, "{args:?}: {so}{se}");
        for w in words {
            assert!(se.contains(w), "{args:?}: {w:?} not in {se}");
        }
        assert!(!std::path::Path::new(out).exists(), "{args:?} wrote {out}");
    }
}

/// The fixture made afresh by the Python writer (CI sets PLAYSAFE_PYTHON to a venv's python
/// with `mcap-ros2-support`): the same topics, and /odom imports into two valid episodes.
#[test]
fn a_bag_written_afresh_by_the_python_ros2_writer_imports() {
    let Ok(python) = std::env::var("PLAYSAFE_PYTHON") else {
        eprintln!("SKIPPED: PLAYSAFE_PYTHON is not set (a python with mcap-ros2-support)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let fox = dir.path().join("foxglove.mcap");
    let o = std::process::Command::new(&python)
        .arg(repo().join("tests/bags/make_foxglove_bags.py"))
        .arg(&fox)
        .output()
        .expect("run the python writer");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for topic in ["/pose", "/pose_json"] {
        let out = dir.path().join(format!("o{}.mcap", topic.len()));
        let o = playsafe(&[
            "import",
            "--scenario",
            "rigid-object",
            "--bag",
            fox.to_str().unwrap(),
            "--topic",
            topic,
            "--origin",
            "3,4,0.5",
            "--split-gap",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        let (so, se) = text(&o);
        assert_eq!(code(&o), 0, "{so}{se}");
        assert_eq!(so.matches("outcome goal").count(), 2, "{topic}: {so}");
    }
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("teleop.mcap");
    let o = std::process::Command::new(&python)
        .arg(repo().join("tests/bags/make_ros2_bags.py"))
        .arg(&fresh)
        .output()
        .expect("run the python writer");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = fresh.to_str().unwrap();
    let o = playsafe(&["dataset", "info", "--bag", f]);
    assert_eq!(code(&o), 0, "{}", text(&o).1);
    assert!(text(&o).0.contains("topics     3"));
    let out = dir.path().join("o.mcap");
    let o = playsafe(&[
        "import",
        "--scenario",
        "rigid-object",
        "--bag",
        f,
        "--topic",
        "/odom",
        "--origin",
        "3,4,0.5",
        "--split-gap",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (so, se) = text(&o);
    assert_eq!(code(&o), 0, "{so}{se}");
    assert_eq!(so.matches("outcome goal").count(), 2, "{so}");
}
