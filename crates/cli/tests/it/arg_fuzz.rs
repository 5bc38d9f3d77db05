//! Issue 18: random argument values never make a command panic, abort or exceed 1 GiB.
//!
//! Each case runs the `playsafe` binary with hostile values (0, -1, 1e300, NaN, inf, 1e-300,
//! integers past `u64::MAX`, empty strings, paths that do not exist…) for the numeric and
//! path arguments of one command, under an address-space limit of 1 GiB (`ulimit -v`, so that
//! an allocation the size of a stated count aborts) and a wall-clock limit of 20 s. It must
//! exit 0, 1 or 2 by itself: never by a signal (an abort, 134), never 101 (a panic), never
//! "panicked" on stderr. The commands are chosen to fail fast at argument validation or to
//! do little work (every output goes to a temporary folder); `play`, which serves until
//! stopped, and `demo` are left out.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use proptest::prelude::*;

use crate::common::repo;

/// Hostile counts that parse as integers (so that the command, not clap, sees them).
const INTEGERS: &[&str] = &[
    "0",
    "1",
    "3",
    "1001",
    "1000001",
    "99999999999999",
    "4294967296",
    "18446744073709551615",
];

/// Hostile numbers that parse as floats.
const FLOATS: &[&str] = &[
    "0", "-0", "-1", "1", "3", "0.5", "1e300", "-1e300", "1e-300", "-1e-300", "NaN", "inf", "1e12",
    "0.02", "1e-12",
];

/// Values that parse as neither (clap's errors, exit 2).
const JUNK: &[&str] = &[
    "",
    "-inf",
    "18446744073709551616",
    "0x10",
    "1,2",
    "\u{1b}[2J",
    "1e999999",
];

/// Paths that are not what the argument wants, or do not exist.
const PATHS: &[&str] = &[
    "/nonexistent/x.json",
    "",
    "{tmp}",
    "/dev/null",
    "datasets/rigid-object/external",
    "nonexistent.mcap",
    "certificates/rigid-object.cert.json",
    "certificates/point-mass.sampled.cert.json",
    "datasets/rigid-object/scenario.toml",
];

const LIMIT_KIB: u64 = 1 << 20;
const TIMEOUT: Duration = Duration::from_secs(20);

/// Mostly `of`, sometimes junk.
fn pick(of: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        6 => prop::sample::select(of),
        1 => prop::sample::select(JUNK),
    ]
    .prop_map(str::to_string)
}

fn int() -> impl Strategy<Value = String> {
    pick(INTEGERS)
}

fn float() -> impl Strategy<Value = String> {
    pick(FLOATS)
}

fn path() -> impl Strategy<Value = String> {
    prop::sample::select(PATHS).prop_map(str::to_string)
}

/// One command line; `{tmp}` stands for the case's temporary folder, `{csv}` for a CSV file
/// written there from the case's numbers.
#[derive(Clone, Debug)]
struct Case {
    args: Vec<String>,
    csv: Option<String>,
}

