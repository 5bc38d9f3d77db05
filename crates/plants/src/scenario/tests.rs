//! Unit tests of scenario discovery ([`Scenario::discover`], [`Scenario::list`]).

use super::*;

/// A fresh empty folder under the system's temporary folder.
fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "playsafe-plants-{tag}-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn discover_finds_the_folders_with_a_scenario_file_by_name() {
    let dir = scratch("discover");
    for name in ["rigid-object-wide", "b", "a-first", "rigid-object"] {
        std::fs::create_dir(dir.join(name)).unwrap();
        std::fs::write(dir.join(name).join("scenario.toml"), "").unwrap();
    }
    // Not scenarios: a folder without scenario.toml, a file, a folder named scenario.toml.
    std::fs::create_dir(dir.join("tools")).unwrap();
    std::fs::write(dir.join("README.md"), "").unwrap();
    std::fs::create_dir_all(dir.join("c").join("scenario.toml")).unwrap();
    assert_eq!(
        Scenario::discover(&dir).unwrap(),
        ["a-first", "b", "rigid-object", "rigid-object-wide"]
    );
    assert_eq!(Scenario::list(&dir), Scenario::discover(&dir).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
    let e = Scenario::discover(&dir).unwrap_err();
    assert!(
        matches!(e, ScenarioError::Io { .. }) && e.to_string().contains("cannot read"),
        "{e}"
    );
    assert!(Scenario::list(&dir).is_empty());
    let empty = scratch("empty");
    assert!(Scenario::discover(&empty).unwrap().is_empty());
    std::fs::remove_dir_all(&empty).unwrap();
}

#[test]
fn discover_lists_the_shipped_scenarios() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    assert_eq!(
        Scenario::discover(&shipped).unwrap(),
        [
            "car-heading",
            "car-sbend",
            "car-wide",
            "corridors",
            "point-mass",
            "point-mass-velocity",
            "quadrotor-2d",
            "quadrotor-velocity",
            "rigid-object",
            "rigid-object-maze",
            "rigid-object-velocity",
            "rigid-object-wide"
        ]
    );
}
