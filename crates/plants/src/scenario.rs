//! Scenarios: a plant with its parameters, the sets Init, Goal and Unsafe, the input bound, the
//! nominal step `h` and the deadline `T_max` (DESIGN.md §1, §3). Scenarios live in
//! `datasets/<scenario>/scenario.toml`; the format is documented in `datasets/README.md`.
//!
//! Loading validates everything and reports the first problem with the file, the key and the
//! value, e.g. `datasets/x/scenario.toml: unsafe[2].radius = -0.3: must be positive`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::DVector;
use serde::Deserialize;

use crate::geometry::{ConvexPolygon, Point, Region};
use crate::model::PlantModel;
use crate::transform::CoreTransform;

/// A scenario file could not be read or is not a valid scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not TOML of the scenario schema (unknown key, wrong type, missing key).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The TOML parser's message, with line and column.
        message: String,
    },
    /// A key holds a value that is not allowed.
    #[error("{file}: {key} = {value}: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// The key path, e.g. `init.lower[1]`.
        key: String,
        /// The offending value as written.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// No scenario of this name in the datasets folder, and no such file.
    #[error("no scenario `{name}`: neither a file nor {tried}; known scenarios: {known}")]
    NotFound {
        /// The name or path asked for.
        name: String,
        /// The path tried.
        tried: String,
        /// Scenarios found in the datasets folder.
        known: String,
    },
}

/// The set of initial states: a box or disk `D ⊂ R^p` of the coordinates `vary` of `x`, the
/// other coordinates fixed (DESIGN.md §2: `d ∈ D` parametrises `x0(d)`).
#[derive(Clone, Debug, PartialEq)]
pub struct InitSet {
    /// Indices into `x` of the varied coordinates, in the order of `d`.
    pub vary: Vec<usize>,
    /// Names of the varied coordinates.
    pub vary_names: Vec<String>,
    /// The domain `D` of `d`.
    pub domain: InitDomain,
    /// The full state with the fixed coordinates set (varied coordinates hold 0).
    pub base_state: DVector<f64>,
    /// The controller's dynamic-extension state at the start (quadrotor: `(u1, u1')`; empty
    /// for static feedback linearization).
    pub extension: DVector<f64>,
}

/// The domain `D` of the Init parameters `d`.
#[derive(Clone, Debug, PartialEq)]
pub enum InitDomain {
    /// `lower ≤ d ≤ upper` componentwise.
    Box {
        /// Lower corner.
        lower: Vec<f64>,
        /// Upper corner.
        upper: Vec<f64>,
    },
    /// `‖d − center‖ ≤ radius` (only for `p = 2`).
    Disk {
        /// Centre.
        center: Vec<f64>,
        /// Radius.
        radius: f64,
    },
}

impl InitSet {
    /// Dimension `p` of `d`.
    pub fn dim(&self) -> usize {
        self.vary.len()
    }

    /// The initial plant state `x0(d)`.
    pub fn state(&self, d: &[f64]) -> DVector<f64> {
        let mut x = self.base_state.clone();
        for (&i, &v) in self.vary.iter().zip(d) {
            x[i] = v;
        }
        x
    }

    /// Whether `d ∈ D`.
    pub fn contains(&self, d: &[f64]) -> bool {
        d.len() == self.dim()
            && match &self.domain {
                InitDomain::Box { lower, upper } => d
                    .iter()
                    .zip(lower.iter().zip(upper))
                    .all(|(v, (lo, hi))| lo <= v && v <= hi),
                InitDomain::Disk { center, radius } => {
                    d.iter()
                        .zip(center)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt()
                        <= *radius
                }
            }
    }

    /// The centre of `D`.
    pub fn center(&self) -> Vec<f64> {
        match &self.domain {
            InitDomain::Box { lower, upper } => lower
                .iter()
                .zip(upper)
                .map(|(a, b)| 0.5 * (a + b))
                .collect(),
            InitDomain::Disk { center, .. } => center.clone(),
        }
    }

    /// The half-widths of `D` per offset (a disk's radius on every axis).
    pub fn half_widths(&self) -> Vec<f64> {
        match &self.domain {
            InitDomain::Box { lower, upper } => lower
                .iter()
                .zip(upper)
                .map(|(a, b)| 0.5 * (b - a))
                .collect(),
            InitDomain::Disk { center, radius } => vec![*radius; center.len()],
        }
    }

