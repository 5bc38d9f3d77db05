//! Benchmarks of the cover proof (DESIGN.md §2.2): the subdivision proof of a fixed set of
//! ellipses, and the greedy cover choosing from many candidates (as a 10,000-trajectory
//! certification does).
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{criterion_group, criterion_main, Criterion};
use playsafe_coverage::{
    greedy_boxes, greedy_cover, prove_boxes, prove_cover, suggest_boxes, BoxDomain, CoverMap,
    CoverSettings, Domain, Ellipse, Ellipsoid,
};

/// A deterministic pseudo-random number in [0, 1) (no RNG dependency for a benchmark).
fn unit(i: u64) -> f64 {
    let x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17) ^ 0xD1B5_4A32_D192_ED03;
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// `n` tilted ellipses with semi-axes `a`, `a / 2` centred in `[−1, 1]²`.
fn ellipses(n: u64, a: f64) -> Vec<Ellipse> {
    (0..n)
        .map(|i| {
            let c = [2.0 * unit(3 * i) - 1.0, 2.0 * unit(3 * i + 1) - 1.0];
            let th = std::f64::consts::PI * unit(3 * i + 2);
            let (s, co) = th.sin_cos();
            let (l1, l2) = (1.0 / (a * a), 4.0 / (a * a));
            let m = [
                [l1 * co * co + l2 * s * s, (l1 - l2) * co * s],
                [(l1 - l2) * co * s, l1 * s * s + l2 * co * co],
            ];
            Ellipse { center: c, m }
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let domain = Domain::Box {
        lower: [-1.0, -1.0],
        upper: [1.0, 1.0],
    };
    let settings = CoverSettings::default();
    // A grid of 8 × 8 discs of radius 0.2 covering the box with overlap: a complete proof.
    let grid: Vec<Ellipse> = (0..64)
        .map(|i| Ellipse {
            center: [
                -0.875 + 0.25 * (i % 8) as f64,
                -0.875 + 0.25 * (i / 8) as f64,
            ],
            m: [[25.0, 0.0], [0.0, 25.0]],
        })
        .collect();
    assert!(prove_cover(&domain, &grid, &settings).unwrap().complete);
    c.bench_function("cover proof (64 discs, complete)", |b| {
        b.iter(|| prove_cover(&domain, &grid, &settings).unwrap())
    });
    let mut group = c.benchmark_group("greedy cover");
    group.sample_size(10);
    for (n, a) in [(1_000u64, 0.5), (10_000, 0.5), (10_000, 2.5)] {
        let cands = ellipses(n, a);
        group.bench_function(format!("{n} candidates, semi-axis {a}"), |b| {
            b.iter(|| greedy_cover(&domain, &cands, &settings).unwrap())
        });
    }
    group.finish();
    boxes(c, &settings);
    gaps(c, &settings);
}

/// What the game computes after each certified play on a 4-D Init (DESIGN.md §2.2
/// "Suggestions in p dimensions"): 40 balls of radius 0.3 at pseudo-random points of the unit
/// 4-box, a proof that hits the cell cap (so `prove_boxes` redoes it coarser), then the 8
/// suggested starts and the 24 × 24 map.
fn gaps(c: &mut Criterion, settings: &CoverSettings) {
    let mut group = c.benchmark_group("gaps");
    group.sample_size(10);
    let domain = BoxDomain {
        lower: vec![0.0; 4],
        upper: vec![1.0; 4],
    };
    let es: Vec<Ellipsoid> = (0..40u64)
        .map(|i| {
            let c: Vec<f64> = (0..4).map(|j| unit(11 * i + j)).collect();
            Ellipsoid::ball(&c, 0.3)
        })
        .collect();
    let proof = prove_boxes(&domain, &es, settings).unwrap();
    let deep = prove_boxes(
        &domain,
        &es,
        &CoverSettings {
            max_cells: 20_000_000,
            ..*settings
        },
    )
    .unwrap();
    eprintln!(
        "gaps: 40 balls, proof of {} cells, {:.3} covered (truncated: {}); without the cell cap: {} cells, {:.3}",
        proof.cells.len(),
        proof.covered_fraction,
        proof.truncated,
        deep.cells.len(),
        deep.covered_fraction
    );
    group.bench_function("prove 40 balls in 4-D", |b| {
        b.iter(|| prove_boxes(&domain, &es, settings).unwrap())
    });
    group.bench_function("suggest_boxes k = 8", |b| {
        b.iter(|| suggest_boxes(&domain, &es, &proof, 8))
    });
    group.bench_function("CoverMap 24 x 24", |b| {
        b.iter(|| CoverMap::of(&domain, &proof, [0, 1], [24, 24]).unwrap())
    });
    group.finish();
}

/// Covers in p dimensions (DESIGN.md §2.2 "Covers in p dimensions"): the unit box `[0, 1]^p`
/// by balls of radius 0.45 at the `3^p` points of the grid {1/6, 1/2, 5/6}^p, proved, and
/// chosen greedily from those balls and as many decoys: cells and time against `p`.
fn boxes(c: &mut Criterion, settings: &CoverSettings) {
    let mut group = c.benchmark_group("boxes");
    group.sample_size(10);
    for p in 2..=4usize {
        let domain = BoxDomain {
            lower: vec![0.0; p],
            upper: vec![1.0; p],
        };
        let ball = |center: Vec<f64>, r: f64| Ellipsoid::ball(&center, r);
        let grid: Vec<Ellipsoid> = (0..3usize.pow(p as u32))
            .map(|mut k| {
                let c = (0..p)
                    .map(|_| {
                        let t = [1.0 / 6.0, 0.5, 5.0 / 6.0][k % 3];
                        k /= 3;
                        t
                    })
                    .collect();
                ball(c, 0.45)
            })
            .collect();
        let proof = prove_boxes(&domain, &grid, settings).unwrap();
        assert!(proof.complete);
        let mut cands = grid.clone();
        for i in 0..grid.len() as u64 {
            let c = (0..p as u64).map(|j| unit(7 * i + j)).collect();
            cands.push(ball(c, 0.2));
        }
        let sel = greedy_boxes(&domain, &cands, settings).unwrap();
        assert!(sel.proof.complete);
        eprintln!(
            "p = {p}: {} balls, proof of {} cells; greedy over {} candidates chooses {}, {} cells",
            grid.len(),
            proof.cells.len(),
            cands.len(),
            sel.chosen.len(),
            sel.proof.cells.len()
        );
        group.bench_function(format!("proof p = {p}"), |b| {
            b.iter(|| prove_boxes(&domain, &grid, settings).unwrap())
        });
        group.bench_function(format!("greedy p = {p}"), |b| {
            b.iter(|| greedy_boxes(&domain, &cands, settings).unwrap())
        });
    }
    group.finish();
}

criterion_group!(cover_benches, benches);
criterion_main!(cover_benches);
