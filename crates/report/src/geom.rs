//! Plane geometry for the figures: the views (data rectangles with equal aspect), the sets
//! as polygons, covered ellipses, clipping, and the per-trajectory data the figures share.

use playsafe_certify::format::{CertEllipse, CertTrajectory};
use playsafe_certify::Certificate;
use playsafe_flat::core::LinearCore;
use playsafe_plants::{InputRule, Region, Scenario};

/// A point of the plane.
pub type Pt = (f64, f64);

/// An axis-aligned rectangle of data coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Lower x.
    pub x0: f64,
    /// Upper x.
    pub x1: f64,
    /// Lower y.
    pub y0: f64,
    /// Upper y.
    pub y1: f64,
}

impl Rect {
    /// The empty rectangle (grows with [`Rect::add`]).
    pub fn empty() -> Self {
        Self {
            x0: f64::INFINITY,
            x1: f64::NEG_INFINITY,
            y0: f64::INFINITY,
            y1: f64::NEG_INFINITY,
        }
    }

    /// Grows the rectangle by a point (non-finite points are ignored).
    pub fn add(&mut self, p: Pt) {
        if p.0.is_finite() && p.1.is_finite() {
            self.x0 = self.x0.min(p.0);
            self.x1 = self.x1.max(p.0);
            self.y0 = self.y0.min(p.1);
            self.y1 = self.y1.max(p.1);
        }
    }

    /// Grows the rectangle by a disk.
    pub fn add_disk(&mut self, c: Pt, r: f64) {
        if r.is_finite() {
            self.add((c.0 - r, c.1 - r));
            self.add((c.0 + r, c.1 + r));
        }
    }

    /// Width and height.
    pub fn size(&self) -> (f64, f64) {
        (self.x1 - self.x0, self.y1 - self.y0)
    }

    /// The rectangle padded by `frac` of its larger side on every side; a degenerate or empty
    /// rectangle becomes a unit square around its centre (or the origin).
    pub fn padded(&self, frac: f64) -> Self {
        if !(self.x0 <= self.x1 && self.y0 <= self.y1) {
            return Self {
                x0: -1.0,
                x1: 1.0,
                y0: -1.0,
                y1: 1.0,
            };
        }
        let (w, h) = self.size();
        let pad = (w.max(h) * frac).max(1e-3);
        Self {
            x0: self.x0 - pad,
            x1: self.x1 + pad,
            y0: self.y0 - pad,
            y1: self.y1 + pad,
        }
    }

    /// The smallest rectangle around this one with aspect `w / h = aspect`, centred on it.
    pub fn with_aspect(&self, aspect: f64) -> Self {
        let (w, h) = self.size();
        let (cx, cy) = (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1));
        let (w, h) = if w / h > aspect {
            (w, w / aspect)
        } else {
            (h * aspect, h)
        };
        Self {
            x0: cx - 0.5 * w,
            x1: cx + 0.5 * w,
            y0: cy - 0.5 * h,
            y1: cy + 0.5 * h,
        }
    }
}

/// Pixel layout of an equal-aspect plane figure: the data view and the figure size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneLayout {
    /// The data rectangle shown.
    pub view: Rect,
    /// Figure width and height (pixels).
    pub size: (u32, u32),
}

/// Margins of the plane figures (pixels): outer margin, left and bottom label areas, title.
pub const MARGIN: u32 = 14;
/// Left label area.
pub const Y_LABELS: u32 = 58;
/// Bottom label area.
pub const X_LABELS: u32 = 44;
/// Title band on top.
pub const TITLE: u32 = 30;

/// Lays out an equal-aspect figure `width` pixels wide showing at least `content`; the plot's
/// height is kept within `[min_h, max_h]` pixels by widening the other axis's range.
pub fn plane_layout(content: Rect, width: u32, min_h: u32, max_h: u32) -> PlaneLayout {
    let pw = f64::from(width - 2 * MARGIN - Y_LABELS);
    let (w, h) = content.size();
    let ph = (pw * h / w)
        .clamp(f64::from(min_h), f64::from(max_h))
        .round();
    let view = content.with_aspect(pw / ph);
    PlaneLayout {
        view,
        size: (width, ph as u32 + 2 * MARGIN + X_LABELS + TITLE),
    }
}

