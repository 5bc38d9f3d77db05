//! Robot bags in (issue 24): the fixture `tests/bags/teleop.mcap`, written by the Python writer
//! made for ROS 2 bags (`mcap-ros2-support`, `tests/bags/make_ros2_bags.py`), is listed by
//! `playsafe dataset info --bag`, imported from its `/odom` and its `/tf` topic into
//! rigid-object nominals, certified, found valid by the checker and written out as a Foxglove scene; so is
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

/// `playsafe import` of the two runs of a fixture bag's `topic` into rigid-object, in `dir`
/// with the scenarios of `datasets`: the fixtures' frame (`--origin 3,4,0.5`), one track per
/// run (`--split-gap 1`).
fn import_runs(
    dir: &std::path::Path,
    datasets: &str,
    bag: &std::path::Path,
    topic: &str,
    extra: &[&str],
    out: &str,
) -> Output {
    let mut args = vec![
        "import",
        "--datasets",
        datasets,
        "--scenario",
        "rigid-object",
        "--bag",
        bag.to_str().unwrap(),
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
    playsafe_in(dir, &args)
}

/// Asserts an import succeeded with both runs in Goal.
#[track_caller]
fn two_goals(o: &Output, what: &str) {
    let (so, se) = text(o);
    assert_eq!(code(o), 0, "{what}: {so}{se}");
    assert_eq!(so.matches("outcome goal").count(), 2, "{what}: {so}");
    assert!(!so.contains("not a valid trajectory"), "{what}: {so}");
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
    assert!(out.contains("topics     4"), "{out}");
    let odom = line("/odom ");
    assert!(
        odom.contains("nav_msgs/msg/Odometry (ros2msg)")
            && odom.contains(" 602 ")
            && odom.ends_with("yes"),
        "{odom}"
    );
    assert!(line("/tf ").contains("tf2_msgs/msg/TFMessage") && line("/tf ").ends_with("yes"));
    assert!(line("/chatter ").contains("std_msgs/msg/String") && line("/chatter ").ends_with('-'));
    assert!(
        line("/teleop/engaged ").contains("std_msgs/msg/Bool")
            && line("/teleop/engaged ").contains(" 5 ")
    );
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
    for (topic, encoding) in [("/poses ", "(protobuf)"), ("/poses_json ", "(jsonschema)")] {
        let l = out.lines().find(|l| l.starts_with(topic)).expect(topic);
        assert!(
            l.contains(&format!("foxglove.PosesInFrame {encoding}")) && l.ends_with("yes"),
            "{l}"
        );
    }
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
    let import = |file: &str, topic: &str, extra: &[&str], out: &str| {
        import_runs(dir.path(), ".", &repo().join(file), topic, extra, out)
    };
    // Foxglove's PoseInFrame, protobuf and JSON: the same two runs.
    two_goals(
        &import(FOXGLOVE, "/pose", &[], "rigid-object/external/fox.mcap"),
        "/pose",
    );
    two_goals(
        &import(
            FOXGLOVE,
            "/pose_json",
            &[],
            "rigid-object/external/foxj.mcap",
        ),
        "/pose_json",
    );
    let o = import(BAG, "/odom", &[], "rigid-object/external/odom.mcap");
    two_goals(&o, "/odom");
    let out = text(&o).0;
    assert!(out.contains("times from the header stamps"), "{out}");
    assert!(
        out.contains("messages 0–300") && out.contains("messages 301–601"),
        "{out}"
    );
    // The robot's frame from /tf (the other frame, camera, is 0.1 m off).
    two_goals(
        &import(
            BAG,
            "/tf",
            &["--child-frame", "base_link"],
            "rigid-object/external/tf.mcap",
        ),
        "/tf",
    );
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
    // And back out to the viewer: the certificate as a Foxglove scene, its verdict in it.
    let o = playsafe_in(
        dir.path(),
        &[
            "export-scene",
            "--datasets",
            ".",
            "--cert",
            "c.json",
            "--out",
            "c.scene.mcap",
        ],
    );
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(out.contains("checker: valid"), "{out}");
    let o = playsafe_in(dir.path(), &["dataset", "info", "--bag", "c.scene.mcap"]);
    assert!(
        text(&o).0.contains("foxglove.SceneUpdate"),
        "{}",
        text(&o).0
    );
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
            vec![
                "no messages on topic /imu",
                "/chatter, /odom, /teleop/engaged, /tf",
            ],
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
            vec!["cut.mcap", "--recover"],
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
        // Many poses a message: which one is the robot's must be said, and be there.
        (
            vec![
                "--bag", FOXGLOVE, "--topic", "/poses", "--origin", "3,4,0.5",
            ],
            vec![
                "topic /poses, message 0",
                "holds 2 poses",
                "--pose-index 0..1",
            ],
        ),
        (
            vec![
                "--bag",
                FOXGLOVE,
                "--topic",
                "/poses_json",
                "--pose-index",
                "2",
            ],
            vec![
                "topic /poses_json, message 0",
                "--pose-index 2",
                "holds 2 poses",
            ],
        ),
        (
            vec!["--bag", FOXGLOVE, "--topic", "/pose", "--pose-index", "0"],
            vec!["topic /pose, message 0", "one pose per message"],
        ),
        (
            vec!["--bag", BAG, "--topic", "/odom", "--pose-index", "-1"],
            vec!["--pose-index"],
        ),
        // Markers that are not markers, or not there.
        (
            vec![
                "--bag",
                BAG,
                "--topic",
                "/odom",
                "--episodes-from",
                "/chatter",
            ],
            vec!["topic /chatter, message 0", "\"t = 0 s\" is not a marker"],
        ),
        (
            vec!["--bag", BAG, "--topic", "/odom", "--episodes-from", "/tf"],
            vec!["topic /tf, message 0", "not a marker type"],
        ),
        (
            vec![
                "--bag",
                BAG,
                "--topic",
                "/odom",
                "--episodes-from",
                "/start",
            ],
            vec!["no messages on topic /start"],
        ),
        (
            vec!["--flat-output", "x.csv", "--episodes-from", "/start"],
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

/// One pose of many (`foxglove.PosesInFrame`, protobuf and JSON, `--pose-index`), and episodes
/// from the operator's dead-man switch (`--episodes-from /teleop/engaged`, no `--split-gap`):
/// the runs come out as with `--split-gap`, the second cut at its stop marker.
#[test]
fn one_pose_of_many_and_episode_markers_import() {
    let dir = tempfile::tempdir().unwrap();
    let datasets = repo().join("datasets");
    let datasets = datasets.to_str().unwrap();
    for topic in ["/poses", "/poses_json"] {
        let out = dir.path().join(format!("o{}.mcap", topic.len()));
        let o = import_runs(
            dir.path(),
            datasets,
            &repo().join(FOXGLOVE),
            topic,
            &["--pose-index", "1"],
            out.to_str().unwrap(),
        );
        two_goals(&o, topic);
        // Index 0 is the marker a metre ahead: another path, not the robot's.
        let o = import_runs(
            dir.path(),
            datasets,
            &repo().join(FOXGLOVE),
            topic,
            &["--pose-index", "0"],
            dir.path().join("ahead.mcap").to_str().unwrap(),
        );
        assert_ne!(
            text(&o).0.matches("outcome goal").count(),
            2,
            "{}",
            text(&o).0
        );
    }
    let o = playsafe_in(
        dir.path(),
        &[
            "import",
            "--datasets",
            datasets,
            "--scenario",
            "rigid-object",
            "--bag",
            repo().join(BAG).to_str().unwrap(),
            "--topic",
            "/odom",
            "--origin",
            "3,4,0.5",
            "--episodes-from",
            "/teleop/engaged",
            "--out",
            "m.mcap",
        ],
    );
    two_goals(&o, "--episodes-from");
    let out = text(&o).0;
    assert!(
        out.contains("2 episodes (markers 0–1, markers 2–4), 502 of 602 poses inside them"),
        "{out}"
    );
    assert!(
        out.contains("messages 0–300") && out.contains("messages 301–501"),
        "{out}"
    );
}

/// A rosbag2 directory (what `ros2 bag record` writes) is read as its `.mcap` files; one in
/// SQLite storage is refused with how to convert it.
#[test]
fn a_rosbag2_directory_is_read_as_its_mcap_files() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("teleop");
    std::fs::create_dir(&bag).unwrap();
    std::fs::copy(repo().join(BAG), bag.join("teleop_0.mcap")).unwrap();
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information: {}\n",
    )
    .unwrap();
    let datasets = repo().join("datasets");
    let o = import_runs(
        dir.path(),
        datasets.to_str().unwrap(),
        &bag,
        "/odom",
        &[],
        "o.mcap",
    );
    two_goals(&o, "a bag directory");
    let sqlite = dir.path().join("old");
    std::fs::create_dir(&sqlite).unwrap();
    std::fs::write(sqlite.join("old_0.db3"), b"").unwrap();
    let o = playsafe(&["dataset", "info", "--bag", sqlite.to_str().unwrap()]);
    assert_eq!(code(&o), 2);
    assert!(
        text(&o).1.contains("SQLite") && text(&o).1.contains("ros2 bag convert"),
        "{}",
        text(&o).1
    );
}

/// A copy of the fixture cut short (a recorder killed): refused without --recover (above);
/// with it, read up to the damage with a warning, the first run whole and in Goal, the second
/// cut and recorded as such for `certify` to judge.
#[test]
fn a_bag_cut_short_imports_up_to_the_damage_with_recover() {
    let dir = tempfile::tempdir().unwrap();
    let whole = std::fs::read(repo().join(BAG)).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() * 2 / 3]).unwrap();
    let datasets = repo().join("datasets");
    let o = import_runs(
        dir.path(),
        datasets.to_str().unwrap(),
        &cut,
        "/odom",
        &["--recover"],
        "o.mcap",
    );
    let (so, se) = text(&o);
    assert_eq!(code(&o), 0, "{so}{se}");
    assert!(
        se.contains("warning") && se.contains("read up to damage"),
        "{se}"
    );
    assert!(
        so.contains("messages 0–300") && so.contains("outcome goal"),
        "{so}"
    );
    assert!(dir.path().join("o.mcap").exists());
    let o = playsafe(&[
        "dataset",
        "info",
        "--bag",
        "--recover",
        cut.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o).1);
    assert!(text(&o).1.contains("read up to damage"), "{}", text(&o).1);
}

