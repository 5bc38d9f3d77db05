//! The disturbance families and state-error kinds of the sampled loop (module `sampled_loop`),
//! and the small geometry and sampling helpers the adversaries use.

use nalgebra::DVector;
use playsafe_plants::{Point, Region};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A disturbance family (DESIGN.md §4.2's `δ_d`, `‖δ_d‖ ≤ D_run`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Family {
    /// A new uniform vector of the `D_run`-ball at each sample, held.
    Random,
    /// One of the diagonals `D_run (±1, ±1)/√2` at each sample, at random, held.
    BangBang,
    /// Full strength towards the nearest point of the nearest Unsafe set (every RK4 stage).
    TowardUnsafe,
    /// Full strength away from Goal's centre (every RK4 stage).
    AwayFromGoal,
    /// Full strength along `Bᵀ P e`, `e = q − q̄_k(s)` (every RK4 stage).
    GrowError,
}

impl Family {
    /// Every family, in report order.
    pub const ALL: [Family; 5] = [
        Family::Random,
        Family::BangBang,
        Family::TowardUnsafe,
        Family::AwayFromGoal,
        Family::GrowError,
    ];

    /// The family's name in reports.
    pub fn name(&self) -> &'static str {
        match self {
            Family::Random => "random",
            Family::BangBang => "bang-bang",
            Family::TowardUnsafe => "toward-unsafe",
            Family::AwayFromGoal => "away-from-goal",
            Family::GrowError => "grow-error",
        }
    }

    /// Whether the law is evaluated at every RK4 stage (feedback on the true state) rather than
    /// drawn once per sample.
    pub fn is_feedback(&self) -> bool {
        matches!(
            self,
            Family::TowardUnsafe | Family::AwayFromGoal | Family::GrowError
        )
    }
}

impl std::fmt::Display for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the state error `x̂_k − x(t_k)` is chosen (`‖q̂ − q‖ ≤ E`, `|θ̂ − θ| ≤ E`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NoiseKind {
    /// Uniform in the `E`-ball (and `θ̂ − θ` uniform in `[−E, E]`).
    Random,
    /// `n = −E e/‖e‖` (and `θ̂ = θ ± E`, the sign that grows `‖e‖_P`).
    Adversarial,
}

impl NoiseKind {
    /// The kind's name in reports.
    pub fn name(&self) -> &'static str {
        match self {
            NoiseKind::Random => "random",
            NoiseKind::Adversarial => "adversarial",
        }
    }
}

/// `v` scaled to norm `size`; a vanishing or non-finite `v` becomes `size · e_0` (an
/// adversary always pushes at full strength).
pub(super) fn at_norm(v: DVector<f64>, size: f64) -> DVector<f64> {
    let n = v.norm();
    if n > 0.0 && n.is_finite() {
        v * (size / n)
    } else {
        let mut e = DVector::zeros(v.len());
        if !e.is_empty() {
            e[0] = size;
        }
        e
    }
}

/// A uniform point of the `r`-ball in `R^dim` (rejection from the cube).
pub(super) fn in_ball(rng: &mut ChaCha8Rng, dim: usize, r: f64) -> DVector<f64> {
    if r <= 0.0 || dim == 0 {
        return DVector::zeros(dim);
    }
    loop {
        let v = DVector::from_fn(dim, |_, _| rng.gen_range(-1.0..=1.0));
        if v.norm_squared() <= 1.0 {
            return v * r;
        }
    }
}

/// The nearest point of the closed convex `region` to `y` (`y` itself inside a polygon; the
/// boundary point in `y`'s direction for a disk).
pub fn nearest_point(region: &Region, y: Point) -> Point {
    match region {
        Region::Disk { center, radius } => {
            let (dx, dy) = (y[0] - center[0], y[1] - center[1]);
            let n = dx.hypot(dy);
            if n > 0.0 {
                [center[0] + radius * dx / n, center[1] + radius * dy / n]
            } else {
                [center[0] + radius, center[1]]
            }
        }
        Region::Polygon(p) => {
            if p.contains(y) {
                return y;
            }
            let v = &p.vertices;
            let mut best = (f64::INFINITY, y);
            for i in 0..v.len() {
                let (a, b) = (v[i], v[(i + 1) % v.len()]);
                let ab = [b[0] - a[0], b[1] - a[1]];
                let len2 = ab[0] * ab[0] + ab[1] * ab[1];
                let t = if len2 > 0.0 {
                    (((y[0] - a[0]) * ab[0] + (y[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let c = [a[0] + t * ab[0], a[1] + t * ab[1]];
                let d = (y[0] - c[0]).hypot(y[1] - c[1]);
                if d < best.0 {
                    best = (d, c);
                }
            }
            best.1
        }
    }
}

/// The centre of a region: a disk's centre, a polygon's vertex mean (inside: it is convex).
pub fn center(region: &Region) -> Point {
    match region {
        Region::Disk { center, .. } => *center,
        Region::Polygon(p) => {
            let n = p.vertices.len().max(1) as f64;
            let s = p
                .vertices
                .iter()
                .fold([0.0, 0.0], |s, v| [s[0] + v[0], s[1] + v[1]]);
            [s[0] / n, s[1] / n]
        }
    }
}

/// A deterministic seed for run `index` of family `family` at setting `setting`.
pub fn run_seed(seed: u64, setting: usize, family: usize, index: usize) -> u64 {
    // splitmix64 steps over the coordinates.
    let mix = |mut z: u64| {
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    [setting as u64, family as u64, index as u64]
        .iter()
        .fold(mix(seed), |s, &v| mix(s ^ v))
}
