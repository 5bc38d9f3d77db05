//! Init over a heading (DESIGN.md §2 "Init over a heading", §2.2 "Heading slabs"): the car's
//! Init may vary `(X, Y, θ)`. The start error of trajectory `i` is then `(p, w)` with `p` the
//! position offset and `w = v (cos θ, sin θ) − q*_0[velocity]`, not linear in `θ`. The heading
//! range is cut into slabs; on a slab `w` lies in a box, `ρ_ij ≥ ‖(0, w)‖_P` over it, and the
//! slab is an ordinary 2-D cover of the XY box by the ellipses shrunk to `r_0 − ρ_ij`
//! (the triangle inequality). The checker verifies every `ρ` and the tiling itself.

use nalgebra::{DMatrix, DVector};
use playsafe_coverage::{
    greedy_cover, prove_cover, CoverProof, CoverSettings, CoverageError, Domain, Ellipse, Verdict,
};
use playsafe_plants::{Heading, InitDomain, Scenario};
use serde::{Deserialize, Serialize};

use crate::format::CertCell;

/// Slabs are halved at most this often: the finest is `2^-7` of the heading range.
pub const MAX_SLAB_DEPTH: u32 = 7;

/// Relative margin on every `ρ` (the checker's outward-rounded `sin`/`cos` are a few ulps
/// wider than the f64 values used here).
const RHO_MARGIN: f64 = 1e-9;

/// A trajectory whose `ρ` on a slab exceeds this share of its `r_0` is not offered there.
const RHO_SHARE: f64 = 0.999;

/// The heading part of a scenario's Init: a box over `(X, Y, θ)` of a plant whose heading
/// enters the core state as `v (cos θ, sin θ)` ([`Heading`]).
#[derive(Clone, Debug, PartialEq)]
pub struct HeadingInit {
    /// Where the heading enters the core state.
    pub layout: Heading,
    /// The heading range `[θ_lo, θ_hi]` (radians).
    pub range: [f64; 2],
    /// The fixed start speed `v`.
    pub speed: f64,
    /// The XY box of `D`.
    pub xy: Domain,
}

impl HeadingInit {
    /// The heading Init of `scenario`: `Ok(None)` when Init does not vary a heading, an
    /// error naming the rule when it varies one in a way playsafe does not certify.
    pub fn of(scenario: &Scenario) -> Result<Option<Self>, String> {
        let init = &scenario.init;
        let Some(layout) = scenario.plant.seam().heading() else {
            return Ok(None);
        };
        if !init.vary.contains(&layout.theta) {
            return Ok(None);
        }
        let names = scenario.plant.plant().state_names();
        let want = [layout.positions[0], layout.positions[1], layout.theta];
        let rule = format!(
            "an Init over a heading varies [\"{}\", \"{}\", \"{}\"] in this order, over a box",
            names[want[0]], names[want[1]], names[want[2]]
        );
        if init.vary[..] != want[..] {
            return Err(format!("init.vary = {:?}: {rule}", init.vary_names));
        }
        let InitDomain::Box { lower, upper } = &init.domain else {
            return Err(format!("init.shape is a disk: {rule}"));
        };
        let range = [lower[2], upper[2]];
        if !(range[1] - range[0] < std::f64::consts::PI) {
            return Err(format!(
                "the heading range [{}, {}] is π or wider: its start velocities would not lie in a half-plane",
                range[0], range[1]
            ));
        }
        Ok(Some(Self {
            layout,
            range,
            speed: init.base_state[layout.speed],
            xy: Domain::Box {
                lower: [lower[0], lower[1]],
                upper: [upper[0], upper[1]],
            },
        }))
    }
}

/// What the heading cover needs of one tube besides its XY ellipse (kept per valid episode
/// in a [`crate::TubeSummary`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeadingTube {
    /// `r_0`.
    pub r0: f64,
    /// `P_vv`, the velocity block of `P`.
    pub pvv: [[f64; 2]; 2],
    /// The nominal's start velocity `q*_0[velocity]`.
    pub q0v: [f64; 2],
}

impl HeadingTube {
    /// The heading data of a tube with matrix `p`, nominal start `q0` and radius `r0`.
    pub fn new(p: &DMatrix<f64>, q0: &DVector<f64>, r0: f64, h: &HeadingInit) -> Self {
        let [a, b] = h.layout.velocity;
        Self {
            r0,
            pvv: [[p[(a, a)], p[(a, b)]], [p[(b, a)], p[(b, b)]]],
            q0v: [q0[a], q0[b]],
        }
    }

