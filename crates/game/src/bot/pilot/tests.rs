//! The heuristic against a small simulation of the server's command laws (no server).

use super::*;

/// The certificate's scenario object of a committed scenario (what `welcome` carries).
fn scenario_json(name: &str) -> Value {
    let path = format!(
        "{}/../../certificates/{name}.cert.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let cert: Value = serde_json::from_str(&text).unwrap();
    cert["scenario"].clone()
}

fn scene(name: &str, assist: bool) -> (Scene, Value) {
    let json = scenario_json(name);
    let h = json["h"].as_f64().unwrap();
    (Scene::from_welcome(&json, h, 0.6, assist).unwrap(), json)
}

/// The initial output and velocity at Init offset `d`.
fn initial(scene: &Scene, json: &Value, d: [f64; 2]) -> (Point, Point) {
    let mut x: Vec<f64> = json["init"]["base_state"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (i, idx) in json["init"]["vary"].as_array().unwrap().iter().enumerate() {
        x[idx.as_u64().unwrap() as usize] = d[i];
    }
    let y = match scene.kind {
        PlantKind::Quadrotor => [x[0], x[1]],
        _ => [x[0], x[2]],
    };
    (y, scene.velocity(&x))
}

#[derive(Debug, PartialEq, Eq)]
enum Outcome {
    Goal,
    Unsafe,
    Timeout,
}

/// Acceleration of the output under the held command `c` (the server's laws, see the brief):
/// the rigid family's core `p'' = drift + ω` with the assist's `ω`, ZOH over a step; the
/// quadrotor as a first-order lag onto the velocity command.
fn accel(scene: &Scene, p: Point, v: Point, omega: Point, c: Point) -> Point {
    let mut a = [0.0; 2];
    for i in 0..2 {
        a[i] = match scene.kind {
            PlantKind::Quadrotor => (QUADROTOR_SPEED * c[i] - v[i]) / 0.4,
            _ => scene.drift.accel(p[i], v[i]) + omega[i],
        };
    }
    a
}

fn core_input(scene: &Scene, p: Point, v: Point, c: Point) -> Point {
    let gain = scene.cap * scene.u_max;
    let mut w = [0.0; 2];
    for i in 0..2 {
        w[i] = gain * c[i];
        if scene.assist {
            w[i] -= scene.drift.accel(p[i], v[i]) + v[i];
        }
    }
    let n = w[0].hypot(w[1]);
    if n > scene.u_max {
        w = [w[0] * scene.u_max / n, w[1] * scene.u_max / n];
    }
    w
}

/// Plays one episode against the simulation; returns the outcome and the steps taken.
fn simulate(scene: &Scene, y0: Point, v0: Point, t_max: f64, seed: u64) -> (Outcome, usize) {
    let mut pilot = Pilot::new(scene, y0, v0, 0.2, 0.05, seed);
    let mut c = pilot.first_command();
    let (mut p, mut v) = (y0, v0);
    let steps = (t_max / scene.h).round() as usize;
    let sub = 10;
    let dt = scene.h / sub as f64;
    for k in 0..steps {
        let omega = core_input(scene, p, v, c);
        for _ in 0..sub {
            let a = accel(scene, p, v, omega, c);
            for i in 0..2 {
                v[i] += a[i] * dt;
                p[i] += v[i] * dt;
            }
        }
        if scene.unsafe_sets.iter().any(|r| r.contains(p)) {
            return (Outcome::Unsafe, k + 1);
        }
        if scene.goal.contains(p) {
            return (Outcome::Goal, k + 1);
        }
        if let Some(next) = pilot.observe(k as u64, p, v) {
            assert!(next[0].hypot(next[1]) <= 1.0 + 1e-12);
            c = next;
        }
    }
    (Outcome::Timeout, steps)
}

/// Offsets on an `n × n` grid over Init's box (or its disk's bounding box, inside only).
fn offsets(json: &Value, n: usize) -> Vec<[f64; 2]> {
    let dom = &json["init"]["domain"];
    let f = |v: &Value, i: usize| v[i].as_f64().unwrap();
    let (lo, hi, disk) = match dom["shape"].as_str().unwrap() {
        "box" => (
            [f(&dom["lower"], 0), f(&dom["lower"], 1)],
            [f(&dom["upper"], 0), f(&dom["upper"], 1)],
            None,
        ),
        _ => {
            let (c, r) = (
                [f(&dom["center"], 0), f(&dom["center"], 1)],
                dom["radius"].as_f64().unwrap(),
            );
            ([c[0] - r, c[1] - r], [c[0] + r, c[1] + r], Some((c, r)))
        }
    };
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let s = |k: usize| {
                if n == 1 {
                    0.5
                } else {
                    k as f64 / (n - 1) as f64
                }
            };
            let d = [
                lo[0] + s(i) * (hi[0] - lo[0]),
                lo[1] + s(j) * (hi[1] - lo[1]),
            ];
            if let Some((c, r)) = disk {
                if dist(d, c) > r + 1e-12 {
                    continue;
                }
            }
            out.push(d);
        }
    }
    out
}