fn case() -> impl Strategy<Value = Case> {
    let (i, f) = (int, float);
    let args = |v: Vec<&str>, rest: Vec<String>| -> Vec<String> {
        v.into_iter().map(str::to_string).chain(rest).collect()
    };
    let substeps = || pick(&["0", "5", "9", "10", "1001", "4294967296"]);
    let validate =
        (path(), i(), substeps(), f(), f(), i()).prop_map(move |(c, a, b, d, e, f)| Case {
            args: args(
                vec!["validate"],
                vec![
                    "--cert".into(),
                    c,
                    "--samples".into(),
                    a,
                    "--substeps".into(),
                    b,
                    "--noise".into(),
                    d,
                    "--disturbance".into(),
                    e,
                    "--seed".into(),
                    f,
                ],
            ),
            csv: None,
        });
    let plan = (
        prop::sample::select(&["--count", "--grid", "--from"][..]),
        i(),
        f(),
        f(),
        f(),
    )
        .prop_map(move |(which, a, b, c, d)| Case {
            args: args(
                vec![
                    "plan",
                    "--scenario",
                    "rigid-object",
                    "--out",
                    "{tmp}/p.mcap",
                    which,
                ],
                vec![
                    a,
                    "--input-fraction".into(),
                    b,
                    "--horizon".into(),
                    c,
                    "--clearance-decay".into(),
                    d,
                ],
            ),
            csv: None,
        });
    let sweep = (i(), i()).prop_map(move |(a, b)| Case {
        args: args(
            vec![
                "plan",
                "--scenario",
                "rigid-object",
                "--out",
                "{tmp}/p.mcap",
                "--input-fraction",
                "2",
            ],
            vec!["--sweep".into(), a, "--references".into(), b],
        ),
        csv: None,
    });
    let simulate = (f(), f(), f(), prop::option::of(f()), f(), f()).prop_map(
        move |(d, u1, u2, step, f1, f2)| Case {
            args: args(
                vec![
                    "simulate",
                    "--scenario",
                    "rigid-object",
                    "--input",
                    "{csv}",
                    "--out",
                    "{tmp}/s.mcap",
                ],
                step.map(|s| vec!["--rk4-step".into(), s])
                    .unwrap_or_default()
                    .into_iter()
                    .chain([format!("--from={f1},{f2}")])
                    .collect(),
            ),
            csv: Some(format!("duration,F1,F2\n{d},{u1},{u2}\n0.1,1,0\n")),
        },
    );
    let import = (f(), f(), f(), f(), prop::option::of(f())).prop_map(
        move |(t, x, smoothing, knots, step)| Case {
            args: args(
                vec![
                    "import",
                    "--scenario",
                    "rigid-object",
                    "--flat-output",
                    "{csv}",
                    "--out",
                    "{tmp}/i.mcap",
                    "--smoothing",
                ],
                [smoothing, "--knot-spacing".into(), knots]
                    .into_iter()
                    .chain(
                        step.map(|s| vec!["--rk4-step".into(), s])
                            .unwrap_or_default(),
                    )
                    .collect(),
            ),
            csv: Some(format!(
                "t,X,Y\n0,0.05,-0.05\n0.02,{x},-0.05\n0.04,0.05,0\n{t},0.05,-0.05\n"
            )),
        },
    );
    let certify = (f(), i(), path(), any::<bool>()).prop_map(move |(a, b, p, until)| Case {
        args: args(
            vec![
                "certify",
                "--scenario",
                "rigid-object",
                "--out",
                "{tmp}/c.json",
            ],
            [
                "--alpha".to_string(),
                a,
                "--budget".into(),
                b,
                "--suggested-out".into(),
                "{tmp}/new.mcap".into(),
                if p.ends_with(".mcap") || p.starts_with("/nonexistent") {
                    p
                } else {
                    "/nonexistent/d.mcap".into()
                },
            ]
            .into_iter()
            .chain(until.then(|| "--until-covered".to_string()))
            .collect(),
        ),
        csv: None,
    });
    let controller = prop::collection::vec(f(), 0..8).prop_map(move |x| Case {
        args: args(
            vec![
                "controller",
                "--cert",
                "certificates/rigid-object.cert.json",
            ],
            vec![format!("--x0={}", x.join(","))],
        ),
        csv: None,
    });
    let bot = (i(), i(), f(), i()).prop_map(move |(p, e, s, seed)| Case {
        args: args(
            vec!["bot", "--url", "ws://127.0.0.1:1/ws"],
            vec![
                "--players".into(),
                p,
                "--episodes".into(),
                e,
                "--speed".into(),
                s,
                "--seed".into(),
                seed,
            ],
        ),
        csv: None,
    });
    let report = (path(), i()).prop_map(move |(c, v)| Case {
        args: args(
            vec!["report", "--out", "{tmp}/r"],
            vec!["--cert".into(), c, "--validate".into(), v],
        ),
        csv: None,
    });
    let files = (
        prop::sample::select(&["dataset info", "scenario show", "check", "merge", "compare"][..]),
        path(),
    )
        .prop_map(move |(cmd, p)| {
            let mut a: Vec<String> = cmd.split(' ').map(str::to_string).collect();
            if matches!(cmd, "merge" | "compare") {
                a.extend(["--scenario".into(), "rigid-object".into()]);
                if cmd == "merge" {
                    a.extend(["--out".into(), "{tmp}/m.json".into()]);
                }
            }
            // Not the whole datasets folder: certifying all of it is not a fast failure.
            a.push(if cmd == "compare" && !p.ends_with(".mcap") {
                "{tmp}".into()
            } else {
                p
            });
            Case { args: a, csv: None }
        });
    prop_oneof![validate, plan, sweep, simulate, import, certify, controller, bot, report, files]
}