/// A region as a closed polygon (disks by 96 vertices).
pub fn region_polygon(region: &Region) -> Vec<Pt> {
    match region {
        Region::Disk { center, radius } => circle((center[0], center[1]), *radius, 96),
        Region::Polygon(p) => p.vertices.iter().map(|v| (v[0], v[1])).collect(),
    }
}

/// `n` points on a circle.
pub fn circle(c: Pt, r: f64, n: usize) -> Vec<Pt> {
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

/// The eigenvalues (larger first) and the angle of the larger one's eigenvector of a
/// symmetric 2×2 matrix `[[a, b], [b, d]]`.
fn sym_eigen(a: f64, b: f64, d: f64) -> (f64, f64, f64) {
    let mean = 0.5 * (a + d);
    let rad = (0.5 * (a - d)).hypot(b);
    (mean + rad, mean - rad, 0.5 * (2.0 * b).atan2(a - d))
}

/// A covered ellipse `{d : (d − c)ᵀ M (d − c) ≤ 1}` in closed form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllipseShape {
    /// Centre.
    pub center: Pt,
    /// Semi-axis along the angle `angle` (`1/sqrt(λmax)`, the smaller one).
    pub minor: f64,
    /// The other semi-axis (`1/sqrt(λmin)`).
    pub major: f64,
    /// Direction of the minor semi-axis (radians).
    pub angle: f64,
}

impl EllipseShape {
    /// The ellipse of a certificate, if `M` is a finite positive definite 2×2 matrix.
    pub fn of(e: &CertEllipse) -> Option<Self> {
        let (c, m) = (&e.center, &e.m);
        if c.len() != 2 || m.len() != 2 || m.iter().any(|r| r.len() != 2) {
            return None;
        }
        let b = 0.5 * (m[0][1] + m[1][0]);
        let (hi, lo, angle) = sym_eigen(m[0][0], b, m[1][1]);
        let ok = [c[0], c[1], hi, lo, angle].iter().all(|v| v.is_finite()) && lo > 0.0;
        ok.then(|| Self {
            center: (c[0], c[1]),
            minor: 1.0 / hi.sqrt(),
            major: 1.0 / lo.sqrt(),
            angle,
        })
    }

    /// The ellipse with both semi-axes times `f`: `M / f²` (a heading slab's ellipse shrunk
    /// to `r_0 − ρ` is `f = (r_0 − ρ) / r_0`, DESIGN.md §2 "Init over a heading").
    pub fn scaled(&self, f: f64) -> Self {
        Self {
            minor: self.minor * f,
            major: self.major * f,
            ..*self
        }
    }

    /// `n` points on the boundary.
    pub fn boundary(&self, n: usize) -> Vec<Pt> {
        let (ca, sa) = (self.angle.cos(), self.angle.sin());
        (0..n)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / n as f64;
                let (u, v) = (self.minor * t.cos(), self.major * t.sin());
                (
                    self.center.0 + ca * u - sa * v,
                    self.center.1 + sa * u + ca * v,
                )
            })
            .collect()
    }
}

/// The covered radius of a trajectory: the smallest semi-axis `1/sqrt(λmax(M))`.
pub fn covered_radius(e: &CertEllipse) -> Option<f64> {
    EllipseShape::of(e).map(|s| s.minor)
}

/// Liang–Barsky: the part of segment `[a, b]` inside `r`, if any.
pub fn clip_segment(a: Pt, b: Pt, r: &Rect) -> Option<(Pt, Pt)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - r.x0),
        (dx, r.x1 - a.0),
        (-dy, a.1 - r.y0),
        (dy, r.y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    // The ends themselves when not cut, so that callers can test for continuity exactly.
    let at = |t: f64| match t {
        0.0 => a,
        1.0 => b,
        t => (a.0 + t * dx, a.1 + t * dy),
    };
    (t0 <= t1).then(|| (at(t0), at(t1)))
}

