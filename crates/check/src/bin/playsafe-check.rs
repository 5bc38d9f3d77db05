//! `playsafe-check CERT… [--datasets DIR]`: prints `<file>: valid` or `<file>: invalid: …`;
//! exit 0 if all are valid, 1 if one is invalid, 2 if one is unreadable.
use playsafe_check::{check_file, CheckOptions, Verdict};

fn main() {
    let mut opts = CheckOptions::default();
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--datasets" {
            match args.next() {
                Some(d) => opts.datasets = Some(d.into()),
                None => {
                    eprintln!("--datasets needs a directory");
                    std::process::exit(2);
                }
            }
        } else {
            files.push(a);
        }
    }
    if files.is_empty() {
        eprintln!("usage: playsafe-check CERT… [--datasets DIR]");
        std::process::exit(2);
    }
    let mut code = 0;
    for file in files {
        match check_file(std::path::Path::new(&file), &opts) {
            Verdict::Valid => println!("{file}: valid"),
            Verdict::Invalid(e) => {
                println!("{file}: invalid: {e}");
                code = code.max(1);
            }
            Verdict::Unreadable(e) => {
                println!("{file}: unreadable: {e}");
                code = 2;
            }
        }
    }
    std::process::exit(code);
}