    /// An upper bound (f64, with a margin) of `‖(0, w)‖_P` for the start velocities
    /// `w = v (cos θ, sin θ) − q*_0[velocity]`, `θ ∈ [a, b]`: the largest value at the four
    /// vertices of `w`'s box (the norm is convex).
    pub fn rho(&self, slab: [f64; 2], speed: f64) -> f64 {
        let widen = |(lo, hi): (f64, f64), c: f64| {
            let (lo, hi) = (speed * lo - c, speed * hi - c);
            (lo - 1e-12 * (1.0 + lo.abs()), hi + 1e-12 * (1.0 + hi.abs()))
        };
        let wc = widen(cos_range(slab), self.q0v[0]);
        let ws = widen(sin_range(slab), self.q0v[1]);
        let m = &self.pvv;
        let mut worst: f64 = 0.0;
        for x in [wc.0, wc.1] {
            for y in [ws.0, ws.1] {
                worst = worst.max(m[0][0] * x * x + (m[0][1] + m[1][0]) * x * y + m[1][1] * y * y);
            }
        }
        worst.sqrt() * (1.0 + RHO_MARGIN) + 1e-15
    }
}

/// `[min, max]` of `cos` over `[a, b]` (the ends, and ±1 where a multiple of π lies inside).
fn cos_range([a, b]: [f64; 2]) -> (f64, f64) {
    turning_range((a.cos(), b.cos()), [a, b], 0.0)
}

/// `[min, max]` of `sin` over `[a, b]`: `sin θ = cos(θ − π/2)`.
fn sin_range([a, b]: [f64; 2]) -> (f64, f64) {
    turning_range((a.sin(), b.sin()), [a, b], std::f64::consts::FRAC_PI_2)
}

/// The range over `[a, b]` of `cos(θ − shift)` from its values at the ends: their hull, with
/// the maximum 1 where `θ − shift` passes an even multiple of π and the minimum −1 at an odd one.
fn turning_range((fa, fb): (f64, f64), [a, b]: [f64; 2], shift: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (fa.min(fb), fa.max(fb));
    let pi = std::f64::consts::PI;
    for k in ((a - shift) / pi).ceil() as i64..=((b - shift) / pi).floor() as i64 {
        if k.rem_euclid(2) == 0 {
            hi = 1.0;
        } else {
            lo = -1.0;
        }
    }
    (lo, hi)
}

/// One heading slab of the proof: a 2-D cover proof of the XY box, its `Covered` indices
/// positions in the chosen trajectories, and each chosen trajectory's `ρ` on the slab.
#[derive(Clone, Debug, PartialEq)]
pub struct Slab {
    /// The heading interval `[θ_a, θ_b]`.
    pub theta: [f64; 2],
    /// The XY cover of the slab.
    pub proof: CoverProof,
    /// `ρ` of each chosen trajectory on this slab (by position in the chosen list).
    pub rho: Vec<f64>,
}

/// The cover proof of an Init over a heading: slabs tiling the heading range.
#[derive(Clone, Debug, PartialEq)]
pub struct HeadingProof {
    /// The slabs, in heading order.
    pub slabs: Vec<Slab>,
    /// The covered share of `D`'s volume (a lower bound).
    pub covered_fraction: f64,
    /// Whether every slab's cover is complete.
    pub complete: bool,
}

impl HeadingProof {
    /// The certificate's cells: each slab's XY cells times its heading interval, a covered
    /// cell with its trajectory's `ρ`.
    pub fn cells(&self) -> Vec<CertCell> {
        let mut out = Vec::new();
        for slab in &self.slabs {
            let [a, b] = slab.theta;
            for (cell, verdict) in &slab.proof.cells {
                let (v, trajectory, rho) = match verdict {
                    Verdict::Covered(i) => ("covered", Some(*i), Some(slab.rho[*i])),
                    Verdict::Outside => ("outside", None, None),
                    Verdict::Unproved => ("unproved", None, None),
                };
                out.push(CertCell {
                    lower: vec![cell.lower[0], cell.lower[1], a],
                    upper: vec![cell.upper[0], cell.upper[1], b],
                    verdict: v.into(),
                    trajectory,
                    rho,
                });
            }
        }
        out
    }
}