/// The fixtures made afresh by the Python writers (CI sets PLAYSAFE_PYTHON to a venv's python
/// with `mcap-ros2-support`, `mcap-protobuf-support` and `rosbags`): the same topics, and the
/// poses import into two valid episodes; so does a rosbag2 directory written by `rosbags`.
#[test]
fn a_bag_written_afresh_by_the_python_ros2_writer_imports() {
    let Ok(python) = std::env::var("PLAYSAFE_PYTHON") else {
        eprintln!("SKIPPED: PLAYSAFE_PYTHON is not set (a python with mcap-ros2-support)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let write = |script: &str, out: &std::path::Path| {
        let o = std::process::Command::new(&python)
            .arg(repo().join("tests/bags").join(script))
            .arg(out)
            .output()
            .expect("run the python writer");
        assert!(
            o.status.success(),
            "{script}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    let datasets = repo().join("datasets");
    let datasets = datasets.to_str().unwrap();
    let fox = dir.path().join("foxglove.mcap");
    write("make_foxglove_bags.py", &fox);
    for (topic, extra) in [
        ("/pose", &[][..]),
        ("/pose_json", &[]),
        ("/poses", &["--pose-index", "1"]),
        ("/poses_json", &["--pose-index", "1"]),
    ] {
        let out = dir.path().join(format!("o{}.mcap", topic.len()));
        let o = import_runs(
            dir.path(),
            datasets,
            &fox,
            topic,
            extra,
            out.to_str().unwrap(),
        );
        two_goals(&o, topic);
    }
    // A rosbag2 directory written by `rosbags` (MCAP storage), split by its markers.
    let rosbag = dir.path().join("rosbags");
    write("make_rosbags_bag.py", &rosbag);
    let o = playsafe(&["dataset", "info", "--bag", rosbag.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{}", text(&o).1);
    assert!(
        text(&o).0.contains("files      1 (a rosbag2 directory")
            && text(&o).0.contains("topics     2"),
        "{}",
        text(&o).0
    );
    let o = playsafe_in(
        dir.path(),
        &[
            "import",
            "--datasets",
            datasets,
            "--scenario",
            "rigid-object",
            "--bag",
            rosbag.to_str().unwrap(),
            "--topic",
            "/odom",
            "--origin",
            "3,4,0.5",
            "--episodes-from",
            "/teleop/engaged",
            "--out",
            "rb.mcap",
        ],
    );
    two_goals(&o, "rosbags");
    assert!(
        text(&o)
            .0
            .contains("2 episodes (markers 0–1, markers 2–3), 602 of 602 poses"),
        "{}",
        text(&o).0
    );
    // The ROS 2 bag with lz4 chunks and with uncompressed ones, as other recorders write it.
    for compression in ["lz4", "none"] {
        let bag = dir.path().join(format!("teleop-{compression}.mcap"));
        let o = std::process::Command::new(&python)
            .arg(repo().join("tests/bags/make_ros2_bags.py"))
            .arg(&bag)
            .arg(compression)
            .output()
            .expect("run the python writer");
        assert!(o.status.success(), "{compression}: {}", text(&o).1);
        let out = dir.path().join(format!("o-{compression}.mcap"));
        two_goals(
            &import_runs(
                dir.path(),
                datasets,
                &bag,
                "/odom",
                &[],
                out.to_str().unwrap(),
            ),
            compression,
        );
    }
    let fresh = dir.path().join("teleop.mcap");
    write("make_ros2_bags.py", &fresh);
    let o = playsafe(&["dataset", "info", "--bag", fresh.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{}", text(&o).1);
    assert!(text(&o).0.contains("topics     4"));
    let out = dir.path().join("o.mcap");
    two_goals(
        &import_runs(
            dir.path(),
            datasets,
            &fresh,
            "/odom",
            &[],
            out.to_str().unwrap(),
        ),
        "/odom",
    );
}
