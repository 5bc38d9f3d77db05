//! `playsafe scenario show|list`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use nalgebra::DMatrix;
use playsafe_flat::LinearCore;
use playsafe_plants::{InitDomain, InputBound, Region, Scenario};

use crate::Failure;

use crate::display::{num, safe};

fn region(r: &Region) -> String {
    match r {
        Region::Disk { center, radius } => {
            format!(
                "disk, centre ({}, {}), radius {}",
                num(center[0]),
                num(center[1]),
                num(*radius)
            )
        }
        Region::Polygon(p) => {
            let v: Vec<String> = p
                .vertices
                .iter()
                .map(|v| format!("({}, {})", num(v[0]), num(v[1])))
                .collect();
            format!("convex polygon, {} vertices {}", v.len(), v.join(" "))
        }
    }
}

fn matrix(name: &str, m: &DMatrix<f64>, out: &mut String) {
    for (i, row) in m.row_iter().enumerate() {
        let cells: Vec<String> = row.iter().map(|v| format!("{:>6}", num(*v))).collect();
        let label = if i == 0 {
            format!("{name} =")
        } else {
            String::new()
        };
        let _ = writeln!(out, "    {label:<5} [{} ]", cells.join(" "));
    }
}

/// Renders a scenario for people.
pub fn render(s: &Scenario) -> String {
    let plant = s.plant.plant();
    let mut out = String::new();
    let file = s
        .file
        .as_ref()
        .map(|f| format!("  ({})", crate::display::path(f)))
        .unwrap_or_default();
    let _ = writeln!(out, "scenario     {}{file}", s.name);
    for line in s.description.lines() {
        let _ = writeln!(out, "             {}", safe(line.trim()));
    }
    let params = serde_json::to_value(s.plant).unwrap_or_default();
    let params: Vec<String> = params
        .as_object()
        .into_iter()
        .flatten()
        .filter(|(k, _)| k.as_str() != "kind")
        .map(|(k, v)| format!("{k} = {v}"))
        .collect();
    let _ = writeln!(out, "plant        {}: {}", plant.kind(), params.join(", "));
    let names = plant.state_names();
    let out_names: Vec<&str> = plant.output_coords().iter().map(|&i| names[i]).collect();
    let _ = writeln!(
        out,
        "state        x = ({}), n = {}; inputs m = {}; output y = ({})",
        names.join(", "),
        plant.state_dim(),
        plant.input_dim(),
        out_names.join(", ")
    );
    let _ = writeln!(
        out,
        "timing       h = {} s, T_max = {} s ({} steps)",
        num(s.h),
        num(s.t_max),
        s.max_steps()
    );
    let vary = &s.init.vary_names;
    let domain = match &s.init.domain {
        InitDomain::Box { lower, upper } => {
            let parts: Vec<String> = vary
                .iter()
                .zip(lower.iter().zip(upper))
                .map(|(n, (a, b))| format!("{n} in [{}, {}]", num(*a), num(*b)))
                .collect();
            format!("box: {}", parts.join(", "))
        }
        InitDomain::Disk { center, radius } => {
            format!(
                "disk: ({}) within {} of ({})",
                vary.join(", "),
                num(*radius),
                center
                    .iter()
                    .map(|v| num(*v))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    };
    let fixed: Vec<String> = (0..plant.state_dim())
        .filter(|i| !s.init.vary.contains(i))
        .map(|i| format!("{} = {}", names[i], num(s.init.base_state[i])))
        .collect();
    let _ = writeln!(out, "init         {domain}");
    let _ = writeln!(out, "             fixed {}", fixed.join(", "));
    if !s.init.extension.is_empty() {
        let ext: Vec<String> = s.init.extension.iter().map(|v| num(*v)).collect();
        let _ = writeln!(
            out,
            "             controller extension state at start ({})",
            ext.join(", ")
        );
    }
    let _ = writeln!(out, "goal         {}", region(&s.goal));
    let _ = writeln!(out, "unsafe       {} set(s)", s.unsafe_sets.len());
    for (i, u) in s.unsafe_sets.iter().enumerate() {
        let _ = writeln!(out, "  [{i:>2}]       {}", region(u));
    }
    let input = match &s.input {
        InputBound::Norm { max } => format!("||u|| <= {}", num(*max)),
        InputBound::Box { lower, upper } => {
            let parts: Vec<String> = lower
                .iter()
                .zip(upper)
                .enumerate()
                .map(|(i, (a, b))| format!("{} <= u{} <= {}", num(*a), i + 1, num(*b)))
                .collect();
            parts.join(", ")
        }
    };
    let _ = writeln!(out, "input        {input}");
    let core = LinearCore::for_plant(&s.plant);
    let _ = writeln!(
        out,
        "linear core  dq/dt = A q + c + B w, y = C q;  N = {}, m = {}",
        core.state_dim(),
        core.input_dim()
    );
    matrix("A", &core.a, &mut out);
    matrix("B", &core.b, &mut out);
    matrix(
        "cᵀ",
        &DMatrix::from_row_slice(1, core.c.len(), core.c.as_slice()),
        &mut out,
    );
    matrix("C", &core.cy, &mut out);
    out
}

/// `playsafe scenario show NAME|FILE`.
pub fn show(name: &str, datasets: &Path) -> Result<(), Failure> {
    let s = Scenario::resolve(name, datasets)?;
    print!("{}", render(&s));
    Ok(())
}

/// `playsafe scenario list`.
pub fn list(datasets: &Path) -> Result<(), Failure> {
    let names = Scenario::list(datasets);
    if names.is_empty() {
        return Err(Failure::Input(anyhow::anyhow!(
            "no scenarios in {} (folders with a scenario.toml)",
            datasets.display()
        )));
    }
    for name in names {
        let s = Scenario::resolve(&name, datasets).with_context(|| format!("scenario {name}"))?;
        let first = s
            .description
            .lines()
            .next()
            .unwrap_or("")
            .trim()
            .to_string();
        println!(
            "{:<20} {}: {}",
            safe(&name),
            s.plant.plant().kind(),
            safe(&first)
        );
    }
    Ok(())
}