/// The XY ellipse of a tube shrunk to `r_0 − ρ`: `m · (r_0 / (r_0 − ρ))²`, rounded up.
fn shrunk(e: &Ellipse, r0: f64, rho: f64) -> Ellipse {
    let s = (r0 / (r0 - rho)).powi(2) * (1.0 + 1e-12);
    Ellipse {
        center: e.center,
        m: [
            [e.m[0][0] * s, e.m[0][1] * s],
            [e.m[1][0] * s, e.m[1][1] * s],
        ],
    }
}

/// Chooses trajectories and proves the cover of a heading Init (DESIGN.md §2.2 "Heading
/// slabs"): `ellipses[j]` is candidate `j`'s XY ellipse at its own heading, `tubes[j]` its
/// heading data. A slab is first covered by the trajectories already chosen, else by the
/// greedy choice over all; an incomplete slab is halved down to [`MAX_SLAB_DEPTH`]; a
/// complete cover is then pruned of trajectories it does not need. Returns
/// the chosen candidates (first use order) and the proof, whose `Covered` indices are
/// positions in that list.
pub fn heading_cover(
    h: &HeadingInit,
    ellipses: &[Ellipse],
    tubes: &[HeadingTube],
    settings: &CoverSettings,
) -> Result<(Vec<usize>, HeadingProof), CoverageError> {
    let mut chosen: Vec<usize> = Vec::new();
    // Slabs with their proofs in candidate indices.
    let mut slabs: Vec<([f64; 2], CoverProof)> = Vec::new();
    let mut stack = vec![(h.range, 0u32)];
    while let Some((theta, depth)) = stack.pop() {
        let rho: Vec<f64> = tubes.iter().map(|t| t.rho(theta, h.speed)).collect();
        let offered: Vec<usize> = (0..tubes.len())
            .filter(|&j| rho[j] < RHO_SHARE * tubes[j].r0)
            .collect();
        let shrink = |j: usize| shrunk(&ellipses[j], tubes[j].r0, rho[j]);
        let mut proof = None;
        // The trajectories already chosen, first.
        let reuse: Vec<usize> = chosen
            .iter()
            .copied()
            .filter(|j| offered.contains(j))
            .collect();
        if !reuse.is_empty() {
            let els: Vec<Ellipse> = reuse.iter().map(|&j| shrink(j)).collect();
            let p = prove_cover(&h.xy, &els, settings)?;
            if p.complete {
                proof = Some(relabel(p, &reuse));
            }
        }
        if proof.is_none() {
            let els: Vec<Ellipse> = offered.iter().map(|&j| shrink(j)).collect();
            let sel = greedy_cover(&h.xy, &els, settings)?;
            let picked: Vec<usize> = sel.chosen.iter().map(|&k| offered[k]).collect();
            if sel.proof.complete || depth >= MAX_SLAB_DEPTH {
                for &j in &picked {
                    if !chosen.contains(&j) {
                        chosen.push(j);
                    }
                }
                proof = Some(relabel(sel.proof, &picked));
            }
        }
        match proof {
            Some(p) => slabs.push((theta, p)),
            None => {
                let mid = theta[0] + 0.5 * (theta[1] - theta[0]);
                // Upper half pushed first: slabs come out in heading order.
                stack.push(([mid, theta[1]], depth + 1));
                stack.push(([theta[0], mid], depth + 1));
            }
        }
    }
    let position =
        |chosen: &[usize], j: usize| chosen.iter().position(|&c| c == j).unwrap_or(usize::MAX);
    // Proofs by positions in `chosen`.
    let mut proofs: Vec<([f64; 2], CoverProof)> = slabs
        .into_iter()
        .map(|(theta, mut proof)| {
            for (_, v) in proof.cells.iter_mut() {
                if let Verdict::Covered(j) = v {
                    *j = position(&chosen, *j);
                }
            }
            (theta, proof)
        })
        .collect();
    // A complete cover is pruned, as in 2-D (§2.2): chosen trajectories, latest first, whose
    // removal keeps every slab's cover complete are dropped.
    if proofs.iter().all(|(_, p)| p.complete) {
        let thetas: Vec<[f64; 2]> = proofs.iter().map(|(t, _)| *t).collect();
        let mut k = chosen.len();
        while k > 0 && chosen.len() > 1 {
            k -= 1;
            let mut without = chosen.clone();
            without.remove(k);
            if let Some(p) = prove_slabs(h, &thetas, ellipses, tubes, &without, settings)? {
                chosen = without;
                proofs = thetas.iter().copied().zip(p).collect();
            }
        }
    }
    let width = h.range[1] - h.range[0];
    let mut covered = 0.0;
    let mut complete = true;
    let slabs: Vec<Slab> = proofs
        .into_iter()
        .map(|(theta, proof)| {
            covered += proof.covered_fraction * (theta[1] - theta[0]) / width;
            complete &= proof.complete;
            Slab {
                theta,
                proof,
                rho: chosen
                    .iter()
                    .map(|&j| tubes[j].rho(theta, h.speed))
                    .collect(),
            }
        })
        .collect();
    Ok((
        chosen,
        HeadingProof {
            slabs,
            covered_fraction: if complete { 1.0 } else { covered.min(1.0) },
            complete,
        },
    ))
}