    /// The output image `{h(x0(d)) : d ∈ D}` as a convex region, for plants whose output
    /// selects state coordinates `out`.
    pub fn output_image(&self, out: &[usize]) -> Region {
        let pos = |o: usize| self.vary.iter().position(|&i| i == o);
        let (pa, pb) = (pos(out[0]), pos(out[1]));
        if let (InitDomain::Disk { center, radius }, Some(ia), Some(ib)) = (&self.domain, pa, pb) {
            return Region::Disk {
                center: [center[ia], center[ib]],
                radius: *radius,
            };
        }
        // Otherwise the image is the product of the coordinates' ranges (a box, possibly
        // degenerate), or a subset of it for a disk varying one output coordinate.
        let range = |o: usize, p: Option<usize>| match (p, &self.domain) {
            (None, _) => (self.base_state[o], self.base_state[o]),
            (Some(i), InitDomain::Box { lower, upper }) => (lower[i], upper[i]),
            (Some(i), InitDomain::Disk { center, radius }) => {
                (center[i] - radius, center[i] + radius)
            }
        };
        let (a, b) = (range(out[0], pa), range(out[1], pb));
        Region::Polygon(ConvexPolygon::from_box([a.0, b.0], [a.1, b.1]))
    }
}

/// The constraint on the plant input `u` (DESIGN.md §2, condition 3).
#[derive(Clone, Debug, PartialEq)]
pub enum InputBound {
    /// `‖u‖₂ ≤ max`.
    Norm {
        /// The bound.
        max: f64,
    },
    /// `lower ≤ u ≤ upper` componentwise.
    Box {
        /// Lower bounds.
        lower: Vec<f64>,
        /// Upper bounds.
        upper: Vec<f64>,
    },
}

