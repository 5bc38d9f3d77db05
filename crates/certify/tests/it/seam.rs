//! The plant seam on both sides (issue 16): the synthesis' plant kinds
//! (`playsafe_plants::kinds`) and the independent checker's (`playsafe_check::PLANT_KINDS`)
//! are the same kinds, with the same state coordinates and the same certifiable input bounds;
//! and a point mass with a box input bound — certified by the synthesis — is accepted by the
//! checker.

use std::path::{Path, PathBuf};

use playsafe_certify::{certify, CertifyOptions};
use playsafe_plants::kinds::KINDS;
use playsafe_plants::{InputBound, PlantModel, Scenario};

fn repo_path(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

/// A model of every synthesis kind, from the first shipped scenario of that kind.
fn model(kind: &str) -> PlantModel {
    let datasets = repo_path("datasets");
    Scenario::discover(&datasets)
        .unwrap()
        .iter()
        .map(|name| Scenario::resolve(name, &datasets).unwrap().plant)
        .find(|m| m.plant().kind() == kind)
        .unwrap_or_else(|| panic!("no shipped scenario of kind {kind}"))
}

/// Whether the synthesis certifies tubes of `model` under `bound`.
fn certifiable(model: &PlantModel, bound: &InputBound) -> bool {
    matches!(model.seam().input_rule(bound), Ok(r) if r.certifiable())
}

#[test]
fn both_sides_know_the_same_kinds_and_bounds() {
    let synthesis: Vec<&str> = KINDS.iter().map(|k| k.name).collect();
    let checker: Vec<&str> = playsafe_check::PLANT_KINDS.iter().map(|k| k.0).collect();
    assert_eq!(synthesis, checker, "plant kinds");
    let norm = InputBound::Norm { max: 2.0 };
    for &(kind, check_norm, check_box) in playsafe_check::PLANT_KINDS {
        // A box each kind's rules accept when it takes boxes at all: the quadrotor's thrust
        // band is positive, the car's bands contain 0.
        let boxed = match kind {
            "car" => InputBound::Box {
                lower: vec![-1.0, -0.5],
                upper: vec![1.0, 0.5],
            },
            _ => InputBound::Box {
                lower: vec![1.0, -1.0],
                upper: vec![20.0, 1.0],
            },
        };
        let m = model(kind);
        assert_eq!(m.plant().kind(), kind);
        assert_eq!(
            m.plant().state_names(),
            playsafe_check::state_names(kind).unwrap(),
            "{kind}: state coordinates"
        );
        assert_eq!(certifiable(&m, &norm), check_norm, "{kind}: norm bound");
        assert_eq!(certifiable(&m, &boxed), check_box, "{kind}: box bound");
    }
}

/// The disagreement issue 16 found: the point mass with a box bound was certified and planned
/// but refused by the checker. The shipped planner data, certified under the box that contains
/// the shipped norm ball, check valid; a box too tight for the tube is refused.
#[test]
fn a_point_mass_with_a_box_bound_certifies_and_checks() {
    let text = std::fs::read_to_string(repo_path("datasets/point-mass/scenario.toml")).unwrap();
    let norm = "[input]\nkind = \"norm\"\nmax = 2.0\n";
    assert!(text.contains(norm));
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scenario.toml");
    let boxed = "[input]\nkind = \"box\"\nlower = [-2.0, -2.0]\nupper = [2.0, 2.0]\n";
    std::fs::write(&file, text.replace(norm, boxed)).unwrap();
    let s = Scenario::load(&file).unwrap();
    let data = repo_path("datasets/point-mass/planner/point-mass.mcap");
    let out = certify(&s, &[data], &CertifyOptions::default()).unwrap();
    assert!(
        out.certificate.coverage.complete,
        "{:?}",
        out.certificate.coverage
    );
    let opts = playsafe_check::CheckOptions {
        data_root: None,
        scenario: playsafe_check::ScenarioSource::File(file.clone()),
    };
    let cert = serde_json::to_string(&out.certificate).unwrap();
    let v = playsafe_check::check_str(&cert, &opts);
    assert!(matches!(v, playsafe_check::Verdict::Valid(_)), "{v:?}");
    // The same certificate under a box that leaves the nominal no room at one step.
    let mut bad: serde_json::Value = serde_json::from_str(&cert).unwrap();
    let w = bad["trajectories"][0]["omega"][0][0].as_f64().unwrap();
    bad["scenario"]["input"]["upper"][0] = serde_json::json!(w.abs() + 1e-6);
    bad["scenario"]["input"]["lower"][0] = serde_json::json!(-(w.abs() + 1e-6));
    let v = playsafe_check::check_str(&bad.to_string(), &playsafe_check::CheckOptions::default());
    assert!(
        matches!(&v, playsafe_check::Verdict::Invalid(e) if e.contains("input bound exceeded")),
        "{v:?}"
    );
}