/// The complete cover proofs of the slabs `thetas` by the candidates `set` (their `Covered`
/// indices positions in `set`), or `None` if one slab's cover is incomplete.
fn prove_slabs(
    h: &HeadingInit,
    thetas: &[[f64; 2]],
    ellipses: &[Ellipse],
    tubes: &[HeadingTube],
    set: &[usize],
    settings: &CoverSettings,
) -> Result<Option<Vec<CoverProof>>, CoverageError> {
    let mut out = Vec::with_capacity(thetas.len());
    for &theta in thetas {
        let rho: Vec<f64> = set.iter().map(|&j| tubes[j].rho(theta, h.speed)).collect();
        let sub: Vec<usize> = (0..set.len())
            .filter(|&k| rho[k] < RHO_SHARE * tubes[set[k]].r0)
            .collect();
        if sub.is_empty() {
            return Ok(None);
        }
        let els: Vec<Ellipse> = sub
            .iter()
            .map(|&k| shrunk(&ellipses[set[k]], tubes[set[k]].r0, rho[k]))
            .collect();
        let p = prove_cover(&h.xy, &els, settings)?;
        if !p.complete {
            return Ok(None);
        }
        out.push(relabel(p, &sub));
    }
    Ok(Some(out))
}

/// The covered share of a heading Init by the trajectories `ellipses`/`tubes` on fixed
/// `slabs` (a lower bound: finer slabs may cover more): what `compare`'s coverage curve shows
/// for the first `n` trajectories of a cover, on that cover's slabs.
pub fn covered_on_slabs(
    h: &HeadingInit,
    slabs: &[[f64; 2]],
    ellipses: &[Ellipse],
    tubes: &[HeadingTube],
    settings: &CoverSettings,
) -> Result<f64, CoverageError> {
    let width = h.range[1] - h.range[0];
    let mut covered = 0.0;
    for &theta in slabs {
        let els: Vec<Ellipse> = tubes
            .iter()
            .zip(ellipses)
            .filter_map(|(t, e)| {
                let rho = t.rho(theta, h.speed);
                (rho < RHO_SHARE * t.r0).then(|| shrunk(e, t.r0, rho))
            })
            .collect();
        let fraction = if els.is_empty() {
            0.0
        } else {
            prove_cover(&h.xy, &els, settings)?.covered_fraction
        };
        covered += fraction * (theta[1] - theta[0]) / width;
    }
    Ok(covered.min(1.0))
}

