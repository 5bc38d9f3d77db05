//! The checker's own plant models (DESIGN.md §3): the linear core `dq/dt = A q + c + B ω`,
//! `y = C q` of each plant kind, its parameters and the input bound it checks. The 4-state
//! plants (`q = x[0..4]`, an input bound on `ω` itself) are here; each differentially flat
//! plant — whose start `q = T(x)` and input bands are nonlinear maps, enclosed with intervals —
//! is one module: `quadrotor` (the planar quadrotor) and `car` (the kinematic bicycle).

mod car;
mod quadrotor;

use crate::dual::Num;
use crate::format::Input;
use crate::interval::I;
use crate::offsets::Column;
pub use car::Car;
pub use quadrotor::Quad;
use serde_json::{Map, Value};

type R<T> = Result<T, String>;

/// Every plant kind the checker knows, with the input bounds it checks for each:
/// `(plant.kind, norm bound, box bound)`. The synthesis side's seam (`playsafe_plants::kinds`)
/// must offer the same (a test compares them).
pub const KINDS: &[(&str, bool, bool)] = &[
    ("point-mass", true, true),
    ("rigid-object", true, false),
    ("quadrotor-2d", false, true),
    ("car", false, true),
];

/// The state coordinate names of a plant kind (`datasets/README.md`, DESIGN.md §3), as
/// scenario files' `init.vary` and `init.fixed` name them.
pub fn state_names(kind: &str) -> R<&'static [&'static str]> {
    Ok(match kind {
        "point-mass" => &["X", "Xdot", "Y", "Ydot"],
        "rigid-object" => &["X", "Xdot", "Y", "Ydot", "theta", "thetadot"],
        "quadrotor-2d" => &["X", "Y", "theta", "Xdot", "Ydot", "thetadot"],
        "car" => &["X", "Y", "theta", "v"],
        k => return Err(format!("plant.kind = {k:?}: unknown plant")),
    })
}

/// The input bound of a scenario, per plant kind (DESIGN.md §2 condition 3).
pub enum Bound {
    /// `‖ω‖ ≤ max`: the 4-state plants, whose input map is the identity (point mass) or
    /// orthogonal (the rigid object's `F = R(θ) ω`).
    Norm(f64),
    /// `lower ≤ ω ≤ upper` componentwise: the point mass, whose input is `u = ω`.
    Box([f64; 2], [f64; 2]),
    /// A flat plant: each component of [`Flat::band`] inside its [`Band`] over the tube
    /// (for the quadrotor the thrust and `u2`; for the car the speed, `a` and `tan δ`).
    Band(Flat, Vec<Band>),
}

/// One band `lo ≤ f ≤ hi` of a flat plant, named for messages (with a note on its bounds).
pub struct Band {
    /// What `f` is.
    pub name: &'static str,
    /// The lower end.
    pub lo: f64,
    /// The upper end.
    pub hi: f64,
    /// Appended to messages.
    pub note: String,
}

impl Band {
    fn new(name: &'static str, lo: f64, hi: f64) -> Band {
        Band {
            name,
            lo,
            hi,
            note: String::new(),
        }
    }
}

/// The differentially flat plants.
#[derive(Clone, Copy, Debug)]
pub enum Flat {
    /// The planar quadrotor.
    Quad(Quad),
    /// The car.
    Car(Car),
}

impl Flat {
    /// The banded components of the core state `q` and input `ω`, in the order of the
    /// plant's [`Band`]s: the quadrotor's `Υ(q, ω) = (u1, u2)`, the car's `(s, a, tan δ)`.
    pub fn band<T: Num>(&self, q: &[T], w: [T; 2]) -> Vec<T> {
        match self {
            Flat::Quad(p) => p.input(q, w).to_vec(),
            Flat::Car(p) => p.band(q, w).to_vec(),
        }
    }

    /// A plant's own further enclosure of each banded component over the tube box — `q = q̄ + e`,
    /// `q̄ ∈ qb`, `|e_i| ≤ gq_i`, `ω = w + K e` with `‖K e‖₂ ≤ ru` — which the tube intersects
    /// with the naive and centred ones: the car's [`Car::polar`] form of `a` and `tan δ`;
    /// unbounded where there is none (the quadrotor, the car's speed, a box meeting `s = 0`).
    pub fn polar(&self, qb: &[I], gq: &[f64], w: [f64; 2], ru: f64) -> Vec<I> {
        let all = I::new(f64::NEG_INFINITY, f64::INFINITY);
        match self {
            Flat::Quad(_) => vec![all; 2],
            Flat::Car(p) => {
                let v = [2, 3].map(|i| qb[i] + I::new(-gq[i], gq[i]));
                let [a, tan] = p.polar(v, w, ru).unwrap_or([all; 2]);
                vec![all, a, tan]
            }
        }
    }

