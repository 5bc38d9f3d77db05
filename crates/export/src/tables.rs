//! The numbers an exported controller carries, independent of the language it is written in
//! (DESIGN.md §4.2): the certificate's nominal samples `q*_0 .. q*_(k_g)`, `ω*_0 .. ω*_(k_g−1)`,
//! the gains `K`, the stated ellipses of Init offsets, Init itself, and the certified loop's
//! constants (period, hold, `D`, `E`, grid). Both emitters (`c.rs`, `rust.rs`) print exactly
//! these, so the C library and the Rust crate of one certificate hold the same tables.

use playsafe_certify::Certificate;
use playsafe_plants::{InitDomain, InputBound, Scenario};

use crate::ExportError;

/// The plant kinds with sampled-data certificates, each with its `CoreTransform::plant_input`
/// (`crates/plants/src/kinds/*.rs`), which each emitter writes in its language.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// `u = ω` (`point_mass.rs`).
    PointMass,
    /// `F = R(θ̂) ω`, `R(θ) = [−sin θ, cos θ; cos θ, sin θ]`, `θ = x[4]` (`rigid_object.rs`,
    /// `model.rs::thrust_map`).
    RigidObject,
}

/// Init's domain of offsets `d` (DESIGN.md §2): a box or a disk in the two varied coordinates.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Domain {
    /// `lower ≤ d ≤ upper` componentwise.
    Box {
        /// Lower corner.
        lower: [f64; 2],
        /// Upper corner.
        upper: [f64; 2],
    },
    /// `‖d − center‖₂ ≤ radius`.
    Disk {
        /// Centre.
        center: [f64; 2],
        /// Radius.
        radius: f64,
    },
}

/// The validated tables of one sampled-data certificate. Per-trajectory sample arrays are
/// concatenated; `q_start[i]` and `omega_start[i]` are the rows where trajectory `i` begins.
#[derive(Clone, Debug)]
pub(crate) struct Tables {
    /// The plant's input transform.
    pub kind: Kind,
    /// Plant state dimension (4 or 6).
    pub nx: usize,
    /// Core state dimension (4).
    pub nq: usize,
    /// Input dimension (2).
    pub nu: usize,
    /// Number of trajectories.
    pub ntraj: usize,
    /// `q*_0 .. q*_(k_g)` of every trajectory, `nq` per row.
    pub q: Vec<f64>,
    /// `ω*_0 .. ω*_(k_g−1)` of every trajectory, `nu` per row.
    pub omega: Vec<f64>,
    /// `K` of every trajectory, `nu × nq` row-major.
    pub gain: Vec<f64>,
    /// Ellipse centres, 2 per trajectory.
    pub center: Vec<f64>,
    /// Ellipse matrices, 2 × 2 row-major per trajectory.
    pub m: Vec<f64>,
    /// First row of each trajectory in `q`.
    pub q_start: Vec<u32>,
    /// First row of each trajectory in `omega`.
    pub omega_start: Vec<u32>,
    /// Goal step `k_g` of each trajectory.
    pub goal: Vec<u32>,
    /// Coordinates of the state Init fixes at the base state.
    pub fixed: Vec<u32>,
    /// Coordinates Init varies (the offset `d`).
    pub vary: Vec<u32>,
    /// Init's base state.
    pub base: Vec<f64>,
    /// Init's domain of offsets.
    pub domain: Domain,
    /// Number of `f64` table entries.
    pub doubles: usize,
    /// Number of `u32` table entries.
    pub uints: usize,
    /// The certified loop and the identification, for the documentation.
    pub about: About,
}

/// What the generated documentation states (all numbers already in shortest round-trip form).
#[derive(Clone, Debug)]
pub(crate) struct About {
    /// Scenario name.
    pub scenario: String,
    /// playsafe's version.
    pub version: String,
    /// SHA-256 of the certificate file's bytes.
    pub sha256: String,
    /// Plant kind (`point-mass`, `rigid-object`).
    pub plant: &'static str,
    /// Period `h` (s).
    pub period: String,
    /// State-error bound `E`.
    pub state_error: String,
    /// Disturbance bound `D`.
    pub disturbance: String,
    /// Grid `J` per period.
    pub grid: usize,
    /// The hold (`zoh`).
    pub hold: String,
    /// The input bound, in words.
    pub input_bound: String,
    /// Smallest and largest goal step.
    pub goal_steps: (usize, usize),
    /// `x[i] (name)` of the varied coordinates.
    pub vary_names: Vec<String>,
    /// The base state's entries.
    pub base: Vec<String>,
    /// Init's domain, in words.
    pub domain: String,
}

