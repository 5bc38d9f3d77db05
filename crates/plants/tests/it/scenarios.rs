//! The shipped scenario files load, carry the numbers of DESIGN.md §3, and bad scenario files
//! are rejected with the file, the key and the value.

use std::path::{Path, PathBuf};

use playsafe_plants::{InitDomain, InputBound, PlantModel, Region, Scenario, ScenarioError};

fn datasets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
}

fn shipped(name: &str) -> Scenario {
    Scenario::resolve(name, &datasets()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn all_shipped_scenarios_load() {
    let names = Scenario::list(&datasets());
    for expected in [
        "car-sbend",
        "car-wide",
        "car-heading",
        "corridors",
        "point-mass",
        "point-mass-velocity",
        "quadrotor-2d",
        "quadrotor-velocity",
        "rigid-object",
        "rigid-object-maze",
        "rigid-object-velocity",
        "rigid-object-wide",
    ] {
        assert!(names.contains(&expected.to_string()), "{names:?}");
    }
    for name in names {
        let s = shipped(&name);
        assert_eq!(s.name, name, "the name key matches the folder");
        assert!(!s.description.is_empty());
    }
}

#[test]
fn rigid_object_has_the_paper_numbers() {
    let s = shipped("rigid-object");
    let PlantModel::RigidObject(p) = s.plant else {
        panic!("plant kind")
    };
    assert_eq!((p.a, p.b, p.inertia), (0.25, 0.25, 0.5));
    assert_eq!(s.t_max, 15.0);
    assert_eq!(
        s.init.state(&[0.05, -0.1]).as_slice(),
        &[0.05, 0.0, -0.1, 1.0, 0.0, 0.0]
    );
    assert_eq!(
        s.init.domain,
        InitDomain::Box {
            lower: vec![-0.1, -0.1],
            upper: vec![0.1, 0.1]
        }
    );
    assert_eq!(
        s.goal,
        Region::Disk {
            center: [2.0, 0.0],
            radius: 0.1
        }
    );
    assert_eq!(
        s.unsafe_sets,
        vec![Region::Disk {
            center: [1.0, 1.0],
            radius: 0.3
        }]
    );
    assert_eq!(s.input, InputBound::Norm { max: 2.0 });
    let wide = shipped("rigid-object-wide");
    assert_eq!(
        wide.init.domain,
        InitDomain::Box {
            lower: vec![-0.5, -0.5],
            upper: vec![0.5, 0.5]
        }
    );
}

#[test]
fn quadrotor_starts_in_hover() {
    let s = shipped("quadrotor-2d");
    let PlantModel::Quadrotor2d(p) = s.plant else {
        panic!("plant kind")
    };
    assert_eq!(
        s.init.domain,
        InitDomain::Disk {
            center: vec![0.0, 0.0],
            radius: 0.3
        }
    );
    let x0 = s.init.state(&[0.2, -0.1]);
    // The hover angle and thrust written in the file are the exact equilibrium.
    let a = [-p.drag * p.wind[0], -p.drag * p.wind[1] + p.gravity];
    assert!((x0[2] - (-a[0]).atan2(a[1])).abs() < 1e-15);
    assert!((s.init.extension[0] - p.mass * a[0].hypot(a[1])).abs() < 1e-12);
    let q0 = s.transform().core_state(&x0, &s.init.extension).unwrap();
    assert!(q0.rows(2, 6).amax() < 1e-14, "starts at rest: {q0}");
    assert_eq!(
        s.input,
        InputBound::Box {
            lower: vec![1.962, -10.0],
            upper: vec![19.62, 10.0]
        }
    );
}

#[test]
fn maze_has_ten_obstacles_and_a_narrow_passage() {
    let s = shipped("rigid-object-maze");
    assert!(s.unsafe_sets.len() >= 10);
    // The passage through the first wall: a point in it is clear, by less than 0.13 m.
    let c = s.clearance([0.675, 1.325]);
    assert!(c > 0.0 && c < 0.13, "clearance {c}");
    // Init's centre and the Goal's centre are clear.
    assert!(s.clearance([0.0, 0.0]) > 0.3);
    assert!(s.clearance([2.05, 2.0]) > 0.2);
}

/// The way through `corridors` along the corridors' middles (cell centres of its 0.7 m grid,
/// datasets/README.md), then from the room's door straight to the Goal's centre.
const CORRIDORS_WAY: [[f64; 2]; 16] = [
    [0.0, 0.0],
    [0.0, 3.5],
    [0.7, 3.5],
    [0.7, 0.0],
    [1.4, 0.0],
    [1.4, 3.5],
    [6.3, 3.5],
    [6.3, 0.0],
    [2.1, 0.0],
    [2.1, 2.8],
    [5.6, 2.8],
    [5.6, 0.7],
    [2.8, 0.7],
    [2.8, 2.1],
    [3.5, 2.1],
    [4.75, 1.75],
];

#[test]
fn corridors_is_a_long_way_through_narrow_corridors() {
    let s = shipped("corridors");
    let PlantModel::PointMass(p) = s.plant else {
        panic!("plant kind")
    };
    // Linear drag, no field: p'' = -0.5 p' + w per axis.
    assert_eq!((p.bias, p.stiffness, p.damping), (0.0, 0.0, -0.5));
    assert_eq!((s.h, s.t_max), (0.02, 120.0));
    assert_eq!(
        s.init.domain,
        InitDomain::Box {
            lower: vec![-0.05, -0.05],
            upper: vec![0.05, 0.05]
        }
    );
    assert_eq!(
        s.init.state(&[0.05, -0.05]).as_slice(),
        &[0.05, 0.0, -0.05, 0.0],
        "at rest"
    );
    assert_eq!(
        s.goal,
        Region::Disk {
            center: [4.75, 1.75],
            radius: 0.2
        }
    );
    assert_eq!(s.input, InputBound::Norm { max: 2.0 });
    // At least fifteen walls, every one an axis-aligned box.
    assert!(s.unsafe_sets.len() >= 15, "{}", s.unsafe_sets.len());
    for (i, u) in s.unsafe_sets.iter().enumerate() {
        let Region::Polygon(poly) = u else {
            panic!("unsafe[{i}] is not a box")
        };
        let (lo, hi) = u.bounding_box();
        assert_eq!(poly.vertices.len(), 4, "unsafe[{i}]");
        assert!(
            (u.area() - (hi[0] - lo[0]) * (hi[1] - lo[1])).abs() < 1e-12,
            "unsafe[{i}]"
        );
    }
    // The way: at least 30 m, 0.25 m from every wall all along (0.2 m required), and up to the
    // room's door it runs in corridors no wider than 0.6 m (the clearance midway along each of
    // its pieces is at most 0.3 m).
    let mut length = 0.0;
    for (k, w) in CORRIDORS_WAY.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        length += (b[0] - a[0]).hypot(b[1] - a[1]);
        let clear = s
            .unsafe_sets
            .iter()
            .map(|u| u.segment_distance(a, b))
            .fold(f64::INFINITY, f64::min);
        assert!(clear >= 0.25 - 1e-9, "piece {k}: clearance {clear}");
        if k + 2 < CORRIDORS_WAY.len() {
            let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            assert!(s.clearance(mid) <= 0.3, "piece {k} is wider than 0.6 m");
        }
    }
    assert!(length >= 30.0, "{length} m");
    assert!((length - 39.098).abs() < 1e-3, "{length} m");
    // It ends in Goal, and the straight line from Init to Goal is walled off.
    assert!(s.goal.contains(CORRIDORS_WAY[15]));
    assert!(s
        .unsafe_sets
        .iter()
        .any(|u| u.segment_distance([0.0, 0.0], [4.75, 1.75]) == 0.0));
}

#[test]
fn the_car_scenarios_are_polygon_worlds() {
    for (name, obstacles) in [("car-sbend", 9), ("car-wide", 6)] {
        let s = shipped(name);
        let PlantModel::Car(car) = s.plant else {
            panic!("{name}: plant kind")
        };
        assert_eq!((car.wheelbase, car.speed), (0.25, [0.5, 2.5]), "{name}");
        assert_eq!(
            s.input,
            InputBound::Box {
                lower: vec![-1.5, -0.6],
                upper: vec![1.5, 0.6]
            },
            "{name}"
        );
        // θ = 0, v = 1: q = (X, Y, 1, 0).
        let x0 = s.init.state(&[0.1, -0.1]);
        assert_eq!(x0.as_slice(), &[0.1, -0.1, 0.0, 1.0], "{name}");
        let q0 = s.transform().core_state(&x0, &s.init.extension).unwrap();
        assert_eq!(q0.as_slice(), &[0.1, -0.1, 1.0, 0.0], "{name}");
        // Every obstacle a bounded half-plane set with at least three sides.
        assert_eq!(s.unsafe_sets.len(), obstacles, "{name}");
        for (i, u) in s.unsafe_sets.iter().enumerate() {
            let Region::Polygon(poly) = u else {
                panic!("{name}: unsafe[{i}] is not a polygon")
            };
            assert!(
                poly.vertices.len() >= 3 && u.area() > 0.0,
                "{name}: unsafe[{i}]"
            );
        }
    }
    // The S-bend's channel is 1.0 m wide: its middle is 0.5 m from both blocks.
    let s = shipped("car-sbend");
    let mid = [3.0, 0.693];
    assert!(
        (s.clearance(mid) - 0.5).abs() < 1e-3,
        "{}",
        s.clearance(mid)
    );
}

/// `car-heading` is car-wide's world with an Init over the heading (DESIGN.md §3): `d = (X, Y,
/// θ)`, and the start velocity turns with `θ`.
#[test]
fn car_heading_varies_position_and_heading_in_car_wide_s_world() {
    let (h, w) = (shipped("car-heading"), shipped("car-wide"));
    assert_eq!((h.plant, h.input.clone()), (w.plant, w.input.clone()));
    assert_eq!(
        (h.goal.clone(), h.unsafe_sets.clone()),
        (w.goal, w.unsafe_sets)
    );
    assert_eq!(h.init.vary, [0, 1, 2]);
    assert_eq!(
        h.init.domain,
        InitDomain::Box {
            lower: vec![-0.3, -0.3, -0.3],
            upper: vec![0.3, 0.3, 0.3]
        }
    );
    let x0 = h.init.state(&[0.1, -0.1, 0.3]);
    let q0 = h.transform().core_state(&x0, &h.init.extension).unwrap();
    assert_eq!(q0.as_slice(), &[0.1, -0.1, 0.3f64.cos(), 0.3f64.sin()]);
    assert_eq!(h.plant.seam().heading().map(|l| l.theta), Some(2));
}

#[test]
fn bad_car_scenarios_are_rejected_with_key_and_value() {
    let good = include_str!("../../../../datasets/car-sbend/scenario.toml");
    let edit = |from: &str, to: &str| {
        assert!(good.contains(from), "test edits an existing line: {from}");
        good.replacen(from, to, 1)
    };
    let cases: Vec<(String, &[&str])> = vec![
        (
            edit("speed = [0.5, 2.5]", "speed = [0.0, 2.5]"),
            &["plant.speed", "0 < v_min < v_max", "singular"],
        ),
        (
            edit("speed = [0.5, 2.5]", "speed = [2.5, 0.5]"),
            &["plant.speed"],
        ),
        (
            edit("speed = [0.5, 2.5]", "speed = 1.0"),
            &["plant.speed", "[v_min, v_max]"],
        ),
        (
            edit("wheelbase = 0.25", "wheelbase = -1"),
            &["plant.wheelbase", "positive"],
        ),
        (
            edit("v = 1.0 }", "v = 3.0 }"),
            &["init.fixed", "speed band [0.5, 2.5]"],
        ),
        (
            edit("v = 1.0 }", "v = 0.0 }"),
            &["init.fixed", "speed band"],
        ),
        (
            edit("lower = [-1.5, -0.6]", "lower = [-1.5, -1.6]"),
            &["input", "π/2"],
        ),
        (
            edit("lower = [-1.5, -0.6]", "lower = [0.5, -0.6]"),
            &["input", "contain 0"],
        ),
        (
            edit(
                "kind = \"box\"\nlower = [-1.5, -0.6]\nupper = [1.5, 0.6]",
                "kind = \"norm\"\nmax = 1.0",
            ),
            &["input", "norm bound", "mixes units"],
        ),
    ];
    for (text, needles) in cases {
        let msg = match Scenario::parse(&text, "bad.toml") {
            Ok(_) => panic!("accepted a bad car scenario ({needles:?})"),
            Err(e) => e.to_string(),
        };
        for n in needles {
            assert!(msg.contains(n), "{needles:?}: {msg}");
        }
    }
}

const GOOD: &str = include_str!("../../../../datasets/rigid-object/scenario.toml");

fn parse_err(text: &str) -> String {
    match Scenario::parse(text, "bad.toml") {
        Ok(_) => panic!("accepted a bad scenario:\n{text}"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.starts_with("bad.toml:"), "names the file: {msg}");
            msg
        }
    }
}