/// A closed polyline clipped to `r`: the visible runs, each an open polyline.
pub fn clip_closed(points: &[Pt], r: &Rect) -> Vec<Vec<Pt>> {
    let mut runs: Vec<Vec<Pt>> = Vec::new();
    let n = points.len();
    let mut open = false;
    for i in 0..n {
        let (a, b) = (points[i], points[(i + 1) % n]);
        match clip_segment(a, b, r) {
            Some((p, q)) => {
                if !(open && p == a) {
                    runs.push(vec![p]);
                }
                runs.last_mut().expect("a run").push(q);
                open = q == b;
            }
            None => open = false,
        }
    }
    // A run that wraps around the start joins the first one.
    if runs.len() > 1 && open && runs[0].first() == Some(&points[0]) {
        let first = runs.remove(0);
        runs.last_mut()
            .expect("a run")
            .extend(first.into_iter().skip(1));
    }
    runs
}

/// What the figures need of one certified trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajView {
    /// The trajectory's id in the certificate.
    pub id: usize,
    /// Nominal outputs `C q*_k`, `k = 0..=k_g` (empty if the state size does not fit the plant).
    pub outputs: Vec<Pt>,
    /// Output-tube radii `r_k σ_y` at the samples, `k = 0..=k_g`: `r_k = r_0 e^{−α k h}`, or
    /// a sampled certificate's recursion (DESIGN.md §4.2; `playsafe_certify::radii`).
    pub radii: Vec<f64>,
    /// Output-tube radii during each step `k = 0..k_g` (times `σ_y`): `r_k` again, or a sampled
    /// certificate's `μ r_k + β E + γ Δ_k`.
    pub during: Vec<f64>,
    /// The step `h`.
    pub h: f64,
    /// The covered ellipse of Init offsets (for an Init over a heading, the XY ellipse at the
    /// trajectory's own heading, `ρ = 0`: DESIGN.md §2 "Init over a heading").
    pub ellipse: Option<EllipseShape>,
    /// The tube's initial radius `r_0` (a heading slab's ellipse is shrunk to `r_0 − ρ`).
    pub r0: f64,
    /// The Init offset the nominal starts from, its first two entries (for an Init over a
    /// heading `d_i = (X_i, Y_i, θ_i)`: its XY part).
    pub offset: Option<Pt>,
    /// The car's heading `θ_k` along the nominal, the `θ` of `Ξ(q*_k)`, `k = 0..=k_g` (the
    /// direction of travel `atan2(Ẏ, Ẋ)`); empty for the other plants, whose angle (if any)
    /// is not a heading in the output plane.
    pub headings: Vec<f64>,
}

/// The car's wheelbase `L` (m) when the scenario's plant is a car (the figures then draw its
/// body along the nominal), from the seam's input rule.
pub fn car_wheelbase(scenario: &Scenario) -> Option<f64> {
    match scenario.plant.seam().input_rule(&scenario.input) {
        Ok(InputRule::CarBand { car, .. }) => Some(car.wheelbase),
        _ => None,
    }
}

/// The figure data of every trajectory of `cert` (the output map `C` of the scenario's plant).
pub fn trajectory_views(cert: &Certificate, scenario: &Scenario) -> Vec<TrajView> {
    let cy = LinearCore::for_plant(&scenario.plant).cy;
    let h = cert.scenario.h;
    let car = car_wheelbase(scenario).is_some();
    let slice = crate::figures::coverage::slice::slice_point(scenario);
    cert.trajectories
        .iter()
        .map(|t| {
            let mut view = view_of(t, &cy, h);
            if let Some(r) = playsafe_certify::radii::tube_radii(cert, t, scenario) {
                if r.at_sample.len() == view.radii.len() {
                    view.radii = r.at_sample.iter().map(|r| r * t.sigma_y).collect();
                    view.during = r.during.iter().map(|r| r * t.sigma_y).collect();
                }
            }
            if let Some(z) = &slice {
                // Figure 2 of a p ≥ 3 Init draws the ellipsoid's cut by its plane.
                view.ellipse = crate::figures::coverage::slice::slice_ellipse(&t.ellipse, z)
                    .and_then(|e| EllipseShape::of(&e));
            }
            if car && !view.outputs.is_empty() {
                view.headings = headings(scenario, &t.q[..view.outputs.len()]);
            }
            view
        })
        .collect()
}

