//! What a certificate looks like in a 3-D viewer: the output plane `(y_1, y_2)` as the scene's
//! `z = 0` plane, with the scenario's sets and, per trajectory, its nominal and output tube
//! (DESIGN.md §2: `‖C e(t)‖ ≤ r(t) σ_y` around the nominal output `C q*(t)`, with `r` as the
//! certificate states it: `r_0 e^{−αt}`, or §4.2's recursion for a sampled certificate), both
//! as a swept band drawn once and as the tube's disk moving over time.

use playsafe_certify::format::CertTrajectory;
use playsafe_certify::Certificate;
use playsafe_plants::{Region, Scenario};
use playsafe_report::geom::{colour, region_polygon, Pt, Rect, TrajView};

use crate::proto::{Entity, LineType, Primitive, Rgba, P3};
use crate::ros2::PathPose;

/// The coordinate frame of every entity and path.
pub const FRAME_ID: &str = "playsafe";

/// At most this many time steps are drawn; a longer certificate is drawn every `s`-th step
/// (and at each trajectory's goal step).
pub const MAX_FRAMES: usize = 5_000;

/// Unsafe, Goal and Init fills (the report's red, green and grey).
const UNSAFE: Rgba = Rgba(0.84, 0.19, 0.15, 0.45);
const GOAL: Rgba = Rgba(0.17, 0.63, 0.17, 0.45);
const INIT: Rgba = Rgba(0.5, 0.5, 0.5, 0.45);
const INK: Rgba = Rgba(0.1, 0.1, 0.1, 1.0);

/// The scene of one certificate.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Entities shown from the start: the sets, each tube's band and nominal, the covered
    /// Init ellipses, the checker's verdict.
    pub statics: Vec<Entity>,
    /// Per drawn time step (ns, increasing): each moving trajectory's tube disk at that time
    /// (entity `tube/<id>/now`, replacing the previous one).
    pub frames: Vec<(u64, Vec<Entity>)>,
    /// Per trajectory (id): its nominal as path poses, one per step `0..=k_g`.
    pub paths: Vec<(usize, Vec<PathPose>)>,
    /// The time step drawn (a multiple of `h`).
    pub frame_step: f64,
}

fn at(p: Pt) -> P3 {
    [p.0, p.1, 0.0]
}

/// `k h` rounded to the nanosecond (so 0.02 · 165 reads 3.3, not 3.3000000000000003).
fn seconds(k: usize, h: f64) -> f64 {
    (k as f64 * h * 1e9).round() / 1e9
}

fn ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// A convex polygon as a fan of triangles and its outline.
fn filled(points: &[Pt], fill: Rgba, outline: Rgba) -> Vec<Primitive> {
    let tri = (1..points.len().saturating_sub(1))
        .flat_map(|i| [at(points[0]), at(points[i]), at(points[i + 1])])
        .collect();
    vec![
        Primitive::Triangles {
            points: tri,
            color: fill,
        },
        Primitive::Line {
            kind: LineType::Loop,
            points: points.iter().map(|&p| at(p)).collect(),
            thickness: 1.5,
            color: outline,
        },
    ]
}

fn set(id: String, region: &Region, fill: Rgba, label: &str) -> Entity {
    Entity {
        id,
        time_ns: 0,
        frame_id: FRAME_ID.into(),
        metadata: vec![("set".into(), label.into())],
        primitives: filled(
            &region_polygon(region),
            fill,
            Rgba(fill.0, fill.1, fill.2, 1.0),
        ),
    }
}

