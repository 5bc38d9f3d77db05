//! `playsafe-check CERT… [--datasets DIR | --no-data] [--scenario FILE] [--strict]`: prints
//! `<file>: valid (…)`, `<file>: valid, with caveats: …` (the scenario file or the data could
//! not be compared), `<file>: invalid: …` or `<file>: unreadable: …`; exit 0 if all are valid
//! (1 with caveats under `--strict`), 1 if one is invalid, 2 if one is unreadable.
//!
//! Defaults (DESIGN.md §4.1): the dataset root is the current folder, and the scenario file is
//! `<root>/datasets/<name>/scenario.toml`.
use playsafe_check::{check_file, CheckOptions, ScenarioSource, Verdict};
use std::path::PathBuf;

const USAGE: &str =
    "usage: playsafe-check CERT… [--datasets DIR | --no-data] [--scenario FILE] [--strict]";

fn main() {
    let mut root = Some(PathBuf::from("."));
    let (mut no_data, mut strict, mut scenario) = (false, false, None);
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |flag: &str| {
            args.next().unwrap_or_else(|| {
                eprintln!("{flag} needs a value\n{USAGE}");
                std::process::exit(2);
            })
        };
        match a.as_str() {
            "--datasets" => root = Some(PathBuf::from(value("--datasets"))),
            "--scenario" => scenario = Some(PathBuf::from(value("--scenario"))),
            "--no-data" => no_data = true,
            "--strict" => strict = true,
            "-h" | "--help" => {
                println!("{USAGE}");
                return;
            }
            f if f.starts_with("--") => {
                eprintln!("unknown option {f}\n{USAGE}");
                std::process::exit(2);
            }
            _ => files.push(a),
        }
    }
    if files.is_empty() {
        eprintln!("{USAGE}");
        std::process::exit(2);
    }
    let scenarios = root
        .clone()
        .unwrap_or_else(|| PathBuf::from("."))
        .join("datasets");
    let opts = CheckOptions {
        data_root: if no_data { None } else { root },
        scenario: match scenario {
            Some(f) => ScenarioSource::File(f),
            None => ScenarioSource::Folder(scenarios),
        },
    };
    let mut code = 0;
    for file in files {
        let v = check_file(std::path::Path::new(&file), &opts);
        println!("{file}: {v}");
        code = match v {
            Verdict::Valid(b) if strict && !b.complete() => code.max(1),
            Verdict::Valid(_) => code,
            Verdict::Invalid(_) => code.max(1),
            Verdict::Unreadable(_) => 2,
        };
    }
    std::process::exit(code);
}