/// `Covered(k)` of a proof over `subset` → `Covered(subset[k])` (candidate indices).
fn relabel(mut p: CoverProof, subset: &[usize]) -> CoverProof {
    for (_, v) in p.cells.iter_mut() {
        if let Verdict::Covered(k) = v {
            *k = subset[*k];
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_of_sin_and_cos_hold_every_sample() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let a = -7.0 + 14.0 * next();
            let b = a + 3.0 * next();
            let (cl, ch) = cos_range([a, b]);
            let (sl, sh) = sin_range([a, b]);
            for i in 0..=50 {
                let t = a + (b - a) * i as f64 / 50.0;
                assert!(
                    cl - 1e-15 <= t.cos() && t.cos() <= ch + 1e-15,
                    "cos {a} {b} {t}"
                );
                assert!(
                    sl - 1e-15 <= t.sin() && t.sin() <= sh + 1e-15,
                    "sin {a} {b} {t}"
                );
            }
        }
        assert_eq!(cos_range([-0.1, 0.1]).1, 1.0);
        assert_eq!(sin_range([1.0, 2.0]).1, 1.0);
        assert_eq!(cos_range([3.0, 3.3]).0, -1.0);
    }

    fn init() -> HeadingInit {
        HeadingInit {
            layout: Heading {
                positions: [0, 1],
                theta: 2,
                speed: 3,
                velocity: [2, 3],
            },
            range: [-0.2, 0.2],
            speed: 1.0,
            xy: Domain::Box {
                lower: [-0.1, -0.1],
                upper: [0.1, 0.1],
            },
        }
    }

    /// A tube at heading `th` with `P = I` (`r_0 = 1`): its XY ellipse is the unit disk.
    fn tube(th: f64) -> (Ellipse, HeadingTube) {
        (
            Ellipse::disk([0.0, 0.0], 1.0),
            HeadingTube {
                r0: 1.0,
                pvv: [[1.0, 0.0], [0.0, 1.0]],
                q0v: [th.cos(), th.sin()],
            },
        )
    }

    #[test]
    fn slabs_are_halved_until_each_is_covered_and_the_cover_is_pruned() {
        let h = init();
        // P = I: ρ is the chord |2 sin(Δθ/2)| ≤ Δθ. With r_0 = 1 the XY box's corner at
        // 0.1414 is inside the shrunk disk while ρ < 0.858: every single tube covers all of
        // `[−0.2, 0.2]` (Δθ ≤ 0.4), so one slab and one trajectory suffice.
        let (e, t): (Vec<_>, Vec<_>) = [0.0, 0.1, -0.1].iter().map(|&th| tube(th)).unzip();
        let (chosen, proof) = heading_cover(&h, &e, &t, &CoverSettings::default()).unwrap();
        assert!(proof.complete && proof.covered_fraction == 1.0);
        assert_eq!((chosen.len(), proof.slabs.len()), (1, 1));
        // A tighter tube (r_0 = 0.3 in P-norm, the same XY disk): each tube covers only
        // headings near its own, so the range is split and both ends need their own tube.
        let tight = |th: f64| {
            let (mut e, mut t) = tube(th);
            t.r0 = 0.3;
            e.m = [[1.0 / 0.09, 0.0], [0.0, 1.0 / 0.09]];
            (e, t)
        };
        let (e, t): (Vec<_>, Vec<_>) = [-0.15, 0.0, 0.15].iter().map(|&th| tight(th)).unzip();
        let (chosen, proof) = heading_cover(&h, &e, &t, &CoverSettings::default()).unwrap();
        assert!(proof.complete, "{}", proof.covered_fraction);
        assert!(proof.slabs.len() >= 2 && chosen.len() >= 2, "{chosen:?}");
        let ends: Vec<[f64; 2]> = proof.slabs.iter().map(|s| s.theta).collect();
        assert_eq!((ends[0][0], ends[ends.len() - 1][1]), (-0.2, 0.2));
        assert!(ends.windows(2).all(|w| w[0][1] == w[1][0]));
        // Every covered cell's ρ is its trajectory's on the slab, below r_0.
        for cell in proof.cells() {
            if let (Some(i), Some(rho)) = (cell.trajectory, cell.rho) {
                assert_eq!(rho, t[chosen[i]].rho([cell.lower[2], cell.upper[2]], 1.0));
                assert!(rho < 0.3);
            }
        }
        // No tube can cover (ρ ≥ r_0 everywhere): an honest empty cover.
        let far: Vec<_> = [std::f64::consts::FRAC_PI_2]
            .iter()
            .map(|&th| tight(th))
            .collect();
        let (e, t): (Vec<_>, Vec<_>) = far.into_iter().unzip();
        let (chosen, proof) = heading_cover(&h, &e, &t, &CoverSettings::default()).unwrap();
        assert!(chosen.is_empty() && !proof.complete && proof.covered_fraction == 0.0);
    }

    #[test]
    fn rho_bounds_the_start_velocity_error_and_vanishes_at_the_own_heading() {
        let t = HeadingTube {
            r0: 1.0,
            pvv: [[2.0, 0.3], [0.3, 1.5]],
            q0v: [0.2f64.cos(), 0.2f64.sin()],
        };
        let rho = t.rho([0.1, 0.35], 1.0);
        for i in 0..=100 {
            let th = 0.1 + 0.25 * i as f64 / 100.0;
            let w = [th.cos() - t.q0v[0], th.sin() - t.q0v[1]];
            let v = 2.0 * w[0] * w[0] + 0.6 * w[0] * w[1] + 1.5 * w[1] * w[1];
            assert!(v.sqrt() <= rho, "θ = {th}");
        }
        assert!(t.rho([0.2, 0.2], 1.0) < 1e-9);
        assert!(t.rho([0.0, 0.4], 1.0) > t.rho([0.1, 0.3], 1.0));
    }
}
