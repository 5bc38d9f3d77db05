//! The writer validates each episode before writing anything, and names the episode, step and
//! field in its errors.

use crate::common::*;
use playsafe_dataset::*;

/// Tries to write `bad` between two good episodes into a real file; checks the error text and
/// that the rejected attempt left no trace in the file.
fn rejected(bad: &Episode) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.mcap");
    let mut w = DatasetWriter::create_new(&path, &meta()).unwrap();
    w.write_episode(&episode(1, 3)).unwrap();
    let err = w
        .write_episode(bad)
        .expect_err("invalid episode must be refused");
    w.write_episode(&episode(2, 2)).unwrap();
    assert_eq!(w.episodes_written(), 2);
    w.finish().unwrap();
    // Nothing of the rejected episode was written: the file equals one written without it.
    let clean = write_bytes(&meta(), &[episode(1, 3), episode(2, 2)]);
    assert_eq!(std::fs::read(&path).unwrap(), clean);
    let msg = err.to_string();
    let prefix = format!("{}: ", path.display());
    assert!(msg.starts_with(&prefix), "{msg}");
    msg[prefix.len()..].to_string()
}

#[test]
fn nan_and_inf_are_refused_with_location() {
    let mut e = episode(5, 10);
    e.samples[7].x[2] = f64::NAN;
    assert_eq!(rejected(&e), "episode 5, step 7: field x[2] is NaN");

    let mut e = episode(5, 10);
    e.samples[3].u.as_mut().unwrap()[1] = f64::INFINITY;
    assert_eq!(rejected(&e), "episode 5, step 3: field u[1] is inf");

    let mut e = episode(5, 10);
    e.samples[0].q[0] = f64::NEG_INFINITY;
    assert_eq!(rejected(&e), "episode 5, step 0: field q[0] is -inf");

    let mut e = episode(5, 10);
    e.samples[10].t = f64::NAN;
    assert_eq!(rejected(&e), "episode 5, step 10: field t is NaN");

    let mut e = episode(5, 10);
    e.start.h = f64::INFINITY;
    assert_eq!(rejected(&e), "episode 5: field h is inf");

    let mut e = episode(5, 10);
    e.start.init_offset = Some(vec![0.0, f64::NAN]);
    assert_eq!(rejected(&e), "episode 5: field init_offset[1] is NaN");
}

#[test]
fn dimension_mismatches_are_refused() {
    let mut e = episode(6, 4);
    e.samples[2].x.pop();
    assert_eq!(
        rejected(&e),
        "episode 6, step 2: field x has length 5, expected n = 6"
    );
    let mut e = episode(6, 4);
    e.samples[1].omega.as_mut().unwrap().push(0.0);
    assert_eq!(
        rejected(&e),
        "episode 6, step 1: field omega has length 3, expected m = 2"
    );
    let mut e = episode(6, 4);
    e.samples[4].y = vec![];
    assert_eq!(
        rejected(&e),
        "episode 6, step 4: field y has length 0, expected m = 2"
    );
    let mut e = episode(6, 4);
    e.start.x0.push(1.0);
    assert_eq!(
        rejected(&e),
        "episode 6: field x0 has length 7, expected n = 6"
    );
    let mut e = episode(6, 4);
    e.start.dims.nq = 5;
    assert_eq!(
        rejected(&e),
        "episode 6, step 0: field q has length 4, expected nq = 5"
    );
}

#[test]
fn bad_steps_are_refused() {
    let mut e = episode(8, 5);
    e.samples.remove(2);
    let msg = rejected(&e);
    assert!(
        msg.starts_with("episode 8, step 3: sample k = 3 follows k = 1, expected k = 2"),
        "{msg}"
    );

    let mut e = episode(8, 5);
    e.samples[0].k = 1;
    let msg = rejected(&e);
    assert!(
        msg.starts_with("episode 8, step 1: sample k = 1 is the episode's first sample"),
        "{msg}"
    );

    let mut e = episode(8, 5);
    e.samples[4].t = 0.25;
    let msg = rejected(&e);
    assert!(
        msg.starts_with("episode 8, step 4: field t = 0.25 but k·h = 4 · 0.05"),
        "{msg}"
    );

    let mut e = episode(8, 5);
    e.samples[5].u = Some(vec![0.0, 0.0]);
    e.samples[5].omega = Some(vec![0.0, 0.0]);
    let msg = rejected(&e);
    assert!(
        msg.starts_with("episode 8: end message follows sample k = 5 which has inputs"),
        "{msg}"
    );

    let mut e = episode(8, 5);
    e.samples[2].u = None;
    let msg = rejected(&e);
    assert!(
        msg.starts_with("episode 8, step 2: field u is null but omega is not"),
        "{msg}"
    );

    let mut e = episode(8, 5);
    e.end.steps = 6;
    let msg = rejected(&e);
    assert!(
        msg.starts_with("episode 8: field steps = 6 but the terminal sample is k = 5"),
        "{msg}"
    );

    let mut e = episode(8, 5);
    e.end.episode = 9;
    let msg = rejected(&e);
    assert!(msg.starts_with("episode 8: field end.episode = 9"), "{msg}");

    let mut e = episode(8, 5);
    e.samples[0].x[1] += 1.0;
    let msg = rejected(&e);
    assert!(
        msg.starts_with(
            "episode 8, step 0: field x[1] = 1.0 differs from the start message's x0[1] = 0.0"
        ),
        "{msg}"
    );

    let mut e = episode(8, 5);
    e.samples.clear();
    let msg = rejected(&e);
    assert!(msg.contains("no samples"), "{msg}");
}

#[test]
fn file_level_rules_are_refused() {
    let msg = rejected(&episode(1, 2));
    assert!(
        msg.starts_with("episode 1: duplicate episode id 1"),
        "{msg}"
    );

    let mut e = episode(4, 2);
    e.start.scenario = "quadrotor-2d".into();
    let msg = rejected(&e);
    assert!(
        msg.starts_with("episode 4: field scenario = \"quadrotor-2d\" but this file is for scenario \"rigid-object\""),
        "{msg}"
    );

    let mut e = episode(4, 2);
    e.start.settings = serde_json::json!("fast");
    assert_eq!(
        rejected(&e),
        "episode 4: field settings is not a JSON object"
    );
}

#[test]
fn stream_writer_names_its_label() {
    let mut w = DatasetWriter::with_label(
        std::io::Cursor::new(Vec::new()),
        &meta(),
        "datasets/rigid-object/planner/a.mcap",
    )
    .unwrap();
    let mut e = episode(3, 20);
    e.samples[17].x[2] = f64::NAN;
    assert_eq!(
        w.write_episode(&e).unwrap_err().to_string(),
        "datasets/rigid-object/planner/a.mcap: episode 3, step 17: field x[2] is NaN"
    );
    let mut w = DatasetWriter::new(std::io::Cursor::new(Vec::new()), &meta()).unwrap();
    let err = w.write_episode(&e).unwrap_err();
    assert_eq!((err.episode, err.step), (Some(3), Some(17)));
    assert!(err.to_string().starts_with("<stream>: "));
}

#[test]
fn create_in_missing_directory_is_an_io_error() {
    let err = DatasetWriter::create_new("/nonexistent/dir/x.mcap", &meta())
        .err()
        .expect("no such directory");
    assert!(matches!(err.kind, ErrorKind::Io(_)));
    assert!(
        err.to_string()
            .starts_with("/nonexistent/dir/x.mcap: I/O error"),
        "{err}"
    );
}
