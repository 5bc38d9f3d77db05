//! The plant seam of the synthesis side (DESIGN.md §3): one file per plant kind, holding
//! everything the rest of playsafe needs to know of that kind — its model ([`Plant`]), its
//! exact transform to the linear core ([`CoreTransform`]), its scenario parameters
//! ([`KindEntry`]) and the facts the planner, the synthesis and the game ask for
//! ([`PlantKind`]: core layout, how the input bound reaches the core input, how a recording is
//! compared with its core state, zero dynamics, what the player's stick commands).
//!
//! [`crate::PlantModel`] is the one dispatch point; no other file matches on the plant kind.
//! Adding a plant is adding a file here, an entry in [`KINDS`] and a variant of `PlantModel`
//! (and, for a plant whose input bound is not a set of core inputs, an [`InputRule`] variant
//! with one module in each of the planner, the synthesis and the independent checker): the
//! whole path, file by file, with the tests a plant must pass, is `docs/adding-a-plant.md`.
//!
//! Architecture invariant: everything outside this folder reaches a plant through
//! `PlantModel::{plant, transform, seam}` — a `match` on `PlantModel` anywhere else is a seam
//! that leaked.

mod car;
mod point_mass;
mod quadrotor_2d;
mod rigid_object;

pub use car::Car;
pub use point_mass::PointMass;
pub use quadrotor_2d::{Quadrotor2d, SpecificForce};
pub use rigid_object::RigidObject;

use crate::model::{AxisDrift, Plant, PlantModel};
use crate::scenario::{InputBound, ScenarioError};
use nalgebra::DVector;

use crate::transform::{CoreTransform, TransformError};

/// The layout of a plant's linear core `dq/dt = A q + c + B ω`, `y = C q` (DESIGN.md §2, §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CoreLayout {
    /// Per output axis `p' = v`, `v' = bias − stiffness·p + damping·v + ω_axis`, with
    /// `q = (X, Ẋ, Y, Ẏ)` (paper eq. (17)): the point mass and the rigid object.
    Axes(AxisDrift),
    /// Chains of `order + 1` integrators per output, `q = (η, η', …, η^(order))`,
    /// `ω = η^(order+1)` (the flat quadrotor: `order = 3`, `outputs = 2`, `q ∈ R⁸`).
    Chain {
        /// `ℓ`: the highest derivative of the flat output held in `q`.
        order: usize,
        /// Number of flat outputs `m`.
        outputs: usize,
    },
}

/// How a scenario's bound on the plant input `u` (DESIGN.md §2 condition 3) reaches the core
/// input `ω`: what the planner constrains and what the synthesis' budget `ρ_u` (§2.1) is.
#[derive(Clone, Debug, PartialEq)]
pub enum InputRule {
    /// `‖u‖₂ ≤ max` is exactly `‖ω‖₂ ≤ max` (`u = ω`, or `u = R(θ) ω` with `R` orthogonal).
    CoreNorm {
        /// The bound.
        max: f64,
    },
    /// `u = ω`: the box on `u` is the same box on `ω`.
    CoreBox {
        /// Lower bounds.
        lower: Vec<f64>,
        /// Upper bounds.
        upper: Vec<f64>,
    },
    /// `u = R(θ) ω` with `θ` outside the core: the box on `u` holds whenever `ω` lies in the
    /// ball inscribed in the box around 0. The planner plans on that ball; the synthesis does
    /// not certify it (its budget is stated on `‖ω‖` for norm bounds only).
    InscribedBall {
        /// Lower bounds of the box on `u`.
        lower: Vec<f64>,
        /// Upper bounds of the box on `u`.
        upper: Vec<f64>,
    },
    /// The flat quadrotor: `(u1, u2) = Υ(q, ω)`; the box on `(thrust, u2)` is enforced through
    /// the flat maps (planner: cones on `a`, `a'`, `a''`; synthesis: the input band over the
    /// tube, DESIGN.md §3).
    FlatBand {
        /// The plant, whose mass, drag, wind and gravity enter `Υ`.
        quad: Quadrotor2d,
        /// Lower bounds `(l1, l2)`.
        lower: Vec<f64>,
        /// Upper bounds `(h1, h2)`.
        upper: Vec<f64>,
    },
    /// The car: `(a, δ) = Υ(q, ω)`; the box on `(a, δ)` and the speed band
    /// `v_min ≤ ‖(Ẋ, Ẏ)‖ ≤ v_max` are enforced through the flat map (planner: convex inner
    /// approximations; synthesis: both bands over the tube, DESIGN.md §3).
    CarBand {
        /// The plant: wheelbase and speed band.
        car: Car,
        /// `(a_lo, δ_lo)`, both negative.
        lower: [f64; 2],
        /// `(a_hi, δ_hi)`, both positive, `δ_hi < π/2`.
        upper: [f64; 2],
    },
}

