//! Plan times over starts (issue 20's targets are medians over starts): for every shipped
//! scenario and the benchmark worlds of `benches/worlds/`, one plan from each start of a 3 × 3
//! grid over Init, one after the other on one thread; prints the median, the range, the
//! arrival times and the route bounds.
//!
//! `cargo run --release -p playsafe-planner --example plan_times [WORLD…]`

use std::path::Path;
use std::time::Instant;

use playsafe_planner::{grid_offsets, plan, PlanSettings};
use playsafe_plants::Scenario;

fn main() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let datasets = here.join("../../datasets");
    let wanted: Vec<String> = std::env::args().skip(1).collect();
    let mut worlds: Vec<(String, Scenario)> = Vec::new();
    for name in Scenario::list(&datasets) {
        let s = Scenario::resolve(&name, &datasets).expect("shipped scenario");
        worlds.push((name, s));
    }
    for name in ["forest", "zigzag"] {
        let path = here.join(format!("benches/worlds/{name}.toml"));
        worlds.push((name.into(), Scenario::load(&path).expect("benchmark world")));
    }
    println!("| world | starts | median plan (s) | range (s) | arrival (s) | route bound (s) | old horizon 0.8 T_max (s) |");
    println!("|---|---|---|---|---|---|---|");
    for (name, s) in worlds {
        if !wanted.is_empty() && !wanted.contains(&name) {
            continue;
        }
        let mut times = Vec::new();
        let (mut arrivals, mut bounds) = (Vec::new(), Vec::new());
        let starts = grid_offsets(&s, 3);
        for d in &starts {
            let t = Instant::now();
            match plan(&s, d, &PlanSettings::default()) {
                Ok(p) => {
                    times.push(t.elapsed().as_secs_f64());
                    arrivals.push(p.arrival);
                    bounds.push(p.route.bound);
                }
                Err(e) => eprintln!("{name} from {d:?}: {e}"),
            }
        }
        if times.is_empty() {
            continue;
        }
        let mut sorted = times.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let range = |v: &[f64]| {
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            format!("{lo:.2}–{hi:.2}")
        };
        println!(
            "| {name} | {} of {} | {median:.3} | {} | {} | {} | {:.1} |",
            times.len(),
            starts.len(),
            range(&times),
            range(&arrivals),
            range(&bounds),
            0.8 * s.t_max
        );
    }
}