impl InputBound {
    /// Signed margin of `u`: the distance to the boundary of the admissible set, negative
    /// outside (for a box, the smallest per-component slack).
    pub fn margin(&self, u: &[f64]) -> f64 {
        match self {
            InputBound::Norm { max } => max - u.iter().map(|v| v * v).sum::<f64>().sqrt(),
            InputBound::Box { lower, upper } => u
                .iter()
                .zip(lower.iter().zip(upper))
                .map(|(v, (lo, hi))| (v - lo).min(hi - v))
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// Whether `u` is admissible.
    pub fn contains(&self, u: &[f64]) -> bool {
        self.margin(u) >= 0.0
    }
}

/// A validated scenario (DESIGN.md §1, §3).
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Identifier, e.g. `rigid-object`.
    pub name: String,
    /// One paragraph saying what the scenario is and where its numbers come from.
    pub description: String,
    /// The file it was read from, if any.
    pub file: Option<PathBuf>,
    /// The file's full text (recorded in every dataset made for the scenario, DESIGN.md §6).
    pub source_text: String,
    /// The plant and its parameters.
    pub plant: PlantModel,
    /// Nominal time step `h` (s) of recorded and planned trajectories.
    pub h: f64,
    /// Deadline `T_max` (s) for entering Goal.
    pub t_max: f64,
    /// Initial states.
    pub init: InitSet,
    /// `GoalOutput`.
    pub goal: Region,
    /// `UnsafeOutput`, a union of convex regions (possibly none).
    pub unsafe_sets: Vec<Region>,
    /// Constraint on the plant input.
    pub input: InputBound,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[serde(default)]
    description: String,
    h: f64,
    t_max: f64,
    plant: toml::Table,
    init: RawInit,
    goal: RawRegion,
    #[serde(default, rename = "unsafe")]
    unsafe_sets: Vec<RawRegion>,
    input: RawInput,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInit {
    vary: Vec<String>,
    shape: String,
    lower: Option<Vec<f64>>,
    upper: Option<Vec<f64>>,
    center: Option<Vec<f64>>,
    radius: Option<f64>,
    fixed: BTreeMap<String, f64>,
    #[serde(default)]
    extension: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRegion {
    shape: String,
    center: Option<Vec<f64>>,
    radius: Option<f64>,
    lower: Option<Vec<f64>>,
    upper: Option<Vec<f64>>,
    vertices: Option<Vec<Vec<f64>>>,
    normals: Option<Vec<Vec<f64>>>,
    offsets: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInput {
    kind: String,
    max: Option<f64>,
    lower: Option<Vec<f64>>,
    upper: Option<Vec<f64>>,
}

/// Validation context: the file name for error messages.
struct Ctx<'a> {
    file: &'a str,
}

/// The `[plant]` table of a scenario, read for a plant kind's [`crate::kinds::KindEntry`].
struct PlantParams<'a> {
    cx: &'a Ctx<'a>,
    table: &'a toml::Table,
    kind: &'a str,
}

impl PlantParams<'_> {
    fn value(&self, key: &str, v: Option<&toml::Value>) -> Result<f64, ScenarioError> {
        let kind = self.kind;
        let v = match v {
            Some(toml::Value::Float(f)) => *f,
            Some(toml::Value::Integer(i)) => *i as f64,
            Some(other) => return Err(self.cx.err(key, other, "must be a number")),
            None => {
                return Err(self
                    .cx
                    .err(key, "(missing)", format!("the {kind} plant needs it")))
            }
        };
        self.cx.finite(key, v)
    }
}

/// Relative growth (Unsafe) or shrink (Goal) of a `halfplanes` set's f64 polygon about its
/// centroid: far above the rounding of its vertices (a few ulps of the offsets over the sine
/// of the angle between adjacent normals), far below any length that matters.
pub const HALFPLANE_ROUNDING: f64 = 1e-9;

impl crate::kinds::Params for PlantParams<'_> {
    fn number(&self, name: &str) -> Result<f64, ScenarioError> {
        self.value(&format!("plant.{name}"), self.table.get(name))
    }
    fn positive(&self, name: &str) -> Result<f64, ScenarioError> {
        self.cx
            .positive(&format!("plant.{name}"), self.number(name)?)
    }
    fn reject(&self, name: &str, value: &str, why: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.cx.file.to_string(),
            key: format!("plant.{name}"),
            value: value.to_string(),
            reason: why.to_string(),
        }
    }
    fn pair(&self, name: &str, shape: &str) -> Result<[f64; 2], ScenarioError> {
        match self.table.get(name) {
            Some(toml::Value::Array(a)) if a.len() == 2 => Ok([
                self.value(&format!("plant.{name}[0]"), a.first())?,
                self.value(&format!("plant.{name}[1]"), a.get(1))?,
            ]),
            other => Err(self
                .cx
                .err(format!("plant.{name}"), other, format!("must be {shape}"))),
        }
    }
}