impl Tables {
    /// Bytes of the tables: 8 per `f64`, 4 per `u32`.
    pub fn bytes(&self) -> usize {
        8 * self.doubles + 4 * self.uints
    }
}

/// A double in Rust's shortest round-trip form, which C and Rust both read back to the same
/// bits (always with a `.` or an exponent, so it is a floating-point literal in both).
pub(crate) fn num(v: f64) -> String {
    format!("{v:?}")
}

fn finite(what: &str, vs: &[f64]) -> Result<(), ExportError> {
    match vs.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(ExportError::Malformed(format!("{what} holds {v}"))),
        None => Ok(()),
    }
}

fn u32_of(what: &str, v: usize) -> Result<u32, ExportError> {
    u32::try_from(v).map_err(|_| ExportError::Malformed(format!("{what} = {v} exceeds 2^32 − 1")))
}

fn pair(what: &str, v: &[f64]) -> Result<[f64; 2], ExportError> {
    match v {
        [a, b] => Ok([*a, *b]),
        _ => Err(ExportError::Malformed(format!(
            "{what} has {} entries, expected 2",
            v.len()
        ))),
    }
}

/// The tables of `cert` (already checked by the sampled loop's preconditions) for `scenario`;
/// every shape and every number is checked again here, so neither emitter can print a
/// malformed table.
pub(crate) fn tables(
    cert: &Certificate,
    scenario: &Scenario,
    kind: Kind,
    sha256: &str,
    version: &str,
) -> Result<Tables, ExportError> {
    let sampled = cert.sampled.as_ref().ok_or(ExportError::ContinuousTime)?;
    let init = &scenario.init;
    let nx = init.base_state.len();
    let (nq, nu) = (4usize, 2usize);
    let expect_nx = match kind {
        Kind::PointMass => 4,
        Kind::RigidObject => 6,
    };
    if nx != expect_nx {
        return Err(ExportError::Malformed(format!(
            "the plant state has {nx} coordinates, expected {expect_nx}"
        )));
    }
    if init.dim() != 2 {
        return Err(ExportError::Malformed(format!(
            "Init varies {} coordinates; the export serves a 2-D Init by its ellipses",
            init.dim()
        )));
    }
    if cert.trajectories.is_empty() {
        return Err(ExportError::Malformed("no trajectory".into()));
    }
    let ntraj = cert.trajectories.len();
    let (mut q, mut omega, mut gain, mut center, mut m) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut q_start, mut omega_start, mut goal) = (vec![], vec![], vec![]);
    for (i, t) in cert.trajectories.iter().enumerate() {
        let kg = t.goal_step;
        if kg == 0 || kg > t.omega.len() || t.q.len() < kg + 1 {
            return Err(ExportError::Malformed(format!(
                "trajectory {i}: goal step {kg} with {} samples",
                t.q.len()
            )));
        }
        let bad = |what: &str| ExportError::Malformed(format!("trajectory {i}: {what}"));
        if t.q[..=kg].iter().any(|r| r.len() != nq) || t.omega[..kg].iter().any(|r| r.len() != nu) {
            return Err(bad("nominal samples of the wrong size"));
        }
        if t.k.len() != nu || t.k.iter().any(|r| r.len() != nq) {
            return Err(bad("K must be 2 × 4"));
        }
        let e = &t.ellipse;
        if e.center.len() != 2 || e.m.len() != 2 || e.m.iter().any(|r| r.len() != 2) {
            return Err(bad("the ellipse must be 2-D"));
        }
        q_start.push(u32_of("q* rows", q.len() / nq)?);
        omega_start.push(u32_of("ω* rows", omega.len() / nu)?);
        goal.push(u32_of("k_g", kg)?);
        q.extend(t.q[..=kg].iter().flatten());
        omega.extend(t.omega[..kg].iter().flatten());
        gain.extend(t.k.iter().flatten());
        center.extend(&e.center);
        m.extend(e.m.iter().flatten());
    }
    finite("q*", &q)?;
    finite("ω*", &omega)?;
    finite("K", &gain)?;
    finite("an ellipse centre", &center)?;
    finite("an ellipse matrix", &m)?;
    finite("Init's base state", init.base_state.as_slice())?;
    let fixed: Vec<u32> = (0..nx)
        .filter(|i| !init.vary.contains(i))
        .map(|i| i as u32)
        .collect();
    let vary: Vec<u32> = init.vary.iter().map(|&i| i as u32).collect();
    let (domain, domain_doubles, domain_doc) = match &init.domain {
        InitDomain::Box { lower, upper } => {
            let (lower, upper) = (pair("Init's box", lower)?, pair("Init's box", upper)?);
            finite("Init's box", &lower)?;
            finite("Init's box", &upper)?;
            let doc = format!(
                "the box [{}, {}] x [{}, {}]",
                num(lower[0]),
                num(upper[0]),
                num(lower[1]),
                num(upper[1])
            );
            (Domain::Box { lower, upper }, 4, doc)
        }
        InitDomain::Disk { center, radius } => {
            let center = pair("Init's disk", center)?;
            finite("Init's disk", &center)?;
            finite("Init's disk", &[*radius])?;
            let doc = format!(
                "the disk of centre ({}, {}) and radius {}",
                num(center[0]),
                num(center[1]),
                num(*radius)
            );
            let radius = *radius;
            (Domain::Disk { center, radius }, 3, doc)
        }
    };
    let base: Vec<f64> = init.base_state.iter().copied().collect();
    let doubles = q.len() + omega.len() + gain.len() + center.len() + m.len() + nx + domain_doubles;
    let uints = q_start.len() + omega_start.len() + goal.len() + vary.len() + fixed.len();
    let names = scenario.plant.plant().state_names();
    let input_bound = match &scenario.input {
        InputBound::Norm { max } => format!("||u||_2 <= {}", num(*max)),
        InputBound::Box { lower, upper } => format!(
            "componentwise {:?} <= u <= {:?}",
            lower.iter().map(|v| num(*v)).collect::<Vec<_>>(),
            upper.iter().map(|v| num(*v)).collect::<Vec<_>>()
        ),
    };
    let steps = cert.trajectories.iter().map(|t| t.goal_step);
    let about = About {
        scenario: scenario.name.clone(),
        version: version.to_string(),
        sha256: sha256.to_string(),
        plant: scenario.plant.plant().kind(),
        period: num(sampled.period),
        state_error: num(sampled.state_error),
        disturbance: num(sampled.disturbance),
        grid: sampled.grid,
        hold: sampled.hold.to_string(),
        input_bound,
        goal_steps: (steps.clone().min().unwrap_or(0), steps.max().unwrap_or(0)),
        vary_names: init
            .vary
            .iter()
            .map(|&i| format!("x[{i}] ({})", names.get(i).copied().unwrap_or("?")))
            .collect(),
        base: base.iter().map(|v| num(*v)).collect(),
        domain: domain_doc,
    };
    Ok(Tables {
        kind,
        nx,
        nq,
        nu,
        ntraj,
        q,
        omega,
        gain,
        center,
        m,
        q_start,
        omega_start,
        goal,
        fixed,
        vary,
        base,
        domain,
        doubles,
        uints,
        about,
    })
}

