//! Issue 18, item 4 at the command line: the dataset reader's limits come from
//! `PLAYSAFE_MAX_*_BYTES`, a file over one is refused with exit 2 naming the file, the limit
//! and the variable that raises it, and a malformed value is refused naming the variable.

use std::process::Output;

use crate::common::repo;

fn run(env: &[(&str, &str)], args: &[&str]) -> Output {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_playsafe"));
    c.args(args)
        .current_dir(repo())
        .env_remove("PLAYSAFE_DATASETS");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const FILE: &str = "datasets/rigid-object/external/steer-below.mcap";

#[test]
fn dataset_info_and_certify_obey_the_limits_of_the_environment() {
    let o = run(&[], &["dataset", "info", FILE]);
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    for args in [
        vec!["dataset", "info", FILE],
        vec![
            "certify",
            "--scenario",
            "rigid-object",
            FILE,
            "--out",
            "/tmp/x",
        ],
        vec!["compare", "--scenario", "rigid-object", FILE],
    ] {
        let o = run(&[("PLAYSAFE_MAX_EPISODE_BYTES", "4KiB")], &args);
        let e = err(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.contains("steer-below.mcap") && e.contains("PLAYSAFE_MAX_EPISODE_BYTES"),
            "{args:?}: {e}"
        );
    }
    let o = run(
        &[("PLAYSAFE_MAX_FILE_BYTES", "a lot")],
        &["dataset", "info", FILE],
    );
    let e = err(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("PLAYSAFE_MAX_FILE_BYTES") && e.contains("a lot"),
        "{e}"
    );
    // Raised limits read the file as before.
    let o = run(
        &[("PLAYSAFE_MAX_EPISODE_BYTES", "1GiB")],
        &["dataset", "info", FILE],
    );
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
}
