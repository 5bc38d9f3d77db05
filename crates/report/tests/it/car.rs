//! The report of a car certificate (issue 21). The car's tubes cannot be certified yet (its
//! input band over the tube is being built), so the certificate is built by hand: the point
//! mass's shipped certificate (also `N = 4`, `m = 2`, the same Init box) as the template, its
//! scenario replaced by car-sbend's and its nominals by two S-bend drives of the car's double
//! integrator `q = (X, Y, Ẋ, Ẏ)`, `ω = (Ẍ, Ÿ)`.

use crate::common::{repo, shipped, Fixture};
use playsafe_plants::Scenario;
use playsafe_report::write_report;

/// How plotters writes the car's outline (figures/scene.rs: a path in the text colour, 1 px).
const CAR_OUTLINE: &str =
    "<polyline fill=\"none\" opacity=\"1\" stroke=\"#282C34\" stroke-width=\"1\"";

/// A drive from `(x0, y0)` heading along +X at 1 m/s through car-sbend's channel: straight,
/// 45° left, straight, 45° right, straight to the goal (the lateral acceleration `π/4` m/s²
/// for 1 s turns by about 45° at 1 m/s); exact steps of the double integrator under the held
/// `ω`.
fn s_bend(x0: f64, y0: f64, h: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let turn = std::f64::consts::FRAC_PI_4;
    let plan = [
        (1.8, 0.0),
        (1.0, turn),
        (3.9, 0.0),
        (1.0, -turn),
        (1.9, 0.0),
    ];
    let mut q = vec![vec![x0, y0, 1.0, 0.0]];
    let mut omega = Vec::new();
    for (duration, lateral) in plan {
        for _ in 0..(duration / h).round() as usize {
            let p = q.last().unwrap().clone();
            let s = p[2].hypot(p[3]);
            let w = [-lateral * p[3] / s, lateral * p[2] / s];
            q.push(vec![
                p[0] + p[2] * h + 0.5 * w[0] * h * h,
                p[1] + p[3] * h + 0.5 * w[1] * h * h,
                p[2] + w[0] * h,
                p[3] + w[1] * h,
            ]);
            omega.push(w.to_vec());
        }
    }
    (q, omega)
}

fn car_fixture() -> Fixture {
    let mut f = shipped("point-mass");
    let scenario = Scenario::resolve("car-sbend", &repo().join("datasets")).unwrap();
    let c = &mut f.certificate;
    c.scenario = playsafe_certify::cert_scenario(&scenario);
    let base = c.trajectories[0].clone();
    c.trajectories = [(0.0, 0.0), (0.06, -0.05)]
        .into_iter()
        .enumerate()
        .map(|(id, (dx, dy))| {
            let mut t = base.clone();
            t.id = id;
            (t.q, t.omega) = s_bend(dx, dy, scenario.h);
            t.goal_step = t.q.len() - 1;
            t.init_offset = vec![dx, dy];
            t.ellipse.center = t.init_offset.clone();
            t.sigma_q = vec![1.0; 4];
            t
        })
        .collect();
    f.scenario = scenario;
    f.verdict =
        "not checked: a hand-built car certificate (the car's tubes are not certified yet)".into();
    f
}

#[test]
fn a_car_certificate_is_reported_with_the_car_along_its_nominals() {
    let f = car_fixture();
    if let Some(dir) = std::env::var_os("PLAYSAFE_REPORT_DIR") {
        write_report(&f.input(), &std::path::Path::new(&dir).join("car")).unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    // The scenario table names the plant with its parameters and the inputs with their units.
    assert!(
        html.contains("car (kinematic bicycle: wheelbase 0.25 m, speed band [0.5, 2.5] m/s)"),
        "plant row"
    );
    assert!(
        html.contains("a ∈ [−1.5, 1.5] m/s², δ ∈ [−0.6, 0.6] rad")
            || html.contains("a ∈ [-1.5, 1.5] m/s², δ ∈ [-0.6, 0.6] rad"),
        "input row"
    );
    assert!(html.contains("The car is drawn along each nominal every 1 s"));
    assert!(
        html.contains("class=\"verdict bad\""),
        "a hand-built certificate"
    );
    // Figure 1: one car outline per second of each nominal (9.6 s: 10 each), and the legend.
    let scene = std::fs::read_to_string(dir.path().join("scene.svg")).unwrap();
    assert!(scene.contains("car heading, every 1 s"), "legend");
    assert_eq!(scene.matches(CAR_OUTLINE).count(), 20);
    // The drawn headings are the nominal's: 0 at the start, 45° up the channel, 0 at the end.
    let views = playsafe_report::trajectory_headings(&f.certificate, &f.scenario);
    let h = &views[0];
    assert_eq!(h.len(), f.certificate.trajectories[0].q.len());
    assert!(h[0].abs() < 1e-12);
    let mid = (3.4 / f.scenario.h) as usize + 100;
    assert!(
        (h[mid] - std::f64::consts::FRAC_PI_4).abs() < 0.01,
        "{}",
        h[mid]
    );
    assert!(h.last().unwrap().abs() < 0.01, "{}", h.last().unwrap());
}

#[test]
fn other_plants_draw_no_heading() {
    let f = shipped("quadrotor-2d");
    let views = playsafe_report::trajectory_headings(&f.certificate, &f.scenario);
    assert!(views.iter().all(Vec::is_empty));
    let dir = tempfile::tempdir().unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    assert!(!html.contains("car heading"));
    assert!(!html.contains("The car is drawn"));
    let scene = std::fs::read_to_string(dir.path().join("scene.svg")).unwrap();
    assert_eq!(scene.matches(CAR_OUTLINE).count(), 0);
}