/// How an array literal opens and closes: C's braces.
pub(crate) const C_BRACES: (&str, &str) = ("{ ", " }");
/// Rust's brackets.
pub(crate) const RUST_BRACKETS: (&str, &str) = ("[", "]");

/// `values` in nested brackets of `shape` (`[2, 4]` in C: `{ { a, b, c, d }, { e, f, g, h } }`).
pub(crate) fn nest(values: &[f64], shape: &[usize], brackets: (&str, &str)) -> String {
    let (open, close) = brackets;
    let inner: Vec<String> = match shape {
        [] | [_] => values.iter().map(|v| num(*v)).collect(),
        [_, rest @ ..] => {
            let per: usize = rest.iter().product();
            values
                .chunks(per.max(1))
                .map(|c| nest(c, rest, brackets))
                .collect()
        }
    };
    format!("{open}{}{close}", inner.join(", "))
}

/// Rows of an array of element shape `shape`, one element a line, each followed by its
/// comment.
pub(crate) fn rows(
    out: &mut String,
    values: &[f64],
    shape: &[usize],
    brackets: (&str, &str),
    comment: impl Fn(usize) -> String,
) {
    let per: usize = shape.iter().product();
    for (i, chunk) in values.chunks(per.max(1)).enumerate() {
        out.push_str(&format!(
            "    {}, {}\n",
            nest(chunk, shape, brackets),
            comment(i)
        ));
    }
}

/// Row `i` of a concatenated per-trajectory table as `trajectory:sample`, for comments.
pub(crate) fn row_label(starts: &[u32], i: usize) -> String {
    let t = starts.iter().rposition(|&st| st as usize <= i).unwrap_or(0);
    format!("{t}:{}", i - starts[t] as usize)
}
