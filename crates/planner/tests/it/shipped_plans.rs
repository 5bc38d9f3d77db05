//! The shipped planner datasets (`datasets/<scenario>/planner/`) are honest and valid: every
//! episode is labelled `planner`, reaches Goal, and passes the independent re-simulation.

use std::path::{Path, PathBuf};

use crate::common::independent_check;
use nalgebra::DVector;
use playsafe_dataset::{read_file, Outcome, SourceKind};
use playsafe_plants::Scenario;

fn datasets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
}

#[test]
fn every_shipped_planner_episode_is_valid() {
    let dir = datasets();
    let mut checked = 0;
    for name in Scenario::list(&dir) {
        let scenario = Scenario::resolve(&name, &dir).unwrap();
        let file = dir.join(&name).join("planner").join(format!("{name}.mcap"));
        let ds = read_file(&file).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(ds.meta.scenario_name, name);
        assert_eq!(
            ds.meta.scenario_toml, scenario.source_text,
            "{name}: recorded with the shipped scenario file"
        );
        assert!(!ds.episodes.is_empty(), "{name}");
        for e in &ds.episodes {
            assert_eq!(e.start.source, SourceKind::Planner);
            assert_eq!(e.end.outcome, Outcome::Goal);
            let d = e
                .start
                .init_offset
                .clone()
                .expect("planner episodes record their start");
            assert!(scenario.init.contains(&d));
            let omega: Vec<DVector<f64>> = e
                .samples
                .iter()
                .filter_map(|s| s.omega.as_ref().map(|w| DVector::from_vec(w.clone())))
                .collect();
            assert_eq!(omega.len() as u64, e.steps());
            let c = independent_check(&scenario, &d, &omega);
            assert!(c.clearance > 0.0 && c.input_margin >= 0.0);
            checked += 1;
        }
    }
    assert!(checked >= 25, "checked {checked} episodes");
}