/// How a recorded plant state is compared with the recorded core state `q` (FORMAT.md §4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StateCheck {
    /// `q = T(x)` is a projection: `q` must equal `x[0..q.len()]`.
    CoreOfState {
        /// The projection in words, for error messages.
        what: &'static str,
    },
    /// The plant state is a function of the core state, `x = Ξ(q)`: `x` must equal `Ξ(q)`,
    /// coordinates in `angles` up to whole turns.
    StateOfCore {
        /// Indices of angle coordinates of `x`.
        angles: &'static [usize],
    },
}

/// The zero dynamics of a plant whose state is not determined by `q` (the rigid object's
/// `(θ, θ̇)`, DESIGN.md §3): integrated alongside the core.
pub trait ZeroDynamics {
    /// The state coordinates `(angle, rate)` of the zero dynamics.
    fn coords(&self) -> [usize; 2];
    /// `(θ̇, θ̈)` at `z = (θ, θ̇)` under the core input `ω`.
    fn field(&self, z: [f64; 2], omega: [f64; 2]) -> [f64; 2];
    /// The law in words, for error messages.
    fn law(&self) -> &'static str;
}

/// What the player's stick commands in the game (`playsafe play`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GameCommand {
    /// The stick sets the core input `ω` (scaled to the bound); the assist, when on, cancels
    /// the drift and adds damping.
    CoreInput,
    /// The stick sets a velocity the core tracks (chains of integrators cannot be flown by
    /// hand); the assist is always on.
    Velocity,
}

/// The facts of one plant kind that the planner, the synthesis and the game need (the seam).
pub trait PlantKind: Plant + CoreTransform {
    /// The layout of the linear core (what `flat::LinearCore::for_plant` builds).
    fn core_layout(&self) -> CoreLayout;
    /// How the scenario's input bound reaches the core input; an error names a bound this
    /// kind does not support.
    fn input_rule(&self, bound: &InputBound) -> Result<InputRule, String>;
    /// How a recording's plant state is compared with its core state.
    fn state_check(&self) -> StateCheck;
    /// The plant input at `t_k` that realises the core input `ω` at the recorded state `x`
    /// and core state `q` (FORMAT.md §4), with the map in words for error messages.
    fn recorded_input(
        &self,
        x: &DVector<f64>,
        q: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, &'static str), TransformError>;
    /// The zero dynamics, if the plant state is not determined by `q`.
    fn zero_dynamics(&self) -> Option<&dyn ZeroDynamics> {
        None
    }
    /// What the player's stick commands in the game.
    fn game_command(&self) -> GameCommand;
    /// Where a start's heading enters the core state, if this kind's Init may vary it
    /// (DESIGN.md §2 "Init over a heading"): the car's.
    fn heading(&self) -> Option<Heading> {
        None
    }
}

/// How a heading enters the core state at the start (DESIGN.md §2 "Init over a heading"):
/// `q[velocity] = x[speed] · (cos x[theta], sin x[theta])`, `q[positions[j]] = x[positions[j]]`.
/// An Init over a heading varies `(x[positions[0]], x[positions[1]], x[theta])`, in this order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Heading {
    /// The state coordinates of the two positions (also their `q` indices).
    pub positions: [usize; 2],
    /// The state coordinate of the heading `θ`.
    pub theta: usize,
    /// The state coordinate of the speed `v` (fixed in Init).
    pub speed: usize,
    /// The `q` indices of the start velocity `v (cos θ, sin θ)`.
    pub velocity: [usize; 2],
}

/// Reads the parameters of a scenario's `[plant]` table, with the key path (`plant.NAME`) and
/// the value in every error (the scenario reader implements it).
pub trait Params {
    /// A finite number.
    fn number(&self, name: &str) -> Result<f64, ScenarioError>;
    /// A finite positive number.
    fn positive(&self, name: &str) -> Result<f64, ScenarioError>;
    /// A pair of finite numbers `[a, b]`.
    fn pair(&self, name: &str, shape: &str) -> Result<[f64; 2], ScenarioError>;
    /// The error for parameter `name` whose `value` breaks a rule of the kind (`why`).
    fn reject(&self, name: &str, value: &str, why: &str) -> ScenarioError;
}

/// A plant kind as scenario files name it: its `plant.kind`, its parameters, its reader.
pub struct KindEntry {
    /// `plant.kind` in scenario files and certificates.
    pub name: &'static str,
    /// The parameter keys of its `[plant]` table (besides `kind`).
    pub params: &'static [&'static str],
    /// Builds the model from the table's parameters.
    pub parse: fn(&dyn Params) -> Result<PlantModel, ScenarioError>,
}

/// Every plant kind of the synthesis side, in the order error messages list them.
pub const KINDS: &[KindEntry] = &[
    point_mass::ENTRY,
    rigid_object::ENTRY,
    quadrotor_2d::ENTRY,
    car::ENTRY,
];

/// The entry of `plant.kind = name`.
pub fn entry(name: &str) -> Option<&'static KindEntry> {
    KINDS.iter().find(|k| k.name == name)
}

impl InputRule {
    /// Whether the synthesis certifies tubes under this rule (every rule but
    /// [`InputRule::InscribedBall`]).
    pub fn certifiable(&self) -> bool {
        !matches!(self, InputRule::InscribedBall { .. })
    }
}