    /// An enclosure of the core state of the plant state `x` (and extension state `z`), or why
    /// `x` is outside the flat map's domain (no thrust; a speed outside the band; `|θ| > 4`).
    pub fn core_state(&self, x: &[f64], z: &[f64]) -> R<Vec<I>> {
        match self {
            Flat::Quad(p) => p.core_state(x, z),
            Flat::Car(p) => p.core_state(x),
        }
    }

    /// The start map, for messages.
    pub fn start_map(&self) -> &'static str {
        match self {
            Flat::Quad(_) => "Ξ⁻¹(x0(init_offset), extension)",
            Flat::Car(_) => "T(x0(init_offset))",
        }
    }
}

/// A pair of finite numbers.
fn pair(v: &[f64]) -> Option<[f64; 2]> {
    match v {
        &[a, b] if a.is_finite() && b.is_finite() => Some([a, b]),
        _ => None,
    }
}

/// The input bound the checker enforces for the scenario's `input` on this plant; an error
/// for a bound the plant kind does not support (see [`KINDS`]).
pub fn bound(core: &Core, input: &Input) -> R<Bound> {
    match (&core.flat, input) {
        (Some(flat), Input::Box { lower, upper }) => {
            let bands = match flat {
                Flat::Quad(_) => quadrotor::bands(lower, upper)?,
                Flat::Car(c) => car::bands(c, lower, upper)?,
            };
            Ok(Bound::Band(*flat, bands))
        }
        (Some(flat), Input::Norm { .. }) => Err(format!(
            "input bound kind norm unsupported for {}: give the box of {}",
            core.kind,
            match flat {
                Flat::Quad(_) => "the thrust and u2 bands",
                Flat::Car(_) => "the acceleration a and the steering angle δ",
            }
        )),
        (_, Input::Norm { max }) if *max > 0.0 && max.is_finite() => Ok(Bound::Norm(*max)),
        (_, Input::Norm { max }) => Err(format!("input bound max = {max} must be positive")),
        (None, Input::Box { lower, upper }) if core.kind == "point-mass" => {
            match (pair(lower), pair(upper)) {
                (Some(lo), Some(hi)) if lo[0] < hi[0] && lo[1] < hi[1] => Ok(Bound::Box(lo, hi)),
                _ => Err(format!(
                    "input box lower {lower:?}, upper {upper:?}: need two finite pairs with lower < upper"
                )),
            }
        }
        (None, Input::Box { .. }) => Err(format!(
            "input bound kind box unsupported for {}",
            core.kind
        )),
    }
}

/// The linear core of a plant.
pub struct Core {
    /// The plant kind, for messages.
    pub kind: &'static str,
    /// `N`, the dimension of `q`.
    pub n: usize,
    /// `A` (`N × N`).
    pub a: Vec<Vec<f64>>,
    /// The constant drift `c` (`N`).
    pub c: Vec<f64>,
    /// `B = [e_{b[0]}, e_{b[1]}]`: the input `ω_j` enters row `b[j]`.
    pub b: [usize; 2],
    /// `C = [e_{out[0]}, e_{out[1]}]ᵀ`: the output is `y = (q[out[0]], q[out[1]])`.
    pub out: [usize; 2],
    /// Dimension of the plant state `x`.
    pub nx: usize,
    /// Dimension of the dynamic-extension state `z` (the controller's own state).
    pub nz: usize,
    /// The plant coordinates `init.vary` may name, each with its column of `Π` (module
    /// `offsets`): varying that coordinate by `δ` moves `q` by `δ` times the column, exactly.
    pub varyable: Vec<Column>,
    /// What `init.vary` must be, for messages.
    pub vary_rule: &'static str,
    /// A flat plant's maps; `None` for the 4-state plants, whose `q = x[0..4]`.
    pub flat: Option<Flat>,
}

fn param(p: &Map<String, Value>, k: &str) -> R<f64> {
    p.get(k)
        .and_then(Value::as_f64)
        .ok_or_else(|| format!("plant parameter \"{k}\" missing or not a number"))
}