/// Runs one case under the limits; returns a description of what went wrong, if anything.
fn run(case: &Case, tmp: &Path) -> Result<(), String> {
    let t = tmp.to_str().unwrap();
    let csv = tmp.join("in.csv");
    if let Some(text) = &case.csv {
        std::fs::write(&csv, text).unwrap();
    }
    let args: Vec<String> = case
        .args
        .iter()
        .map(|a| {
            a.replace("{csv}", csv.to_str().unwrap())
                .replace("{tmp}", t)
        })
        .collect();
    let (out, err) = (tmp.join("stdout"), tmp.join("stderr"));
    let mut child = Command::new("/bin/sh")
        .arg("-c")
        .arg(format!("ulimit -v {LIMIT_KIB} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_playsafe"))
        .args(&args)
        .current_dir(repo())
        .env_remove("PLAYSAFE_DATASETS")
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .expect("run playsafe");
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if started.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("{args:?}: still running after {TIMEOUT:?}"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stderr = std::fs::read_to_string(&err).unwrap_or_default();
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(0..=2), _) if !stderr.contains("panicked") => Ok(()),
        (code, signal) => Err(format!(
            "{args:?}: exit code {code:?}, signal {signal:?}; stderr:\n{stderr}"
        )),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_arguments_never_crash_or_run_away(case in case()) {
        let tmp = tempfile::tempdir().unwrap();
        if let Err(why) = run(&case, tmp.path()) {
            prop_assert!(false, "{}", why);
        }
    }
}

/// A hostile file: random bytes, or a shipped dataset / certificate with bytes flipped,
/// overwritten with digits (hostile sizes and counts) or cut.
fn hostile_bytes(base: &'static str) -> impl Strategy<Value = Vec<u8>> {
    let shipped = std::fs::read(repo().join(base)).expect("a shipped file");
    let len = shipped.len();
    let mutated =
        prop::collection::vec((0..len, any::<u8>(), 0u8..3), 1..12).prop_map(move |edits| {
            let mut b = shipped.clone();
            for (at, byte, how) in edits {
                if at >= b.len() {
                    continue; // cut by an earlier edit
                }
                match how {
                    0 => b[at] = byte,
                    1 => {
                        // A run of nines: a number (a length, a count, a size) made huge.
                        for x in b.iter_mut().skip(at).take(12) {
                            if x.is_ascii_digit() {
                                *x = b'9';
                            }
                        }
                    }
                    _ => b.truncate(at.max(1)),
                }
            }
            b
        });
    prop_oneof![
        1 => prop::collection::vec(any::<u8>(), 0..4096),
        4 => mutated,
    ]
}

/// Which command reads the hostile file, and as what.
fn file_case() -> impl Strategy<Value = (Vec<u8>, &'static str, Vec<&'static str>)> {
    let mcap = "datasets/rigid-object/external/steer-below.mcap";
    let cert = "certificates/point-mass.cert.json";
    let sampled = "certificates/point-mass.sampled.cert.json";
    prop_oneof![
        hostile_bytes(mcap).prop_map(|b| (b, "in.mcap", vec!["dataset", "info", "{file}"])),
        hostile_bytes(mcap).prop_map(|b| (
            b,
            "in.mcap",
            vec![
                "certify",
                "--scenario",
                "rigid-object",
                "{file}",
                "--out",
                "{tmp}/c.json"
            ]
        )),
        hostile_bytes(cert).prop_map(|b| (b, "in.json", vec!["check", "{file}"])),
        hostile_bytes(sampled).prop_map(|b| (b, "in.json", vec!["check", "{file}"])),
        hostile_bytes(cert).prop_map(|b| (
            b,
            "in.json",
            vec![
                "merge",
                "--scenario",
                "point-mass",
                "--out",
                "{tmp}/m.json",
                "{file}"
            ]
        )),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random and damaged input files (datasets, certificates, partial certificates) never
    /// make a command panic, abort, exceed 1 GiB or run past 20 s.
    #[test]
    fn hostile_files_never_crash_or_run_away((bytes, name, args) in file_case()) {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join(name);
        std::fs::write(&file, &bytes).unwrap();
        let args: Vec<String> = args
            .iter()
            .map(|a| a.replace("{file}", file.to_str().unwrap()))
            .collect();
        let case = Case { args, csv: None };
        if let Err(why) = run(&case, tmp.path()) {
            prop_assert!(false, "{}", why);
        }
    }
}
