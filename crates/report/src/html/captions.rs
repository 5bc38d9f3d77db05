//! The figures' captions (HTML, every text from the inputs escaped): what each figure shows,
//! for figure 2 also the heading slabs of an Init over a heading (DESIGN.md §2.2).

use std::fmt::Write as _;

use playsafe_certify::Certificate;
use playsafe_plants::Scenario;

use super::num;

/// Caption of figure 1.
pub fn caption_scene(s: &Scenario) -> String {
    let mut caption = "Figure 1. The output plane: Unsafe sets (red), Goal (green), Init's output \
         image (grey), each certified trajectory's nominal output path C&nbsp;q*<sub>k</sub> (its \
         start a dot) and its output tube, the union of the disks of radius \
         r<sub>k</sub>&nbsp;σ<sub>y</sub>, r<sub>k</sub> = r<sub>0</sub>&nbsp;e<sup>−α k h</sup>, \
         around the nominal outputs (shaded), up to the goal step, whose disk is outlined."
        .to_string();
    if let Some(l) = crate::geom::car_wheelbase(s) {
        let _ = write!(
            caption,
            " The car is drawn along each nominal every {} s, from the start: its rear axle on \
             the path (the output y = (X, Y)), pointed along its heading \
             θ = atan2(Ẏ*, Ẋ*) of the nominal's Ξ(q*<sub>k</sub>); to scale (wheelbase {} m), \
             or {} pixels between the axles where that is larger.",
            num(crate::figures::CAR_EVERY, 3),
            num(l, 4),
            crate::figures::CAR_MIN_PX,
        );
    }
    caption
}

/// Caption of figure 2; for an Init over a heading, its slabs and panels (DESIGN.md §2.2
/// "Heading slabs").
pub fn caption_coverage(cert: &Certificate) -> String {
    let cells = &cert.coverage.cells;
    let count = |v: &str| cells.iter().filter(|c| c.verdict == v).count();
    let (covered, outside) = (count("covered"), count("outside"));
    let unproved = cells.len() - covered - outside;
    let p = cert.scenario.init.vary.len();
    let mut caption = match crate::figures::heading_slabs(cells) {
        None if p >= 3 => format!(
            "Figure 2. Init coverage of a {p}-D Init (DESIGN.md §2 “Init in p dimensions”): the \
             cover proof has {} {p}-D cells ({covered} covered, {unproved} unproved), made by \
             halving one axis at a time; the figure cuts them by the plane of the first two \
             offset coordinates through the centre of Init's box in the others (the cells the \
             plane meets, coloured by the serving trajectory, unproved ones red and hatched), \
             and each trajectory's ellipsoid {{d : (d − c)ᵀ M (d − c) ≤ 1}} by the same plane (an \
             ellipse, outlined, where the plane meets it). A trajectory whose ellipsoid the \
             plane misses serves other parts of Init.",
            cells.len()
        ),
        None => format!(
            "Figure 2. Init coverage in offset coordinates d: the cover proof's {} cells \
             ({covered} covered, coloured by the serving trajectory; {outside} outside D, grey; \
             {unproved} unproved, red and hatched), each trajectory's covered ellipse \
             {{d : (d − c)ᵀ M (d − c) ≤ 1}} (outlined) and its nominal's offset (a dot), and D.",
            cells.len()
        ),
        Some(slabs) => {
            let n = slabs.len();
            let shown = if n > crate::figures::MAX_PANELS {
                format!(
                    " (the first {} in heading order; {} more are not shown)",
                    crate::figures::MAX_PANELS,
                    n - crate::figures::MAX_PANELS
                )
            } else {
                ", in heading order".to_string()
            };
            format!(
                "Figure 2. Init coverage over a heading, d = (X, Y, θ): the cover proof has {n} \
                 heading {slabs}, intervals of θ tiling its range, and the figure shows one panel \
                 per slab{shown} (DESIGN.md §2.2 “Heading slabs”). A panel shows D's XY box with \
                 the slab's cells (of all {} cells: {covered} covered, coloured by the serving \
                 trajectory; {outside} outside D, grey; {unproved} unproved, red and hatched), \
                 each serving trajectory's ellipse shrunk by the slab's ρ, \
                 {{p : (p − c)ᵀ M (p − c) ≤ ((r<sub>0</sub> − ρ)/r<sub>0</sub>)²}} (outlined; \
                 ρ bounds the start error the slab's headings add, DESIGN.md §2 “Init over a \
                 heading”), and its nominal's offset (X<sub>i</sub>, Y<sub>i</sub>) (a dot).",
                cells.len(),
                slabs = if n == 1 { "slab" } else { "slabs" },
            )
        }
    };
    match crate::figures::undrawn_cells(cells) {
        0 => {}
        1 => caption.push_str(" One malformed cell is not drawn."),
        k => {
            let _ = write!(caption, " {k} malformed cells are not drawn.");
        }
    }
    caption
}

/// Caption of figure 3.
pub fn caption_radius() -> String {
    "Figure 3. The output-tube radius r<sub>k</sub>&nbsp;σ<sub>y</sub> against t = k h for each \
     trajectory, up to its goal step (dot); the dashed line is the Goal disk's radius. The \
     defect terms of the radius recursion (about 1e−12) are not drawn."
        .into()
}

/// Caption of figure 4.
pub fn caption_curves() -> String {
    "Figure 4. Coverage curves: the certified covered fraction of Init after the greedy \
     cover's first 1, 2, … trajectories of each source certified alone. Dashed, with squares: \
     the covered fraction by the first 1, 2, 3, 4, 6, 8, … plays in that order together with \
     the valid blends (convex combinations of neighbouring plays, each validated and tubed \
     like any episode, DESIGN.md §2.3) formed from those plays alone."
        .into()
}

/// The plant's input unit, the unit of the disturbance bound `D` (DESIGN.md §4.2): newtons on
/// the rigid object (a force), m/s² on the point mass (an acceleration); empty otherwise.
pub fn input_unit(s: &Scenario) -> &'static str {
    match s.plant.plant().kind() {
        "rigid-object" => "N",
        "point-mass" => "m/s²",
        _ => "",
    }
}

/// What `D` bounds, in words.
pub(super) fn disturbance_kind(s: &Scenario) -> &'static str {
    match input_unit(s) {
        "N" => "a force on the body, in N",
        "m/s²" => "an acceleration, in m/s²",
        _ => "in the plant's input units",
    }
}

/// `d` with the plant's input unit.
pub(super) fn with_unit(d: f64, s: &Scenario) -> String {
    match input_unit(s) {
        "" => num(d, 4),
        u => format!("{}&nbsp;{u}", num(d, 4)),
    }
}

/// Caption of figure 5.
pub fn caption_disturbance(s: &Scenario) -> String {
    let unit = match input_unit(s) {
        "" => "the plant's input units".to_string(),
        u => format!("the plant's input units, {u}"),
    };
    format!(
        "Figure 5. The search for the largest disturbance bound D \
         (<code>playsafe certify --max-disturbance</code>), one point per certification run: \
         above, the best covered radius √τ&nbsp;r<sub>0</sub>, the radius of the largest disk \
         of Init offsets one sampled tube covers; below, the certified covered fraction of \
         Init; against D in {unit}. A filled dot is a run that covers Init fully, a ring one \
         that does not; the dashed green line is the certified D, the largest D with Init \
         fully covered."
    )
}