/// The relative cost of checking one sample of this plant kind, in units of a 4-state sample
/// (for `MAX_WORK`): the swept-set matrix products grow like `N²`; a flat plant also evaluates
/// its band maps on every sub-interval (`+ 2`, `+ 1`), and where the naive enclosure leaves a
/// band, their centred form (module `tube`). That runs only there but is counted everywhere:
/// measured (release build, one core) ~340 µs per quadrotor sample and ~150 µs per car sample,
/// against ~50 µs for a whole 4-state sample (`+ 8`, `+ 4`). Where even that leaves a band,
/// the conditioned slices (module `slices`) are charged as they run, to the certificate's
/// `geometry::Budget` (`MAX_SLICE_ENCLOSURES`), not here.
pub fn sample_cost(p: &Map<String, Value>) -> usize {
    match p.get("kind").and_then(Value::as_str) {
        Some("quadrotor-2d") => 8 * 8 / 16 + 2 + 8,
        Some("car") => 1 + 1 + 4,
        _ => 1,
    }
}

/// The work units (see `MAX_WORK`) of one trajectory's exact LMIs: measured ~1.1 ms on one
/// core for the 4-state plants (4×4 to 6×6 rational LDLᵀ), ~13 ms for the quadrotor (`P`, the
/// decay LMI, `σ_y`, `σ_u` and eight `σ_q` Schur complements, 8×8 to 10×10), and the car's
/// four `σ_q` (5×5) on top of the 4-state ones. A sampled certificate with grid `J` (`grid`,
/// capped at its limit: a larger one is refused before any trajectory is checked) adds
/// `J + 6` exact LMIs per trajectory (DESIGN.md §4.2) of [`SAMPLED_LMI_UNITS`] each.
pub fn trajectory_units(p: &Map<String, Value>, grid: Option<u64>) -> usize {
    let lmis = match p.get("kind").and_then(Value::as_str) {
        Some("quadrotor-2d") => 50_000,
        Some("car") => 6_000,
        _ => 4_000,
    };
    let sampled = grid.map_or(0, |j| {
        (j.min(crate::sampled::MAX_GRID) as usize + 6) * SAMPLED_LMI_UNITS
    });
    lmis + sampled
}

/// Work units of one of a sampled certificate's extra LMIs, with its share of the enclosures
/// and `tr P⁻¹`: measured 0.06–0.11 ms per grid point (a point enclosure of `e^{As}`,
/// `M_cᵀPM_c` and its fraction-free LDLᵀ) and ~1.3 ms for the six others together, against
/// ~1.9 ms for the 4 000 units of a continuous trajectory's LMIs, in the same (test) build: a
/// conservative count for `J ≥ 2`.
pub const SAMPLED_LMI_UNITS: usize = 500;

/// The linear core of the plant described by `p` (DESIGN.md §3); rejects unknown kinds and
/// unknown, missing or out-of-range parameters.
pub fn core(p: &Map<String, Value>) -> R<Core> {
    let kind = p.get("kind").and_then(|v| v.as_str()).unwrap_or("");
    let keys: &[&str] = match kind {
        "point-mass" => &["kind", "bias", "stiffness", "damping"],
        "rigid-object" => &["kind", "a", "b", "inertia", "bias", "stiffness", "damping"],
        "quadrotor-2d" => &["kind", "mass", "gravity", "drag", "wind"],
        "car" => &["kind", "wheelbase", "speed"],
        k => return Err(format!("unknown plant kind \"{k}\"")),
    };
    if let Some(k) = p.keys().find(|k| !keys.contains(&k.as_str())) {
        return Err(format!("unknown plant parameter \"{k}\""));
    }
    match kind {
        "quadrotor-2d" => return quadrotor::core(p),
        "car" => return car::core(p),
        _ => {}
    }
    for k in &keys[1..] {
        param(p, k)?;
    }
    // Per axis `p' = v, v' = bias − stiffness·p + damping·v + w`; `q = (X, Ẋ, Y, Ẏ) = x[0..4]`.
    let (s, d, bias) = (
        param(p, "stiffness")?,
        param(p, "damping")?,
        param(p, "bias")?,
    );
    let mut a = vec![vec![0.0; 4]; 4];
    for o in [0, 2] {
        a[o][o + 1] = 1.0;
        a[o + 1][o] = -s;
        a[o + 1][o + 1] = d;
    }
    let (kind, nx) = if kind == "point-mass" {
        ("point-mass", 4)
    } else {
        ("rigid-object", 6)
    };
    Ok(Core {
        kind,
        n: 4,
        a,
        c: vec![0.0, bias, 0.0, bias],
        b: [1, 3],
        out: [0, 2],
        nx,
        nz: 0,
        varyable: (0..4).map(|i| Column::unit(i, i)).collect(),
        vary_rule: "two distinct q coordinates (0..3), or three or four over a box",
        flat: None,
    })
}

impl Core {
    /// The column of `Π` of the plant coordinate `i` of `init.vary`, if it may be varied.
    pub fn vary_column(&self, i: usize) -> Option<&Column> {
        self.varyable.iter().find(|v| v.coord == i)
    }
}