/// Goal count over the offsets grid, with a different noise seed per episode.
fn rate(name: &str, n: usize, assist: bool) -> (usize, usize, Vec<String>) {
    let (scene, json) = scene(name, assist);
    let t_max = json["t_max"].as_f64().unwrap();
    let mut goals = 0;
    let mut failures = Vec::new();
    let all = offsets(&json, n);
    for (i, d) in all.iter().enumerate() {
        let (y0, v0) = initial(&scene, &json, *d);
        let (outcome, steps) = simulate(&scene, y0, v0, t_max, 1000 + i as u64);
        if outcome == Outcome::Goal {
            goals += 1;
        } else {
            failures.push(format!("{d:?}: {outcome:?} after {steps} steps"));
        }
    }
    (goals, all.len(), failures)
}

#[test]
fn scene_reads_the_welcome_scenario() {
    let (s, _) = scene("rigid-object-maze", true);
    assert_eq!(s.kind, PlantKind::RigidObject);
    assert_eq!(s.unsafe_sets.len(), 13);
    assert_eq!(s.u_max, 2.0);
    let (q, _) = scene("quadrotor-2d", true);
    assert_eq!(q.kind, PlantKind::Quadrotor);
    assert_eq!(q.velocity(&[0.0, 0.0, 0.0, 3.0, 4.0, 0.0]), [3.0, 4.0]);
    assert_eq!(s.velocity(&[0.0, 3.0, 0.0, 4.0, 0.0, 0.0]), [3.0, 4.0]);
    assert!(Scene::from_welcome(
        &serde_json::json!({"plant": {"kind": "boat"}}),
        0.02,
        0.6,
        true
    )
    .is_err());
}

#[test]
fn routes_keep_clear_and_end_at_the_goal_centre() {
    for name in ["rigid-object", "rigid-object-maze", "quadrotor-2d"] {
        let (s, _) = scene(name, true);
        let route = Route::plan(&s, [0.05, -0.05]);
        assert!(route.clearance >= 0.1, "{name}: {}", route.clearance);
        assert_eq!(
            *route.points.last().unwrap(),
            global::region_center(&s.goal)
        );
        for w in route.points.windows(2) {
            assert!(
                global::segment_clearance(&s.unsafe_sets, w[0], w[1]) >= route.clearance - 1e-9
            );
        }
    }
}

#[test]
fn the_pilot_holds_its_command_and_reacts_late() {
    let (s, _) = scene("rigid-object", true);
    let mut pilot = Pilot::new(&s, [0.0, 0.0], [0.0, 1.0], 0.2, 0.0, 7);
    let c0 = pilot.first_command();
    assert!(c0[0].hypot(c0[1]) <= 1.0);
    // Moving up at 1 m/s, the model first pushes down (and towards the goal on the right).
    assert!(c0[1] < 0.0 && c0[0] > 0.0, "{c0:?}");
    let mut decided = Vec::new();
    for k in 0..200u64 {
        if pilot.observe(k, [0.0, 0.0], [0.0, 0.0]).is_some() {
            decided.push(k as i64);
        }
    }
    // Corrections every 0.1–0.3 s (5–15 steps).
    assert!(decided.len() >= 200 / 15);
    for w in decided.windows(2) {
        assert!((5..=15).contains(&(w[1] - w[0])), "{decided:?}");
    }
    // Decisions use the state of 0.2 s (10 steps) before.
    assert_eq!(pilot.reaction_steps, 10);
    assert_eq!(pilot.history[0].k, 199 - 10);
}

#[test]
fn the_noise_is_seeded_and_stays_in_the_unit_disk() {
    let (s, _) = scene("point-mass", true);
    let run = |seed| {
        let mut p = Pilot::new(&s, [0.0, 0.0], [0.0, 1.0], 0.2, 0.5, seed);
        (0..100u64)
            .filter_map(|k| p.observe(k, [0.01 * k as f64, 0.0], [0.5, 0.0]))
            .collect::<Vec<_>>()
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
    assert!(run(5).iter().all(|c| c[0].hypot(c[1]) <= 1.0 + 1e-12));
}

#[test]
fn from_the_rigid_object_init_corners_the_model_reaches_the_goal() {
    let (scene, json) = scene("rigid-object", true);
    for d in [
        [-0.1, -0.1],
        [-0.1, 0.1],
        [0.1, -0.1],
        [0.1, 0.1],
        [0.0, 0.0],
    ] {
        let (y0, v0) = initial(&scene, &json, d);
        let (outcome, steps) = simulate(&scene, y0, v0, 15.0, 11);
        assert_eq!(outcome, Outcome::Goal, "from {d:?} after {steps} steps");
    }
}

#[test]
fn most_episodes_reach_the_goal_in_every_scenario() {
    // Success rates over a 4 × 4 grid of Init offsets in the simulation of the command laws.
    for (name, least) in [
        ("rigid-object", 16),
        ("rigid-object-wide", 14),
        ("point-mass", 16),
        ("rigid-object-maze", 10),
        ("quadrotor-2d", 10),
    ] {
        let (goals, all, failures) = rate(name, 4, true);
        eprintln!("{name}: {goals}/{all} goals; {failures:?}");
        assert!(
            goals >= least.min(all),
            "{name}: {goals}/{all}: {failures:?}"
        );
    }
}

/// The success rates over a finer grid (run with `--ignored --nocapture`).
#[test]
#[ignore]
fn success_rates() {
    for name in [
        "rigid-object",
        "rigid-object-wide",
        "point-mass",
        "rigid-object-maze",
        "quadrotor-2d",
    ] {
        for assist in [true, false] {
            let (goals, all, failures) = rate(name, 7, assist);
            eprintln!(
                "{name} assist {assist}: {goals}/{all} goals; {:?}",
                &failures[..failures.len().min(4)]
            );
        }
    }
}
