//! The checker's own reading of the certificate format `playsafe-cert/1`: serde types written
//! from the JSON Schema, and a first pass over the raw JSON that rejects duplicate keys and
//! numbers outside the sane range before anything is built from them.

use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::fmt;

/// Largest magnitude of a number accepted in a certificate.
pub const MAX_ABS: f64 = 1e12;

/// A JSON tree that is only checked: no duplicate keys, every number finite, normal (or 0) and
/// at most [`MAX_ABS`] in magnitude.
pub struct Sane;

impl<'de> Deserialize<'de> for Sane {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Sane, D::Error> {
        d.deserialize_any(SaneVisitor)
    }
}

struct SaneVisitor;

fn num<E: de::Error>(x: f64) -> Result<Sane, E> {
    if !x.is_finite() || x.abs() > MAX_ABS {
        Err(E::custom(format!(
            "number {x:e} outside the accepted range |x| ≤ 1e12"
        )))
    } else if x.is_subnormal() {
        Err(E::custom(format!("subnormal number {x:e} rejected")))
    } else {
        Ok(Sane)
    }
}

impl<'de> Visitor<'de> for SaneVisitor {
    type Value = Sane;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("JSON")
    }
    fn visit_bool<E: de::Error>(self, _: bool) -> Result<Sane, E> {
        Ok(Sane)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Sane, E> {
        num(v as f64)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Sane, E> {
        num(v as f64)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Sane, E> {
        num(v)
    }
    fn visit_str<E: de::Error>(self, _: &str) -> Result<Sane, E> {
        Ok(Sane)
    }
    fn visit_unit<E: de::Error>(self) -> Result<Sane, E> {
        Ok(Sane)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut s: A) -> Result<Sane, A::Error> {
        while s.next_element::<Sane>()?.is_some() {}
        Ok(Sane)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Sane, A::Error> {
        let mut keys = HashSet::new();
        while let Some(k) = m.next_key::<String>()? {
            if !keys.insert(k.clone()) {
                return Err(de::Error::custom(format!("duplicate key \"{k}\"")));
            }
            m.next_value::<Sane>()?;
        }
        Ok(Sane)
    }
}

/// A whole certificate.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct Cert {
    pub format: String,
    pub generator: Generator,
    pub scenario: Scenario,
    pub trajectories: Vec<Traj>,
    pub candidates_considered: u64,
    pub coverage: Coverage,
    /// The sampled-data loop of a robust certificate (DESIGN.md §4.2); absent for a
    /// continuous-time one (§4).
    #[serde(default)]
    pub sampled: Option<Sampled>,
}

/// The sampled-data loop a robust certificate covers (DESIGN.md §4.2).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sampled {
    /// The control period; must equal the scenario's `h`.
    pub period: f64,
    /// Must be `"zero-order"`.
    pub hold: String,
    /// `D`: the disturbance bound on the plant input.
    pub disturbance: f64,
    /// `E`: the state-error bound.
    pub state_error: f64,
    /// `J`: grid points in `[0, h)` on which `μ` is checked.
    pub grid: u64,
}

/// The per-trajectory constants of a sampled tube (DESIGN.md §4.2, the table of claims).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampledTube {
    pub growth: f64,
    pub bk_pp: f64,
    pub bk_2p: f64,
    pub b_2p: f64,
    pub k_norm: f64,
    pub lambda: f64,
    pub mu: f64,
    pub beta: f64,
    pub gamma: f64,
    /// The rigid object's bound on `|θ̇|` over the tube; absent for the point mass.
    #[serde(default)]
    pub thetadot_max: Option<f64>,
}

/// The writer of the certificate (not checked).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct Generator {
    pub program: String,
    pub version: String,
    pub options: String,
}

/// The scenario.
#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct Scenario {
    pub name: String,
    pub plant: serde_json::Map<String, serde_json::Value>,
    pub h: f64,
    pub t_max: f64,
    pub init: Init,
    pub goal: Set,
    #[serde(rename = "unsafe")]
    pub unsafe_sets: Vec<Set>,
    pub input: Input,
}

/// Init: `x0(d)` = `base_state` with `x[vary[j]] = d_j`, `d ∈ domain`.
#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Init {
    pub vary: Vec<usize>,
    pub domain: Domain,
    pub base_state: Vec<f64>,
    pub extension: Vec<f64>,
}

/// The domain `D` of Init offsets.
#[derive(Deserialize, Serialize)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
pub enum Domain {
    /// A box.
    Box { lower: Vec<f64>, upper: Vec<f64> },
    /// A disk.
    Disk { center: Vec<f64>, radius: f64 },
}

/// A closed convex output set.
#[derive(Deserialize, Serialize)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
pub enum Set {
    /// `‖y − center‖ ≤ radius`.
    Disk { center: [f64; 2], radius: f64 },
    /// A convex polygon, vertices counter-clockwise.
    Polygon { vertices: Vec<[f64; 2]> },
}

/// The input bound.
#[derive(Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
#[allow(dead_code)]
pub enum Input {
    /// `‖ω‖ ≤ max`.
    Norm { max: f64 },
    /// Componentwise bounds.
    Box { lower: Vec<f64>, upper: Vec<f64> },
}

/// A trajectory's source.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct Source {
    pub file: String,
    pub sha256: String,
    pub episode: u64,
    pub kind: String,
    pub name: String,
}

/// One certified trajectory.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Traj {
    pub id: u64,
    pub source: Source,
    pub init_offset: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub omega: Vec<Vec<f64>>,
    pub goal_step: u64,
    #[serde(rename = "K")]
    pub k: Vec<Vec<f64>>,
    #[serde(rename = "P")]
    pub p: Vec<Vec<f64>>,
    pub alpha: f64,
    pub r0: f64,
    pub sigma_y: f64,
    pub sigma_u: f64,
    /// Per-coordinate gains: `|e_i| ≤ r σ_q[i]` whenever `‖e‖_P ≤ r` (the flat plants' only,
    /// `N` of them; absent, i.e. empty, for the 4-state plants).
    #[serde(default)]
    pub sigma_q: Vec<f64>,
    pub ellipse: Ellipse,
    /// The sampled tube's constants: present exactly when the certificate has a top-level
    /// `sampled` (DESIGN.md §4.2).
    #[serde(default)]
    pub sampled: Option<SampledTube>,
}

/// The stated covered ellipse `{d : (d − center)ᵀ m (d − center) ≤ 1}`: both fields are
/// checked against what they derive from (`init_offset`; `ΠᵀPΠ / r_0²`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct Ellipse {
    pub center: Vec<f64>,
    pub m: Vec<Vec<f64>>,
}

/// The cover proof.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct Coverage {
    pub covered_fraction: f64,
    pub complete: bool,
    pub cells: Vec<Cell>,
}

/// One cell: a box of `D`, `p` entries per corner (`p` = 2, or 3 for an Init over a heading,
/// checked before use by `cover::check_dims`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cell {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub verdict: String,
    #[serde(default)]
    pub trajectory: Option<u64>,
    /// An Init over a heading (DESIGN.md §2): a covered cell's bound on the velocity part of
    /// its start error, `ρ ≥ ‖(0, w)‖_P` over the cell's heading interval; absent otherwise.
    #[serde(default)]
    pub rho: Option<f64>,
}