/// Unit tangents of a polyline (central differences; the previous one where it stands still,
/// `+x` if it never moves).
fn tangents(c: &[Pt]) -> Vec<Pt> {
    let mut out: Vec<Pt> = Vec::with_capacity(c.len());
    for k in 0..c.len() {
        let (a, b) = (c[k.saturating_sub(1)], c[(k + 1).min(c.len() - 1)]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let n = dx.hypot(dy);
        out.push(if n > 1e-12 {
            (dx / n, dy / n)
        } else {
            out.last().copied().unwrap_or((1.0, 0.0))
        });
    }
    // Leading stand-still samples take the first direction of travel.
    if let Some(first) = (0..c.len()).find(|&k| {
        let (a, b) = (c[k.saturating_sub(1)], c[(k + 1).min(c.len() - 1)]);
        (b.0 - a.0).hypot(b.1 - a.1) > 1e-12
    }) {
        let t = out[first];
        out[..first].iter_mut().for_each(|o| *o = t);
    }
    out
}

/// `n` points of the half circle of radius `r` about `c` from `c + r·nrm` through `c + r·dir`
/// to `c − r·nrm`.
fn half_circle(c: Pt, r: f64, nrm: Pt, dir: Pt, n: usize) -> Vec<Pt> {
    (0..=n)
        .map(|i| {
            let (s, co) = (std::f64::consts::PI * i as f64 / n as f64).sin_cos();
            (
                c.0 + r * (co * nrm.0 + s * dir.0),
                c.1 + r * (co * nrm.1 + s * dir.1),
            )
        })
        .collect()
}

/// The swept band of disks of radii `r_k` about `c_k`: a strip between the offset curves
/// `c_k ± r_k n_k` with half-disk caps at both ends (a picture: between samples and at sharp
/// turns the union of the disks is approximated), and its outline.
fn band(c: &[Pt], r: &[f64], fill: Rgba, edge: Rgba) -> Vec<Primitive> {
    let t = tangents(c);
    let side = |k: usize, s: f64| {
        let n = (-t[k].1, t[k].0);
        (c[k].0 + s * r[k] * n.0, c[k].1 + s * r[k] * n.1)
    };
    let mut tri = Vec::new();
    for k in 0..c.len().saturating_sub(1) {
        let (l0, r0, l1, r1) = (
            side(k, 1.0),
            side(k, -1.0),
            side(k + 1, 1.0),
            side(k + 1, -1.0),
        );
        tri.extend([at(l0), at(r0), at(l1), at(r0), at(r1), at(l1)]);
    }
    let last = c.len() - 1;
    let n0 = (-t[0].1, t[0].0);
    let nl = (-t[last].1, t[last].0);
    let start = half_circle(c[0], r[0], n0, (-t[0].0, -t[0].1), 24);
    let end = half_circle(c[last], r[last], (-nl.0, -nl.1), t[last], 24);
    for (centre, cap) in [(c[0], &start), (c[last], &end)] {
        for w in cap.windows(2) {
            tri.extend([at(centre), at(w[0]), at(w[1])]);
        }
    }
    // The outline: left edge, end cap, right edge back, start cap.
    let mut outline: Vec<P3> = (0..c.len()).map(|k| at(side(k, 1.0))).collect();
    outline.extend(end.iter().map(|&p| at(p)));
    outline.extend((0..c.len()).rev().map(|k| at(side(k, -1.0))));
    outline.extend(start.iter().map(|&p| at(p)));
    vec![
        Primitive::Triangles {
            points: tri,
            color: fill,
        },
        Primitive::Line {
            kind: LineType::Loop,
            points: outline,
            thickness: 1.0,
            color: edge,
        },
    ]
}

fn circle(c: Pt, r: f64, n: usize) -> Vec<P3> {
    playsafe_report::geom::circle(c, r, n)
        .into_iter()
        .map(at)
        .collect()
}

/// Whether Init's first two parameters are the output coordinates, so that a covered ellipse
/// of Init offsets is a set of the output plane.
fn init_in_plane(scenario: &Scenario) -> bool {
    let out = scenario.plant.plant().output_coords();
    scenario.init.vary.len() >= 2 && scenario.init.vary[..2] == out[..2]
}

fn tube_statics(v: &TrajView, t: &CertTrajectory, in_plane: bool, scale: f64) -> Vec<Entity> {
    let rgb = colour(v.id);
    // The band at sample k is the tube during step k (the goal sample's own at the end).
    let swept: Vec<f64> = v.during.iter().chain(v.radii.last()).copied().collect();
    let mut prims = band(&v.outputs, &swept, Rgba::of(rgb, 0.22), Rgba::of(rgb, 0.6));
    prims.push(Primitive::Line {
        kind: LineType::Strip,
        points: v.outputs.iter().map(|&p| at(p)).collect(),
        thickness: 2.5,
        color: Rgba::of(rgb, 1.0),
    });
    // The tube's disk once a second, thin.
    let every = ((1.0 / v.h).round() as usize).max(1);
    for k in (0..v.outputs.len()).step_by(every) {
        prims.push(Primitive::Line {
            kind: LineType::Loop,
            points: circle(v.outputs[k], v.radii[k], 48),
            thickness: 1.0,
            color: Rgba::of(rgb, 0.8),
        });
    }
    prims.push(Primitive::Sphere {
        center: at(v.outputs[0]),
        diameter: 0.6 * scale,
        color: Rgba::of(rgb, 1.0),
    });
    let metadata = vec![
        ("trajectory".into(), v.id.to_string()),
        (
            "source".into(),
            format!(
                "{} ({}, episode {})",
                t.source.kind, t.source.name, t.source.episode
            ),
        ),
        ("file".into(), t.source.file.clone()),
        ("alpha".into(), format!("{}", t.alpha)),
        ("r0".into(), format!("{}", t.r0)),
        ("sigma_y".into(), format!("{}", t.sigma_y)),
        (
            "goal_time".into(),
            format!("{} s", seconds(t.goal_step, v.h)),
        ),
    ];
    let mut out = vec![Entity {
        id: format!("tube/{}/band", v.id),
        time_ns: 0,
        frame_id: FRAME_ID.into(),
        metadata,
        primitives: prims,
    }];
    if let (true, Some(e)) = (in_plane, v.ellipse) {
        out.push(Entity {
            id: format!("tube/{}/covered", v.id),
            time_ns: 0,
            frame_id: FRAME_ID.into(),
            metadata: vec![(
                "set".into(),
                "the Init offsets this tube covers (DESIGN.md §2)".into(),
            )],
            primitives: vec![Primitive::Line {
                kind: LineType::Loop,
                points: e.boundary(64).into_iter().map(at).collect(),
                thickness: 1.5,
                color: Rgba::of(rgb, 1.0),
            }],
        });
    }
    out
}

fn now(v: &TrajView, k: usize, time_ns: u64, scale: f64) -> Entity {
    let rgb = colour(v.id);
    Entity {
        id: format!("tube/{}/now", v.id),
        time_ns,
        frame_id: FRAME_ID.into(),
        metadata: vec![
            ("step".into(), k.to_string()),
            ("tube_radius".into(), format!("{}", v.radii[k])),
        ],
        primitives: vec![
            Primitive::Disk {
                center: at(v.outputs[k]),
                diameter: 2.0 * v.radii[k],
                height: 0.05 * scale,
                color: Rgba::of(rgb, 0.45),
            },
            Primitive::Sphere {
                center: at(v.outputs[k]),
                diameter: 0.8 * scale,
                color: Rgba::of(rgb, 1.0),
            },
        ],
    }
}

/// The nominal's poses: its outputs with the direction of travel (the car's heading where
/// the report has it), stamped `k h`.
fn path_poses(v: &TrajView) -> Vec<PathPose> {
    let t = tangents(&v.outputs);
    (0..v.outputs.len())
        .map(|k| PathPose {
            position: at(v.outputs[k]),
            yaw: v.headings.get(k).copied().unwrap_or(t[k].1.atan2(t[k].0)),
            time_ns: ns(k as f64 * v.h),
        })
        .collect()
}

/// The scene of `cert` (its scenario `scenario`), with the checker's `verdict` shown as text.
pub fn scene(cert: &Certificate, scenario: &Scenario, verdict: &str) -> Scene {
    // Each view with its trajectory (a certificate's ids need not be its indices: the checker
    // judges that, the picture must not depend on it).
    let (views, trajectories): (Vec<TrajView>, Vec<&CertTrajectory>) =
        playsafe_report::geom::trajectory_views(cert, scenario)
            .into_iter()
            .zip(&cert.trajectories)
            .filter(|(v, _)| !v.outputs.is_empty())
            .unzip();
    let init = scenario
        .init
        .output_image(scenario.plant.plant().output_coords());
    let mut content = Rect::empty();
    for r in scenario.unsafe_sets.iter().chain([&scenario.goal, &init]) {
        region_polygon(r).into_iter().for_each(|p| content.add(p));
    }
    for v in &views {
        for (&c, &r) in v.outputs.iter().zip(&v.radii) {
            content.add_disk(c, r);
        }
    }
    let content = content.padded(0.04);
    // Marker sizes: a hundredth of the scene.
    let scale = 0.01 * content.size().0.max(content.size().1);
    let mut statics: Vec<Entity> = scenario
        .unsafe_sets
        .iter()
        .enumerate()
        .map(|(i, r)| set(format!("unsafe/{i}"), r, UNSAFE, "Unsafe"))
        .collect();
    statics.push(set("goal".into(), &scenario.goal, GOAL, "Goal"));
    statics.push(set("init".into(), &init, INIT, "Init (output image)"));
    let in_plane = init_in_plane(scenario);
    for (v, t) in views.iter().zip(&trajectories) {
        statics.extend(tube_statics(v, t, in_plane, scale));
    }
    statics.push(Entity {
        id: "verdict".into(),
        time_ns: 0,
        frame_id: FRAME_ID.into(),
        metadata: vec![("checker".into(), verdict.into())],
        primitives: vec![Primitive::Text {
            at: [content.x0, content.y1, 0.0],
            text: format!("{} · {} tubes · {verdict}", scenario.name, views.len()),
            size: 14.0,
            color: INK,
        }],
    });

    let h = cert.scenario.h;
    let last = views.iter().map(|v| v.outputs.len() - 1).max().unwrap_or(0);
    let stride = last / MAX_FRAMES + 1;
    let mut drawn = vec![None::<usize>; views.len()];
    let mut frames = Vec::new();
    let steps = (0..=last)
        .step_by(stride)
        .chain((last % stride != 0).then_some(last));
    for k in steps {
        let time_ns = ns(k as f64 * h);
        let entities: Vec<Entity> = views
            .iter()
            .zip(drawn.iter_mut())
            .filter_map(|(v, d)| {
                let kk = k.min(v.outputs.len() - 1);
                (*d != Some(kk)).then(|| {
                    *d = Some(kk);
                    now(v, kk, time_ns, scale)
                })
            })
            .collect();
        if !entities.is_empty() {
            frames.push((time_ns, entities));
        }
    }
    Scene {
        statics,
        frames,
        paths: views.iter().map(|v| (v.id, path_poses(v))).collect(),
        frame_step: stride as f64 * h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shipped certificate and its scenario.
    fn shipped(name: &str) -> (Certificate, Scenario) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let cert = playsafe_certify::read_certificate(
            &root.join("certificates").join(format!("{name}.cert.json")),
        )
        .unwrap();
        let s = Scenario::resolve(&cert.scenario.name, &root.join("datasets")).unwrap();
        (cert, s)
    }

    /// Hostile certificates are drawn as far as they can be, never panic: ids that are not
    /// indices, a trajectory whose states have the wrong size (left out), none at all.
    #[test]
    fn odd_certificates_draw_what_they_can() {
        let (mut cert, s) = shipped("point-mass.sampled");
        let n = cert.trajectories.len();
        cert.trajectories[0].id = 1_000_000;
        cert.trajectories[1].q[3] = vec![0.0; 3];
        let scene = scene(&cert, &s, "invalid: test");
        let ids: Vec<&str> = scene.statics.iter().map(|e| e.id.as_str()).collect();
        assert!(ids.contains(&"tube/1000000/band"), "{ids:?}");
        assert_eq!(scene.paths.len(), n - 1);
        assert!(!ids.contains(&format!("tube/{}/band", cert.trajectories[1].id).as_str()));
        cert.trajectories.clear();
        let empty = super::scene(&cert, &s, "invalid: test");
        assert!(empty.frames.is_empty() && empty.paths.is_empty());
        assert!(empty.statics.iter().any(|e| e.id == "goal"));
    }

    #[test]
    fn tangents_follow_the_path_and_survive_stand_stills() {
        let c = [(0.0, 0.0), (0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (1.0, 1.0)];
        let t = tangents(&c);
        assert_eq!(t[0], (1.0, 0.0));
        assert_eq!(t[1], (1.0, 0.0));
        let s = 0.5f64.sqrt();
        assert!((t[2].0 - s).abs() < 1e-15 && (t[2].1 - s).abs() < 1e-15);
        assert_eq!(t[4], (0.0, 1.0));
        assert_eq!(tangents(&[(2.0, 2.0)]), vec![(1.0, 0.0)]);
    }

    #[test]
    fn a_straight_band_is_its_rectangle_and_two_half_disks() {
        let c: Vec<Pt> = (0..=10).map(|k| (k as f64 * 0.1, 0.0)).collect();
        let r = vec![0.2; c.len()];
        let prims = band(&c, &r, INIT, INK);
        let Primitive::Triangles { points, .. } = &prims[0] else {
            panic!("triangles first")
        };
        let area: f64 = points
            .chunks(3)
            .map(|t| {
                0.5 * ((t[1][0] - t[0][0]) * (t[2][1] - t[0][1])
                    - (t[2][0] - t[0][0]) * (t[1][1] - t[0][1]))
                    .abs()
            })
            .sum();
        // 1 × 0.4 plus a disk of radius 0.2 drawn as two 24-gon halves.
        let disk = 0.5 * 48.0 * 0.04 * (std::f64::consts::TAU / 48.0).sin();
        assert!((area - (0.4 + disk)).abs() < 1e-12, "{area}");
        // Every corner lies in the swept disks: within 0.2 of the segment [0, 1] × {0}.
        for p in points {
            assert!(
                (p[0] - p[0].clamp(0.0, 1.0)).hypot(p[1]) <= 0.2 + 1e-12,
                "{p:?}"
            );
        }
    }
}