fn with(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "test edits an existing line: {from}");
    GOOD.replacen(from, to, 1)
}

#[test]
fn bad_scenarios_are_rejected_with_key_and_value() {
    let cases: Vec<(String, &[&str])> = vec![
        (
            with("radius = 0.3", "radius = -0.3"),
            &["unsafe[0].radius", "-0.3", "positive"],
        ),
        (
            with("radius = 0.1", "radius = 0.0"),
            &["goal.radius", "positive"],
        ),
        (with("h = 0.02", "h = nan"), &["h", "NaN"]),
        (with("t_max = 15.0", "t_max = 0.01"), &["h", "t_max"]),
        (
            with("t_max = 15.0", "t_max = 1e12"),
            &["t_max", "5.000e13 steps", "at most 100000 steps"],
        ),
        (
            with("inertia = 0.5", "inertia = 0.0"),
            &["plant.inertia", "positive"],
        ),
        (
            with("lower = [-0.1, -0.1]", "lower = [-0.1]"),
            &["init.lower", "2 entries"],
        ),
        (
            with("upper = [0.1, 0.1]", "upper = [0.1, -0.2]"),
            &["init.upper[1]", "-0.2", "init.lower[1]"],
        ),
        (
            with(r#"vary = ["X", "Y"]"#, r#"vary = ["X", "Z"]"#),
            &["init.vary[1]", "Z", "unknown coordinate", "thetadot"],
        ),
        (with("Ydot = 1.0, ", ""), &["init.fixed.Ydot", "missing"]),
        (
            with("theta = 0.0,", "theta = 0.0, X = 1.0,"),
            &["init.fixed.X", "also in init.vary"],
        ),
        (
            with(r#"shape = "box""#, r#"shape = "ellipse""#),
            &["init.shape", "ellipse"],
        ),
        (
            with(r#"kind = "norm""#, r#"kind = "l1""#),
            &["input.kind", "l1"],
        ),
        (with("max = 2.0", "max = -2.0"), &["input.max", "-2"]),
        (
            with("center = [1.0, 1.0]", "center = [0.0, 0.0]"),
            &["unsafe[0]", "intersects the output image of Init"],
        ),
        (
            with("center = [1.0, 1.0]", "center = [0.1, 0.35]"),
            &["unsafe[0]", "intersects"],
        ),
        (
            with("center = [2.0, 0.0]", "center = [2.0, 0.0, 1.0]"),
            &["goal.center", "2 entries"],
        ),
        (
            with(r#"kind = "rigid-object""#, r#"kind = "hovercraft""#),
            &["hovercraft"],
        ),
        (
            with("damping = 0.1", "damping = 0.1\nfriction = 0.3"),
            &["friction"],
        ),
        (with("bias = 1.0 ", "bias = \"one\" "), &["bias"]),
        (
            with(r#"name = "rigid-object""#, r#"name = "Rigid Object""#),
            &["name", "Rigid Object"],
        ),
        (
            with(
                "shape = \"disk\"\ncenter = [1.0, 1.0]\nradius = 0.3",
                "shape = \"polygon\"\nvertices = [[1.0, 1.0], [2.0, 1.0], [1.5, 1.2], [1.5, 2.0]]",
            ),
            &["unsafe[0].vertices", "not strictly convex"],
        ),
        (
            with(
                "shape = \"disk\"\ncenter = [1.0, 1.0]\nradius = 0.3",
                "shape = \"halfplanes\"\nnormals = [[1.0, 0.0], [0.0, 1.0]]\noffsets = [1.0, 1.0]",
            ),
            &["unsafe[0].normals", "half-planes"],
        ),
        (
            with(
                "shape = \"disk\"\ncenter = [1.0, 1.0]\nradius = 0.3",
                "shape = \"box\"\ncenter = [1.0, 1.0]\nlower = [0.9, 0.9]\nupper = [1.1, 1.1]",
            ),
            &["unsafe[0].center", "not used by shape \"box\""],
        ),
        (GOOD.replace("[input]", "[inputs]"), &["inputs"]),
        ("not toml at all = = =".to_string(), &["bad.toml"]),
    ];
    for (text, needles) in cases {
        let msg = parse_err(&text);
        for n in needles {
            assert!(msg.contains(n), "error `{msg}` should mention `{n}`");
        }
    }
}

#[test]
fn other_set_shapes_are_expressible() {
    // Several Unsafe sets, a polygon Goal, per-component input bounds, half-planes.
    let text = with(
        "[goal]\nshape = \"disk\"\ncenter = [2.0, 0.0]\nradius = 0.1",
        "[goal]\nshape = \"polygon\"\nvertices = [[1.9, -0.1], [2.1, -0.1], [2.1, 0.1], [1.9, 0.1]]",
    )
    .replace(
        "[input]",
        "[[unsafe]]\nshape = \"halfplanes\"\nnormals = [[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]\noffsets = [3.0, 3.0, -5.0]\n\n[input]",
    )
    .replace("kind = \"norm\"\nmax = 2.0", "kind = \"box\"\nlower = [-1.0, -2.0]\nupper = [1.0, 2.0]");
    let s = Scenario::parse(&text, "ok.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.unsafe_sets.len(), 2);
    assert!(matches!(s.goal, Region::Polygon(_)));
    assert!(s.unsafe_sets[1].contains([2.9, 2.9]) && !s.unsafe_sets[1].contains([2.4, 2.4]));
    assert!(s.input.contains(&[0.9, -1.9]) && !s.input.contains(&[1.1, 0.0]));
}

#[test]
fn missing_files_and_names_are_clear() {
    let e = Scenario::resolve("no-such-scenario", &datasets()).unwrap_err();
    assert!(matches!(e, ScenarioError::NotFound { .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("no-such-scenario") && msg.contains("rigid-object"),
        "{msg}"
    );
    let e = Scenario::load(Path::new("/nonexistent/scenario.toml")).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/scenario.toml"));
}