impl Ctx<'_> {
    fn err(
        &self,
        key: impl Into<String>,
        value: impl std::fmt::Debug,
        reason: impl Into<String>,
    ) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_string(),
            key: key.into(),
            value: format!("{value:?}"),
            reason: reason.into(),
        }
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(key, v, "must be a finite number"))
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, v, "must be a positive finite number"))
        }
    }

    fn required<T: Clone>(
        &self,
        key: &str,
        v: &Option<T>,
        shape: &str,
    ) -> Result<T, ScenarioError> {
        v.clone().ok_or_else(|| ScenarioError::Invalid {
            file: self.file.to_string(),
            key: key.to_string(),
            value: "(missing)".into(),
            reason: format!("required for shape \"{shape}\""),
        })
    }

    fn vector(&self, key: &str, v: &[f64], len: usize) -> Result<Vec<f64>, ScenarioError> {
        if v.len() != len {
            return Err(self.err(key, v, format!("must have {len} entries, has {}", v.len())));
        }
        for (i, &x) in v.iter().enumerate() {
            self.finite(&format!("{key}[{i}]"), x)?;
        }
        Ok(v.to_vec())
    }

    fn point(&self, key: &str, v: &[f64]) -> Result<Point, ScenarioError> {
        let v = self.vector(key, v, 2)?;
        Ok([v[0], v[1]])
    }

    fn unused(&self, key: &str, present: bool, shape: &str) -> Result<(), ScenarioError> {
        if present {
            Err(ScenarioError::Invalid {
                file: self.file.to_string(),
                key: key.to_string(),
                value: "(given)".into(),
                reason: format!("not used by shape \"{shape}\"; remove it"),
            })
        } else {
            Ok(())
        }
    }

    fn region(&self, key: &str, r: &RawRegion) -> Result<Region, ScenarioError> {
        let k = |f: &str| format!("{key}.{f}");
        let shape = r.shape.as_str();
        let region = match shape {
            "disk" => {
                for (f, p) in [
                    ("lower", r.lower.is_some()),
                    ("upper", r.upper.is_some()),
                    ("vertices", r.vertices.is_some()),
                    ("normals", r.normals.is_some()),
                    ("offsets", r.offsets.is_some()),
                ] {
                    self.unused(&k(f), p, shape)?;
                }
                let center = self.point(
                    &k("center"),
                    &self.required(&k("center"), &r.center, shape)?,
                )?;
                let radius =
                    self.positive(&k("radius"), self.required(&k("radius"), &r.radius, shape)?)?;
                Region::Disk { center, radius }
            }
            "box" => {
                for (f, p) in [
                    ("center", r.center.is_some()),
                    ("radius", r.radius.is_some()),
                    ("vertices", r.vertices.is_some()),
                    ("normals", r.normals.is_some()),
                    ("offsets", r.offsets.is_some()),
                ] {
                    self.unused(&k(f), p, shape)?;
                }
                let lower =
                    self.point(&k("lower"), &self.required(&k("lower"), &r.lower, shape)?)?;
                let upper =
                    self.point(&k("upper"), &self.required(&k("upper"), &r.upper, shape)?)?;
                for i in 0..2 {
                    if lower[i] >= upper[i] {
                        return Err(self.err(
                            format!("{key}.upper[{i}]"),
                            upper[i],
                            format!("must exceed lower[{i}] = {}", lower[i]),
                        ));
                    }
                }
                Region::Polygon(ConvexPolygon::from_box(lower, upper))
            }
            "polygon" => {
                for (f, p) in [
                    ("center", r.center.is_some()),
                    ("radius", r.radius.is_some()),
                    ("lower", r.lower.is_some()),
                    ("upper", r.upper.is_some()),
                    ("normals", r.normals.is_some()),
                    ("offsets", r.offsets.is_some()),
                ] {
                    self.unused(&k(f), p, shape)?;
                }
                let raw = self.required(&k("vertices"), &r.vertices, shape)?;
                let pts = raw
                    .iter()
                    .enumerate()
                    .map(|(i, v)| self.point(&format!("{key}.vertices[{i}]"), v))
                    .collect::<Result<Vec<_>, _>>()?;
                Region::Polygon(
                    ConvexPolygon::from_vertices(&pts)
                        .map_err(|e| self.err(k("vertices"), &raw, e.to_string()))?,
                )
            }
            "halfplanes" => {
                for (f, p) in [
                    ("center", r.center.is_some()),
                    ("radius", r.radius.is_some()),
                    ("lower", r.lower.is_some()),
                    ("upper", r.upper.is_some()),
                    ("vertices", r.vertices.is_some()),
                ] {
                    self.unused(&k(f), p, shape)?;
                }
                let raw = self.required(&k("normals"), &r.normals, shape)?;
                let normals = raw
                    .iter()
                    .enumerate()
                    .map(|(i, v)| self.point(&format!("{key}.normals[{i}]"), v))
                    .collect::<Result<Vec<_>, _>>()?;
                let offsets = self.required(&k("offsets"), &r.offsets, shape)?;
                let offsets = self.vector(&k("offsets"), &offsets, normals.len())?;
                let poly = ConvexPolygon::from_halfplanes(&normals, &offsets)
                    .map_err(|e| self.err(k("normals"), &raw, e.to_string()))?;
                // The f64 vertices are within rounding of the exact ones; an Unsafe set is
                // grown and Goal shrunk by a relative 1e-9 about the centroid, so that the
                // polygon a certificate embeds contains the exact Unsafe set (lies inside the
                // exact Goal), as the checker verifies exactly (DESIGN.md §4.1).
                let grow = if key == "goal" {
                    1.0 - HALFPLANE_ROUNDING
                } else {
                    1.0 + HALFPLANE_ROUNDING
                };
                Region::Polygon(poly.scaled(grow))
            }
            other => {
                return Err(self.err(
                    k("shape"),
                    other,
                    "must be one of \"disk\", \"box\", \"polygon\", \"halfplanes\"",
                ));
            }
        };
        if !(region.area() > 0.0) {
            return Err(self.err(key, shape, "the set is empty (zero area)"));
        }
        Ok(region)
    }
}

