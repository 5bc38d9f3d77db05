//! The heuristic against a small simulation of the server's command laws (no server).

use std::collections::VecDeque;

use playsafe_planner::global;
use playsafe_plants::geometry::Point;
use serde_json::Value;

use super::pilot::Pilot;
use super::route::{dist, Route};
use super::scene::{PlantKind, Scene};
use crate::session::{ASSIST_DAMPING, QUAD_GAINS, QUAD_SPEED};

/// The certificate's scenario object of a shipped scenario: what `welcome` carries (the
/// server sends `cert_scenario` of its scenario).
fn scenario_json(name: &str) -> Value {
    let datasets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    let s = playsafe_plants::Scenario::resolve(name, &datasets).unwrap();
    serde_json::to_value(playsafe_certify::cert_scenario(&s)).unwrap()
}

fn scene(name: &str, assist: bool) -> (Scene, Value) {
    let json = scenario_json(name);
    let h = json["h"].as_f64().unwrap();
    (Scene::from_welcome(&json, h, 0.6, assist).unwrap(), json)
}

/// The initial output and velocity at Init offset `d`.
fn initial(scene: &Scene, json: &Value, d: &[f64]) -> (Point, Point) {
    let mut x: Vec<f64> = json["init"]["base_state"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (i, idx) in json["init"]["vary"].as_array().unwrap().iter().enumerate() {
        x[idx.as_u64().unwrap() as usize] = d[i];
    }
    (scene.output(&x), scene.velocity(&x))
}

#[derive(Debug, PartialEq, Eq)]
enum Outcome {
    Goal,
    Unsafe,
    Timeout,
}

/// The core input under the held command `c` (the server's laws, `session.rs`): for the rigid
/// family the command plus the assist (drift cancelled, damping 1/s), clipped to 0.8 of the
/// bound; for the quadrotor the assist's tracking of the velocity command on the chain
/// (velocity, acceleration, jerk) per axis, poles −2, −2.5, −3; for the car its assist.
fn core_input(scene: &Scene, q: &[[f64; 2]; 4], c: Point) -> Point {
    let [p, v, a, j] = q;
    if let Some(car) = &scene.car {
        return car.core_input(*v, c);
    }
    let mut w = [0.0; 2];
    for i in 0..2 {
        w[i] = match scene.kind {
            PlantKind::Quadrotor => {
                let [k1, k2, k3] = QUAD_GAINS;
                -k1 * (v[i] - QUAD_SPEED * c[i]) - k2 * a[i] - k3 * j[i]
            }
            _ if scene.assist => {
                scene.cap * scene.u_max * c[i]
                    - scene.drift.accel(p[i], v[i])
                    - ASSIST_DAMPING * v[i]
            }
            _ => scene.cap * scene.u_max * c[i],
        };
    }
    let n = w[0].hypot(w[1]);
    let limit = 0.8 * scene.u_max;
    if !matches!(scene.kind, PlantKind::Quadrotor) && n > limit {
        w = [w[0] * limit / n, w[1] * limit / n];
    }
    w
}

/// How the simulated player plays and how late its commands arrive.
#[derive(Clone, Copy, Debug)]
struct Play {
    reaction: f64,
    noise: f64,
    /// Steps before a command sent after state `k` is in force (1: on the next step).
    latency: usize,
    trace: bool,
}

const DEFAULT_PLAY: Play = Play {
    reaction: 0.2,
    noise: 0.05,
    latency: 1,
    trace: false,
};

/// Plays one episode against the simulation; returns the outcome, the steps taken and the
/// last output. As the server: states after every step `k = 1, 2, …` with the command in
/// force, Goal once the output has stayed inside for 1 s (or is inside at `T_max`).
fn simulate(
    scene: &Scene,
    y0: Point,
    v0: Point,
    t_max: f64,
    seed: u64,
    play: Play,
) -> (Outcome, usize, Point) {
    let mut pilot = Pilot::new(scene, y0, v0, play.reaction, play.noise, seed);
    // Commands on their way: (first step in force, command).
    let mut queue = VecDeque::from([(1, pilot.first_command())]);
    let mut c = [0.0; 2];
    // (position, velocity, acceleration, jerk) per axis; the last two only for the quadrotor.
    let mut q = [y0, v0, [0.0; 2], [0.0; 2]];
    let steps = (t_max / scene.h).round() as usize;
    let dwell = (1.0 / scene.h).round() as usize;
    let mut in_goal = 0;
    let sub = 10;
    let dt = scene.h / sub as f64;
    for k in 1..=steps {
        while queue.front().is_some_and(|(from, _)| *from <= k) {
            c = queue.pop_front().unwrap().1;
        }
        let omega = core_input(scene, &q, c);
        for _ in 0..sub {
            for i in 0..2 {
                let (p, v) = (q[0][i], q[1][i]);
                let acc = match scene.kind {
                    PlantKind::Quadrotor => {
                        q[3][i] += omega[i] * dt;
                        q[2][i] += q[3][i] * dt;
                        q[2][i]
                    }
                    PlantKind::Car => omega[i],
                    _ => scene.drift.accel(p, v) + omega[i],
                };
                q[1][i] += acc * dt;
                q[0][i] += q[1][i] * dt;
            }
        }
        let p = q[0];
        if scene.unsafe_sets.iter().any(|r| r.contains(p)) {
            return (Outcome::Unsafe, k, p);
        }
        in_goal = if scene.goal.contains(p) {
            in_goal + 1
        } else {
            0
        };
        if in_goal >= dwell || (k == steps && in_goal > 0) {
            return (Outcome::Goal, k, p);
        }
        if let Some(next) = pilot.observe(k as u64, p, q[1], c) {
            assert!(next[0].hypot(next[1]) <= 1.0 + 1e-12);
            queue.push_back((k + play.latency, next));
            if play.trace {
                eprintln!(
                    "k {k} p {p:.3?} v {:.3?} c {next:.3?} seg {}",
                    q[1], pilot.route.seg
                );
            }
        }
    }
    (Outcome::Timeout, steps, q[0])
}

/// Offsets on an `n × n` grid over Init's box (or its disk's bounding box, inside only); for
/// a box in `p` dimensions, `n^p` of them.
fn offsets(json: &Value, n: usize) -> Vec<Vec<f64>> {
    let dom = &json["init"]["domain"];
    let f = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let (lo, hi, disk) = match dom["shape"].as_str().unwrap() {
        "box" => (f(&dom["lower"]), f(&dom["upper"]), None),
        _ => {
            let (c, r) = (f(&dom["center"]), dom["radius"].as_f64().unwrap());
            (
                vec![c[0] - r, c[1] - r],
                vec![c[0] + r, c[1] + r],
                Some(([c[0], c[1]], r)),
            )
        }
    };
    let p = lo.len();
    let s = |k: usize| {
        if n == 1 {
            0.5
        } else {
            k as f64 / (n - 1) as f64
        }
    };
    let mut out = Vec::new();
    for idx in 0..n.pow(p as u32) {
        let mut k = idx;
        let d: Vec<f64> = (0..p)
            .map(|i| {
                let t = s(k % n);
                k /= n;
                lo[i] + t * (hi[i] - lo[i])
            })
            .collect();
        if let Some((c, r)) = disk {
            if dist([d[0], d[1]], c) > r + 1e-12 {
                continue;
            }
        }
        out.push(d);
    }
    out
}

/// Goal count over the offsets grid, with a different noise seed per episode.
fn rate(name: &str, n: usize, assist: bool) -> (usize, usize, Vec<String>) {
    rate_with(name, n, assist, DEFAULT_PLAY)
}

/// [`rate`] with another reaction delay and noise.
fn rate_with(name: &str, n: usize, assist: bool, play: Play) -> (usize, usize, Vec<String>) {
    let (scene, json) = scene(name, assist);
    let t_max = json["t_max"].as_f64().unwrap();
    let mut goals = 0;
    let mut failures = Vec::new();
    let mut longest = 0;
    let all = offsets(&json, n);
    for (i, d) in all.iter().enumerate() {
        let (y0, v0) = initial(&scene, &json, d);
        let (outcome, steps, end) = simulate(&scene, y0, v0, t_max, 1000 + i as u64, play);
        if outcome == Outcome::Goal {
            goals += 1;
            longest = longest.max(steps);
        } else {
            failures.push(format!(
                "{d:?}: {outcome:?} after {steps} steps at {end:.3?}"
            ));
        }
    }
    if goals > 0 {
        failures.push(format!(
            "longest goal episode {:.1} s",
            longest as f64 * scene.h
        ));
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

/// The car's scene: its assist is the server's (the same speeds and bands), its output and
/// velocity come from `x = (X, Y, θ, v)`, and the model never asks it to stop.
#[test]
fn the_car_scene_is_the_servers_command_law() {
    let (s, _) = scene("car-sbend", true);
    assert_eq!(s.kind, PlantKind::Car);
    assert_eq!(s.unsafe_sets.len(), 9);
    let datasets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    let scenario = playsafe_plants::Scenario::resolve("car-sbend", &datasets).unwrap();
    let (command, speeds) = crate::session::stick(&scenario);
    assert_eq!(command, crate::protocol::CommandKind::Velocity);
    let car = s.car.unwrap();
    assert_eq!(speeds, Some(car.speeds));
    let x = [1.0, 2.0, std::f64::consts::FRAC_PI_2, 0.8];
    assert_eq!(s.output(&x), [1.0, 2.0]);
    let v = s.velocity(&x);
    assert!(v[0].abs() < 1e-15 && (v[1] - 0.8).abs() < 1e-15, "{v:?}");
    // Asked for rest, the model drives on along its heading at the lower speed.
    let c = s.command_for([0.0, 0.0], v, [0.0, 0.0]);
    let m = c[0].hypot(c[1]);
    assert!(c[0].abs() < 1e-12 && c[1] > 0.0, "{c:?}");
    assert!((m * car.speeds[1] - car.speeds[0]).abs() < 1e-12, "{c:?}");
    // A fast request is the full stick in its direction.
    let c = s.command_for([0.0, 0.0], v, [3.0, 4.0]);
    assert!(
        (c[0] - 0.6).abs() < 1e-12 && (c[1] - 0.8).abs() < 1e-12,
        "{c:?}"
    );
    // One model step is the session's: ω held on the double integrator.
    let next = s.model_step([[0.0, 0.8, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]], [0.0, 1.0]);
    let w = car.core_input([0.8, 0.0], [0.0, 1.0]);
    assert!((next[0][1] - (0.8 + w[0] * s.h)).abs() < 1e-15);
    assert!((next[1][1] - w[1] * s.h).abs() < 1e-15 && w[1] > 0.0);
}

#[test]
fn routes_keep_clear_and_end_at_the_goal_centre() {
    // The widest clearance with a path: 0.3 m in the open scenarios, 0.1 m in the maze.
    for (name, least) in [
        ("rigid-object", 0.3),
        ("rigid-object-maze", 0.1),
        ("quadrotor-2d", 0.3),
    ] {
        let (s, _) = scene(name, true);
        let route = Route::plan(&s, [0.05, -0.05]);
        assert_eq!(
            *route.points.last().unwrap(),
            global::region_center(&s.goal)
        );
        for w in route.points.windows(2) {
            let c = global::segment_clearance(&s.unsafe_sets, w[0], w[1]);
            assert!(c >= least - 1e-9, "{name}: {c}");
        }
    }
    // The maze's route threads both passages (S-shaped: up, across, down, across, up).
    let (s, _) = scene("rigid-object-maze", true);
    let route = Route::plan(&s, [0.0, 0.0]);
    assert!(route.points.len() >= 6, "{:?}", route.points);
    let crosses = |x: f64| {
        route
            .points
            .windows(2)
            .filter(|w| (w[0][0] - x) * (w[1][0] - x) < 0.0)
            .count()
    };
    assert_eq!((crosses(0.675), crosses(1.425)), (1, 1));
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
    for k in 1..=200u64 {
        if pilot.observe(k, [0.0, 0.0], [0.0, 0.0], c0).is_some() {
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
    assert_eq!(pilot.history[0].k, 200 - 10);
}

#[test]
fn the_noise_is_seeded_and_stays_in_the_unit_disk() {
    let (s, _) = scene("point-mass", true);
    let run = |seed| {
        let mut p = Pilot::new(&s, [0.0, 0.0], [0.0, 1.0], 0.2, 0.5, seed);
        (1..=100u64)
            .filter_map(|k| p.observe(k, [0.01 * k as f64, 0.0], [0.5, 0.0], [0.0, 0.0]))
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
        let (y0, v0) = initial(&scene, &json, &d);
        let (outcome, steps, _) = simulate(&scene, y0, v0, 15.0, 11, DEFAULT_PLAY);
        assert_eq!(outcome, Outcome::Goal, "from {d:?} after {steps} steps");
    }
}

/// The starts a 4-D Init aims straight at the obstacle, fastest: the route and the swerve
/// would end in Unsafe (the drift pulls towards the obstacle and the assist's damping
/// saturates the input), the model's look ahead finds the way out (`Pilot::escape`).
#[test]
fn from_the_fastest_starts_at_the_obstacle_the_model_escapes() {
    for name in ["point-mass-velocity", "rigid-object-velocity"] {
        let (scene, json) = scene(name, true);
        let t_max = json["t_max"].as_f64().unwrap();
        for d in [
            [0.2, 0.2, 0.75, 1.5],
            [0.0, 0.0, 0.75, 1.0],
            [0.2, -0.2, 0.75, 1.5],
        ] {
            let (y0, v0) = initial(&scene, &json, &d);
            for seed in 0..8 {
                let (outcome, steps, end) = simulate(&scene, y0, v0, t_max, seed, DEFAULT_PLAY);
                assert_eq!(
                    outcome,
                    Outcome::Goal,
                    "{name} from {d:?}, seed {seed}: after {steps} steps at {end:?}"
                );
            }
        }
    }
}

#[test]
fn most_episodes_reach_the_goal_in_every_scenario() {
    // Success rates over a 4 × 4 grid of Init offsets in the simulation of the command laws
    // (4^4 = 256 offsets for the 4-D Inits over start velocities, some of which head for the
    // obstacle at up to 1.7 m/s: the model escapes with the full stick, `Pilot::escape`).
    for (name, least) in [
        ("point-mass-velocity", 254),
        ("rigid-object-velocity", 254),
        ("quadrotor-velocity", 250),
        ("rigid-object", 16),
        ("rigid-object-wide", 14),
        ("point-mass", 16),
        ("rigid-object-maze", 10),
        ("quadrotor-2d", 10),
        ("car-sbend", 14),
        ("car-wide", 14),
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
        "point-mass-velocity",
        "rigid-object-velocity",
        "rigid-object",
        "rigid-object-wide",
        "point-mass",
        "rigid-object-maze",
        "quadrotor-2d",
        "car-sbend",
        "car-wide",
    ] {
        let (s, _) = scene(name, true);
        let route = Route::plan(&s, [0.0, 0.0]);
        eprintln!("{name}: route {:.2?}", route.points);
        for assist in [true, false] {
            let (goals, all, failures) = rate(name, 10, assist);
            eprintln!(
                "{name} assist {assist}: {goals}/{all} goals; {:?}",
                &failures[..failures.len().min(20)]
            );
        }
        for (reaction, noise, latency) in [
            (0.3, 0.05, 1),
            (0.2, 0.15, 1),
            (0.4, 0.1, 1),
            (0.2, 0.05, 5),
            (0.2, 0.05, 10),
            (0.2, 0.05, 15),
        ] {
            let play = Play {
                reaction,
                noise,
                latency,
                trace: false,
            };
            let (goals, all, failures) = rate_with(name, 10, true, play);
            eprintln!(
                "{name} reaction {reaction} noise {noise} latency {latency}: {goals}/{all} goals; {:?}",
                &failures[..failures.len().min(3)]
            );
        }
    }
}

#[test]
#[ignore]
fn trace() {
    let name = std::env::var("BOT_TRACE").unwrap_or_else(|_| "rigid-object-maze".into());
    let (scene, json) = scene(&name, true);
    // BOT_OFFSET="dx,dy": the Init offset (default the corner (−0.1, −0.1)).
    let d: Vec<f64> = std::env::var("BOT_OFFSET")
        .map(|s| s.split(',').map(|v| v.trim().parse().unwrap()).collect())
        .unwrap_or_else(|_| vec![-0.1, -0.1]);
    let (y0, v0) = initial(&scene, &json, &d);
    eprintln!("route {:.3?}", Route::plan(&scene, y0).points);
    let t_max = json["t_max"].as_f64().unwrap();
    let play = Play {
        trace: true,
        ..DEFAULT_PLAY
    };
    let seed = std::env::var("BOT_SEED").map_or(1000, |s| s.parse().unwrap());
    let end = simulate(&scene, y0, v0, t_max, seed, play);
    eprintln!("{end:?}");
}