/// `θ` of `Ξ(q)` per core state (the car's `x = (X, Y, θ, v)`); empty if any `q` is outside the
/// flat map's domain.
fn headings(scenario: &Scenario, q: &[Vec<f64>]) -> Vec<f64> {
    let transform = scenario.transform();
    let theta = scenario
        .plant
        .plant()
        .state_names()
        .iter()
        .position(|n| *n == "theta");
    let Some(i) = theta else {
        return Vec::new();
    };
    q.iter()
        .map(|q| {
            let q = nalgebra::DVector::from_column_slice(q);
            transform.plant_state(&q).ok().map(|(x, _)| x[i])
        })
        .collect::<Option<Vec<f64>>>()
        .unwrap_or_default()
}

fn view_of(t: &CertTrajectory, cy: &nalgebra::DMatrix<f64>, h: f64) -> TrajView {
    let last = t.goal_step.min(t.q.len().saturating_sub(1));
    let steps = if t.q.is_empty() { 0 } else { last + 1 };
    let outputs = if cy.nrows() == 2 && t.q.iter().all(|q| q.len() == cy.ncols()) {
        t.q[..steps]
            .iter()
            .map(|q| {
                let y = |row: usize| (0..q.len()).map(|j| cy[(row, j)] * q[j]).sum::<f64>();
                (y(0), y(1))
            })
            .collect()
    } else {
        Vec::new()
    };
    let radii: Vec<f64> = (0..steps)
        .map(|k| t.r0 * (-t.alpha * k as f64 * h).exp() * t.sigma_y)
        .collect();
    TrajView {
        id: t.id,
        outputs,
        during: radii[..steps.saturating_sub(1)].to_vec(),
        radii,
        h,
        ellipse: EllipseShape::of(&t.ellipse),
        r0: t.r0,
        offset: (t.init_offset.len() >= 2).then(|| (t.init_offset[0], t.init_offset[1])),
        headings: Vec::new(),
    }
}

/// The trajectory colours (no reds or greens: those are Unsafe and Goal).
pub const PALETTE: [(u8, u8, u8); 10] = [
    (47, 109, 181),
    (224, 138, 30),
    (138, 85, 181),
    (31, 159, 174),
    (181, 85, 138),
    (122, 106, 58),
    (59, 74, 156),
    (194, 160, 30),
    (90, 143, 216),
    (156, 107, 78),
];

/// The colour of trajectory `id`.
pub fn colour(id: usize) -> (u8, u8, u8) {
    PALETTE[id % PALETTE.len()]
}

/// The colour of trajectory `id` as CSS `#rrggbb`.
pub fn colour_hex(id: usize) -> String {
    let (r, g, b) = colour(id);
    format!("#{r:02x}{g:02x}{b:02x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_axes_follow_the_eigenvectors() {
        let e = CertEllipse {
            center: vec![1.0, 2.0],
            m: vec![vec![4.0, 0.0], vec![0.0, 1.0]],
        };
        let s = EllipseShape::of(&e).unwrap();
        assert!((s.minor - 0.5).abs() < 1e-15 && (s.major - 1.0).abs() < 1e-15);
        for p in s.boundary(32) {
            let (u, v) = (p.0 - 1.0, p.1 - 2.0);
            assert!((4.0 * u * u + v * v - 1.0).abs() < 1e-12);
        }
        let bad = CertEllipse {
            center: vec![0.0, 0.0],
            m: vec![vec![1.0, 2.0], vec![2.0, 1.0]],
        };
        assert!(EllipseShape::of(&bad).is_none());
    }

    #[test]
    fn clipping_keeps_the_inside() {
        let r = Rect {
            x0: 0.0,
            x1: 1.0,
            y0: 0.0,
            y1: 1.0,
        };
        let (a, b) = clip_segment((-1.0, 0.5), (2.0, 0.5), &r).unwrap();
        assert_eq!((a, b), ((0.0, 0.5), (1.0, 0.5)));
        assert!(clip_segment((-1.0, 2.0), (2.0, 2.0), &r).is_none());
        // A big circle around the square is invisible; a small one inside is one run.
        assert!(clip_closed(&circle((0.5, 0.5), 5.0, 64), &r).is_empty());
        let runs = clip_closed(&circle((0.5, 0.5), 0.2, 64), &r);
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].len(), 65);
        // A circle through the square's edge leaves one or more runs inside it.
        let runs = clip_closed(&circle((0.0, 0.5), 0.3, 64), &r);
        assert_eq!(runs.len(), 1);
        assert!(runs[0].iter().all(|p| p.0 >= 0.0));
    }
}
