//! The scenario a dataset embeds against the scenario file it is certified with (issue 18).
//!
//! Every dataset file carries the full text of the scenario file its episodes were recorded
//! with (`scenario_toml`, DESIGN.md §6, FORMAT.md). Certification always uses the scenario
//! file — the certificate embeds that, and the checker compares it with that file — but a
//! recording made under another scenario (an Unsafe set moved, another input bound) deserves
//! a warning, or a refusal under `playsafe certify --strict`.
//!
//! **The comparison rule.** The embedded text is read as a scenario by the same rules as a
//! scenario file ([`Scenario::parse`]), and the two agree when they give the same scenario *as
//! a certificate embeds it* ([`crate::cert_scenario`]: name, plant kind and parameters, `h`,
//! `T_max`, Init, Goal, Unsafe, input bound). So comments, layout, key order, `1` against
//! `1.0` and the free-text description do not count; every number that shapes a proof does,
//! exactly. The first difference is named by its key in the certificate's form
//! (`unsafe[0].radius`), as the checker names the differences it finds.

use std::path::{Path, PathBuf};

use playsafe_dataset::{EpisodeStream, ReadOptions};
use playsafe_plants::Scenario;
use serde_json::Value;

use crate::certificate::cert_scenario;

/// A dataset file whose embedded scenario differs from the scenario file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EmbeddedDiffers {
    /// The dataset file, as given.
    pub file: PathBuf,
    /// The first difference (see [`difference`]).
    pub difference: String,
}

/// How the scenario text `embedded` differs from `scenario` by the module's rule, or `None`
/// when they agree. The answer reads `unsafe[0].radius: the dataset's scenario says 0.35, the
/// scenario file 0.3`, or says that the text does not parse as a scenario.
pub fn difference(scenario: &Scenario, embedded: &str) -> Option<String> {
    if embedded.trim().is_empty() {
        return Some("the dataset embeds no scenario text".into());
    }
    let theirs = match Scenario::parse(embedded, "the embedded scenario") {
        Ok(s) => s,
        Err(e) => return Some(format!("{e}")),
    };
    let (a, b) = (
        serde_json::to_value(cert_scenario(&theirs)).unwrap_or(Value::Null),
        serde_json::to_value(cert_scenario(scenario)).unwrap_or(Value::Null),
    );
    first_difference(&a, &b, "").map(|(key, ours, file)| {
        format!("{key}: the dataset's scenario says {ours}, the scenario file {file}")
    })
}

/// A JSON value for a message: compact, at most about 60 characters.
fn shown(v: Option<&Value>) -> String {
    let Some(v) = v else {
        return "nothing".into();
    };
    let s = v.to_string();
    match s.char_indices().nth(60) {
        Some((i, _)) => format!("{}…", &s[..i]),
        None => s,
    }
}

/// The first key (in the order of the certificate's fields, then by index) where `a` and `b`
/// differ, with both values shown.
fn first_difference(a: &Value, b: &Value, key: &str) -> Option<(String, String, String)> {
    let at = |k: &str| {
        if key.is_empty() {
            k.to_string()
        } else {
            format!("{key}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().collect();
            keys.extend(y.keys().filter(|k| !x.contains_key(*k)));
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(p), Some(q)) => first_difference(p, q, &at(k)),
                (p, q) => Some((at(k), shown(p), shown(q))),
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (p, q))| first_difference(p, q, &format!("{key}[{i}]"))),
        (Value::Array(x), Value::Array(y)) => Some((
            key.to_string(),
            format!("{} entries", x.len()),
            format!("{} entries", y.len()),
        )),
        _ if a == b => None,
        _ => Some((key.to_string(), shown(Some(a)), shown(Some(b)))),
    }
}

/// The scenario text embedded in the dataset file `path`, if it can be read (reading stops
/// as soon as the metadata record is known; the reference writer puts it first).
fn embedded_text(path: &Path) -> Option<String> {
    let mut stream = EpisodeStream::open(path, &ReadOptions::default()).ok()?;
    while stream.meta().is_none() {
        match stream.next() {
            Some(Ok(_)) => {}
            Some(Err(_)) => return None,
            None => break,
        }
    }
    match stream.meta() {
        Some(m) => Some(m.scenario_toml.clone()),
        None => stream.finish().ok().map(|s| s.meta.scenario_toml),
    }
}

/// The files among `files` whose embedded scenario differs from `scenario`, in order, with the
/// first difference each. A file that cannot be read is left out: certifying it reports why.
pub fn embedded_differences(scenario: &Scenario, files: &[PathBuf]) -> Vec<EmbeddedDiffers> {
    files
        .iter()
        .filter_map(|f| {
            let text = embedded_text(f)?;
            difference(scenario, &text).map(|difference| EmbeddedDiffers {
                file: f.clone(),
                difference,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> Scenario {
        let datasets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
        Scenario::resolve(name, &datasets).unwrap()
    }

    #[test]
    fn formatting_comments_and_the_description_do_not_count() {
        let s = shipped("rigid-object");
        assert_eq!(difference(&s, &s.source_text), None);
        let reformatted = format!(
            "# a comment\n\n{}\n",
            s.source_text.replace(" = ", "=").replace("\n", "\n\n")
        );
        assert_eq!(difference(&s, &reformatted), None);
    }

    #[test]
    fn a_changed_number_is_named_by_its_key() {
        let s = shipped("rigid-object");
        let text = serde_json::to_value(crate::cert_scenario(&s)).unwrap();
        let radius = text["unsafe"][0]["radius"].as_f64().expect("a disk");
        let changed = s.source_text.replacen(
            &format!("radius = {radius}"),
            &format!("radius = {}", radius + 0.05),
            1,
        );
        assert_ne!(changed, s.source_text, "the test must change the text");
        let d = difference(&s, &changed).expect("a difference");
        assert!(d.contains(": the dataset's scenario says"), "{d}");
        assert!(d.contains(&format!("the scenario file {radius}")), "{d}");
    }

    #[test]
    fn unreadable_or_empty_text_is_a_difference() {
        let s = shipped("point-mass");
        assert_eq!(
            difference(&s, "").as_deref(),
            Some("the dataset embeds no scenario text")
        );
        let d = difference(&s, "name = [").expect("a difference");
        assert!(d.starts_with("the embedded scenario"), "{d}");
    }

    #[test]
    fn the_shipped_datasets_embed_their_scenario() {
        let datasets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
        for name in Scenario::discover(&datasets).unwrap() {
            let s = shipped(&name);
            let files = playsafe_plants::walk::files_below(&datasets.join(&name), &|p: &Path| {
                p.extension().is_some_and(|x| x == "mcap")
            })
            .unwrap();
            assert!(!files.is_empty(), "{name}");
            assert_eq!(embedded_differences(&s, &files), vec![], "{name}");
        }
    }
}