impl Scenario {
    /// Most steps `T_max / h` a scenario may have (issue 18: every plan, run and certificate
    /// holds one sample per step, so a scenario file must not be able to state a billion; the
    /// shipped scenarios have 600–1,250).
    pub const MAX_STEPS: usize = 100_000;

    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        // A regular file (a FIFO is refused, not waited on) of at most 1 MiB.
        let text = playsafe_output::read_text_capped(path, 1 << 20, "a scenario file").map_err(
            |source| ScenarioError::Io {
                file: path.display().to_string(),
                source,
            },
        )?;
        let mut s = Self::parse(&text, &path.display().to_string())?;
        s.file = Some(path.to_path_buf());
        Ok(s)
    }

    /// Finds a scenario by file path, or by name as `<datasets>/<name>/scenario.toml`.
    pub fn resolve(name_or_path: &str, datasets: &Path) -> Result<Self, ScenarioError> {
        // Anything but a folder is loaded, so that a FIFO or device gets `load`'s clear refusal.
        let exists = |p: &Path| std::fs::metadata(p).is_ok_and(|m| !m.is_dir());
        let as_path = Path::new(name_or_path);
        if exists(as_path) {
            return Self::load(as_path);
        }
        let candidate = datasets.join(name_or_path).join("scenario.toml");
        if exists(&candidate) {
            return Self::load(&candidate);
        }
        Err(ScenarioError::NotFound {
            name: name_or_path.to_string(),
            tried: candidate.display().to_string(),
            known: Self::list(datasets).join(", "),
        })
    }

    /// Names of the scenarios in a datasets folder (sub-folders with a `scenario.toml`), sorted;
    /// none if the folder cannot be read ([`Scenario::discover`] says why).
    pub fn list(datasets: &Path) -> Vec<String> {
        Self::discover(datasets).unwrap_or_default()
    }

    /// The scenarios of a datasets folder: the names of its sub-folders that hold a
    /// `scenario.toml` (DESIGN.md §3: `datasets/<scenario>/scenario.toml`), sorted by name, so
    /// that every command that walks all scenarios (`playsafe demo`, `scenario list`) sees the
    /// same ones in the same order. An unreadable folder is an error; a folder without
    /// scenarios gives none. Sub-folders are listed by [`crate::walk::subfolders`]: a linked
    /// scenario folder counts, but one folder reached under two names (a link beside the real
    /// folder, `self -> .`) is one scenario, under its real name.
    pub fn discover(datasets: &Path) -> Result<Vec<String>, ScenarioError> {
        let dirs = crate::walk::subfolders(datasets).map_err(|e| ScenarioError::Io {
            file: e.path.display().to_string(),
            source: e.source,
        })?;
        let mut names: Vec<String> = dirs
            .iter()
            .filter(|d| d.join("scenario.toml").is_file())
            .filter_map(|d| d.file_name()?.to_str().map(str::to_string))
            .collect();
        names.sort();
        Ok(names)
    }

    /// Parses and validates scenario text; `origin` names it in error messages.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let cx = Ctx { file: origin };
        if raw.name.is_empty()
            || !raw
                .name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        {
            return Err(cx.err(
                "name",
                &raw.name,
                "must be non-empty lowercase letters, digits and '-'",
            ));
        }
        let h = cx.positive("h", raw.h)?;
        let t_max = cx.positive("t_max", raw.t_max)?;
        if h > t_max {
            return Err(cx.err("h", h, format!("must not exceed t_max = {t_max}")));
        }
        if t_max / h > Self::MAX_STEPS as f64 {
            return Err(cx.err(
                "t_max",
                t_max,
                format!(
                    "is {:.3e} steps of h = {h:?} s; at most {} steps T_max / h are supported \
                     (every run, plan and certificate holds one sample per step)",
                    t_max / h,
                    Self::MAX_STEPS
                ),
            ));
        }
        let model = Self::plant(&cx, &raw.plant)?;
        let plant = model.plant();
        if plant.output_dim() != 2 {
            return Err(cx.err(
                "plant.kind",
                plant.kind(),
                "playsafe's sets live in a 2-D output space",
            ));
        }
        let init = Self::init(&cx, &raw.init, &model)?;
        let goal = cx.region("goal", &raw.goal)?;
        let unsafe_sets = raw
            .unsafe_sets
            .iter()
            .enumerate()
            .map(|(i, r)| cx.region(&format!("unsafe[{i}]"), r))
            .collect::<Result<Vec<_>, _>>()?;
        let input = Self::input(&cx, &raw.input, plant.input_dim())?;
        // A bound the plant kind cannot plan with is refused here, with the kind's reason.
        model
            .seam()
            .input_rule(&input)
            .map_err(|why| cx.err("input", &input, why))?;
        let image = init.output_image(plant.output_coords());
        for (i, u) in unsafe_sets.iter().enumerate() {
            if image.intersects(u) {
                return Err(cx.err(
                    format!("unsafe[{i}]"),
                    u,
                    format!("intersects the output image of Init ({image:?}); Init must be safe"),
                ));
            }
        }
        Ok(Scenario {
            name: raw.name,
            description: raw.description.trim().to_string(),
            file: None,
            source_text: text.to_string(),
            plant: model,
            h,
            t_max,
            init,
            goal,
            unsafe_sets,
            input,
        })
    }

    fn plant(cx: &Ctx, table: &toml::Table) -> Result<PlantModel, ScenarioError> {
        let kind = match table.get("kind") {
            Some(toml::Value::String(k)) => k.as_str(),
            Some(other) => return Err(cx.err("plant.kind", other, "must be a string")),
            None => return Err(cx.err("plant.kind", "(missing)", "name the plant kind")),
        };
        let Some(entry) = crate::kinds::entry(kind) else {
            let known: Vec<String> = crate::kinds::KINDS
                .iter()
                .map(|k| format!("{:?}", k.name))
                .collect();
            return Err(cx.err(
                "plant.kind",
                kind,
                format!("unknown plant; known: {}", known.join(", ")),
            ));
        };
        let params = entry.params;
        for key in table.keys() {
            if key != "kind" && !params.contains(&key.as_str()) {
                return Err(cx.err(
                    format!("plant.{key}"),
                    &table[key],
                    format!(
                        "unknown parameter; the {kind} plant has ({})",
                        params.join(", ")
                    ),
                ));
            }
        }
        (entry.parse)(&PlantParams { cx, table, kind })
    }

    fn init(cx: &Ctx, raw: &RawInit, model: &PlantModel) -> Result<InitSet, ScenarioError> {
        let plant = model.plant();
        let names = plant.state_names();
        let all = names.join(", ");
        if raw.vary.is_empty() {
            return Err(cx.err(
                "init.vary",
                &raw.vary,
                "must name at least one state coordinate",
            ));
        }
        let mut vary = Vec::new();
        for (i, v) in raw.vary.iter().enumerate() {
            let idx = names.iter().position(|n| n == v).ok_or_else(|| {
                cx.err(
                    format!("init.vary[{i}]"),
                    v,
                    format!("unknown coordinate; the {} state is ({all})", plant.kind()),
                )
            })?;
            if vary.contains(&idx) {
                return Err(cx.err(format!("init.vary[{i}]"), v, "listed twice"));
            }
            vary.push(idx);
        }
        let mut base = DVector::zeros(plant.state_dim());
        for (name, &value) in &raw.fixed {
            let key = format!("init.fixed.{name}");
            let idx = names.iter().position(|n| n == name).ok_or_else(|| {
                cx.err(
                    &key,
                    value,
                    format!("unknown coordinate; the {} state is ({all})", plant.kind()),
                )
            })?;
            if vary.contains(&idx) {
                return Err(cx.err(&key, value, "is also in init.vary"));
            }
            base[idx] = cx.finite(&key, value)?;
        }
        for (idx, name) in names.iter().enumerate() {
            if !vary.contains(&idx) && !raw.fixed.contains_key(*name) {
                return Err(cx.err(
                    format!("init.fixed.{name}"),
                    "(missing)",
                    "every coordinate not in init.vary needs a fixed value",
                ));
            }
        }
        let p = vary.len();
        let shape = raw.shape.as_str();
        let domain = match shape {
            "box" => {
                cx.unused("init.center", raw.center.is_some(), shape)?;
                cx.unused("init.radius", raw.radius.is_some(), shape)?;
                let lower = cx.vector(
                    "init.lower",
                    &cx.required("init.lower", &raw.lower, shape)?,
                    p,
                )?;
                let upper = cx.vector(
                    "init.upper",
                    &cx.required("init.upper", &raw.upper, shape)?,
                    p,
                )?;
                for i in 0..p {
                    if lower[i] >= upper[i] {
                        return Err(cx.err(
                            format!("init.upper[{i}]"),
                            upper[i],
                            format!("must exceed init.lower[{i}] = {}", lower[i]),
                        ));
                    }
                }
                InitDomain::Box { lower, upper }
            }
            "disk" => {
                cx.unused("init.lower", raw.lower.is_some(), shape)?;
                cx.unused("init.upper", raw.upper.is_some(), shape)?;
                if p != 2 {
                    return Err(cx.err(
                        "init.vary",
                        &raw.vary,
                        "a disk Init varies exactly 2 coordinates",
                    ));
                }
                let center = cx.vector(
                    "init.center",
                    &cx.required("init.center", &raw.center, shape)?,
                    2,
                )?;
                let radius = cx.positive(
                    "init.radius",
                    cx.required("init.radius", &raw.radius, shape)?,
                )?;
                InitDomain::Disk { center, radius }
            }
            other => return Err(cx.err("init.shape", other, "must be \"box\" or \"disk\"")),
        };
        let transform = model.transform();
        let ext = cx
            .vector("init.extension", &raw.extension, transform.extension_dim())
            .map_err(|_| {
                cx.err(
                    "init.extension",
                    &raw.extension,
                    format!(
                        "the {} controller has {} extension state(s)",
                        plant.kind(),
                        transform.extension_dim()
                    ),
                )
            })?;
        let init = InitSet {
            vary,
            vary_names: raw.vary.clone(),
            domain,
            base_state: base,
            extension: DVector::from_vec(ext),
        };
        let x0 = init.state(&init.center());
        // A static transform has no extension: a start outside its domain is the fixed state's.
        transform.core_state(&x0, &init.extension).map_err(|e| {
            if transform.extension_dim() == 0 {
                cx.err("init.fixed", &raw.fixed, e.to_string())
            } else {
                cx.err("init.extension", &raw.extension, e.to_string())
            }
        })?;
        Ok(init)
    }

    fn input(cx: &Ctx, raw: &RawInput, m: usize) -> Result<InputBound, ScenarioError> {
        match raw.kind.as_str() {
            "norm" => {
                cx.unused("input.lower", raw.lower.is_some(), "norm")?;
                cx.unused("input.upper", raw.upper.is_some(), "norm")?;
                let max = cx.positive("input.max", cx.required("input.max", &raw.max, "norm")?)?;
                Ok(InputBound::Norm { max })
            }
            "box" => {
                cx.unused("input.max", raw.max.is_some(), "box")?;
                let lower = cx.vector(
                    "input.lower",
                    &cx.required("input.lower", &raw.lower, "box")?,
                    m,
                )?;
                let upper = cx.vector(
                    "input.upper",
                    &cx.required("input.upper", &raw.upper, "box")?,
                    m,
                )?;
                for i in 0..m {
                    if lower[i] >= upper[i] {
                        return Err(cx.err(
                            format!("input.upper[{i}]"),
                            upper[i],
                            format!("must exceed input.lower[{i}] = {}", lower[i]),
                        ));
                    }
                }
                Ok(InputBound::Box { lower, upper })
            }
            other => Err(cx.err("input.kind", other, "must be \"norm\" or \"box\"")),
        }
    }

    /// The plant's transform to its linear core (DESIGN.md §2).
    pub fn transform(&self) -> &dyn CoreTransform {
        self.plant.transform()
    }

    /// Number of nominal steps within the deadline: `⌊T_max / h⌋`.
    pub fn max_steps(&self) -> usize {
        (self.t_max / self.h + 1e-9).floor() as usize
    }

    /// Smallest distance from output `y` to any Unsafe set (`+∞` when there is none).
    pub fn clearance(&self, y: Point) -> f64 {
        self.unsafe_sets
            .iter()
            .map(|u| u.distance(y))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests;
