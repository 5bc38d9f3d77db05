//! The C99 text of an exported sampled-data controller (DESIGN.md §4.2): tables, `ps_select`,
//! `ps_step`, and the header that documents the certified loop.
//!
//! The arithmetic is written in the order of the Rust reference
//! (`playsafe_certify::controller::sampled_input`, nalgebra's column-by-column matrix–vector
//! product: `acc = K_i0 e_0`, then `acc = K_ij e_j + acc`; then `ω_i = ω*_i + acc`), so that a
//! compiler that neither reorders nor contracts floating-point operations (no `-ffast-math`,
//! `-ffp-contract=off` — the default under `-std=c99`) computes the same doubles.

use std::fmt::Write;

use playsafe_certify::Certificate;
use playsafe_plants::{InitDomain, Scenario};

use crate::{CLibrary, ExportError, HEADER_NAME};

/// The plant kinds with sampled-data certificates, each with its `CoreTransform::plant_input`
/// written in C (`crates/plants/src/kinds/*.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// `u = ω` (`point_mass.rs`).
    PointMass,
    /// `F = R(θ̂) ω`, `R(θ) = [−sin θ, cos θ; cos θ, sin θ]`, `θ = x[4]` (`rigid_object.rs`,
    /// `model.rs::thrust_map`).
    RigidObject,
}

/// A double as a C literal that reads back to the same bits: Rust's shortest round-trip form
/// (always with a `.` or an exponent, so it is a `double` constant).
fn num(v: f64) -> String {
    format!("{v:?}")
}

fn finite(what: &str, vs: &[f64]) -> Result<(), ExportError> {
    match vs.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(ExportError::Malformed(format!("{what} holds {v}"))),
        None => Ok(()),
    }
}

fn u32_of(what: &str, v: usize) -> Result<u32, ExportError> {
    u32::try_from(v).map_err(|_| ExportError::Malformed(format!("{what} = {v} exceeds 2^32 − 1")))
}

/// `values` in nested braces of `shape` (`[2, 4]`: `{ { a, b, c, d }, { e, f, g, h } }`).
fn nest(values: &[f64], shape: &[usize]) -> String {
    match shape {
        [] | [_] => {
            let v: Vec<String> = values.iter().map(|v| num(*v)).collect();
            format!("{{ {} }}", v.join(", "))
        }
        [_, rest @ ..] => {
            let inner: usize = rest.iter().product();
            let v: Vec<String> = values.chunks(inner.max(1)).map(|c| nest(c, rest)).collect();
            format!("{{ {} }}", v.join(", "))
        }
    }
}

/// Rows of an array of element shape `shape`, one element a line, each with a comment.
fn rows(out: &mut String, values: &[f64], shape: &[usize], comment: impl Fn(usize) -> String) {
    let per: usize = shape.iter().product();
    for (i, chunk) in values.chunks(per.max(1)).enumerate() {
        let _ = writeln!(out, "    {}, {}", nest(chunk, shape), comment(i));
    }
}

fn ints(values: &[u32]) -> String {
    let v: Vec<String> = values.iter().map(|v| format!("{v}u")).collect();
    v.join(", ")
}

/// The library of `cert` (already checked by the sampled loop's preconditions) for
/// `scenario`.
pub(crate) fn generate(
    cert: &Certificate,
    scenario: &Scenario,
    kind: Kind,
    sha256: &str,
    version: &str,
) -> Result<CLibrary, ExportError> {
    let sampled = cert.sampled.as_ref().ok_or(ExportError::ContinuousTime)?;
    let init = &scenario.init;
    let nx = init.base_state.len();
    let (nq, nu) = (4usize, 2usize);
    let expect_nx = match kind {
        Kind::PointMass => 4,
        Kind::RigidObject => 6,
    };
    if nx != expect_nx {
        return Err(ExportError::Malformed(format!(
            "the plant state has {nx} coordinates, expected {expect_nx}"
        )));
    }
    if init.dim() != 2 {
        return Err(ExportError::Malformed(format!(
            "Init varies {} coordinates; the export serves a 2-D Init by its ellipses",
            init.dim()
        )));
    }
    if cert.trajectories.is_empty() {
        return Err(ExportError::Malformed("no trajectory".into()));
    }
    let ntraj = cert.trajectories.len();
    // Tables.
    let (mut q, mut omega, mut gain, mut center, mut m) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut q_start, mut omega_start, mut goal) = (vec![], vec![], vec![]);
    for (i, t) in cert.trajectories.iter().enumerate() {
        let kg = t.goal_step;
        if kg == 0 || kg > t.omega.len() || t.q.len() < kg + 1 {
            return Err(ExportError::Malformed(format!(
                "trajectory {i}: goal step {kg} with {} samples",
                t.q.len()
            )));
        }
        let bad = |what: &str| ExportError::Malformed(format!("trajectory {i}: {what}"));
        if t.q[..=kg].iter().any(|r| r.len() != nq) || t.omega[..kg].iter().any(|r| r.len() != nu) {
            return Err(bad("nominal samples of the wrong size"));
        }
        if t.k.len() != nu || t.k.iter().any(|r| r.len() != nq) {
            return Err(bad("K must be 2 × 4"));
        }
        let e = &t.ellipse;
        if e.center.len() != 2 || e.m.len() != 2 || e.m.iter().any(|r| r.len() != 2) {
            return Err(bad("the ellipse must be 2-D"));
        }
        q_start.push(u32_of("q* rows", q.len() / nq)?);
        omega_start.push(u32_of("ω* rows", omega.len() / nu)?);
        goal.push(u32_of("k_g", kg)?);
        q.extend(t.q[..=kg].iter().flatten());
        omega.extend(t.omega[..kg].iter().flatten());
        gain.extend(t.k.iter().flatten());
        center.extend(&e.center);
        m.extend(e.m.iter().flatten());
    }
    finite("q*", &q)?;
    finite("ω*", &omega)?;
    finite("K", &gain)?;
    finite("an ellipse centre", &center)?;
    finite("an ellipse matrix", &m)?;
    finite("Init's base state", init.base_state.as_slice())?;
    let fixed: Vec<u32> = (0..nx)
        .filter(|i| !init.vary.contains(i))
        .map(|i| i as u32)
        .collect();
    let vary: Vec<u32> = init.vary.iter().map(|&i| i as u32).collect();
    let (domain_tables, domain_doubles, domain_check, domain_doc) = match &init.domain {
        InitDomain::Box { lower, upper } => {
            finite("Init's box", lower)?;
            finite("Init's box", upper)?;
            (
                format!(
                    "static const double ps_init_lower[PS_NVARY] = {{ {}, {} }};\n\
                     static const double ps_init_upper[PS_NVARY] = {{ {}, {} }};\n",
                    num(lower[0]),
                    num(lower[1]),
                    num(upper[0]),
                    num(upper[1])
                ),
                4,
                "    for (j = 0; j < PS_NVARY; ++j) {\n\
                 \x20       if (!(ps_init_lower[j] <= d[j] && d[j] <= ps_init_upper[j])) {\n\
                 \x20           return PS_NOT_IN_INIT;\n\
                 \x20       }\n\
                 \x20   }\n"
                    .to_string(),
                format!(
                    "the box [{}, {}] x [{}, {}]",
                    num(lower[0]),
                    num(upper[0]),
                    num(lower[1]),
                    num(upper[1])
                ),
            )
        }
        InitDomain::Disk { center, radius } => {
            finite("Init's disk", center)?;
            finite("Init's disk", &[*radius])?;
            (
                format!(
                    "static const double ps_init_center[PS_NVARY] = {{ {}, {} }};\n\
                     static const double ps_init_radius = {};\n",
                    num(center[0]),
                    num(center[1]),
                    num(*radius)
                ),
                3,
                "    {\n\
                 \x20       double s = 0.0;\n\
                 \x20       for (j = 0; j < PS_NVARY; ++j) {\n\
                 \x20           s += (d[j] - ps_init_center[j]) * (d[j] - ps_init_center[j]);\n\
                 \x20       }\n\
                 \x20       if (!(sqrt(s) <= ps_init_radius)) {\n\
                 \x20           return PS_NOT_IN_INIT;\n\
                 \x20       }\n\
                 \x20   }\n"
                    .to_string(),
                format!(
                    "the disk of centre ({}, {}) and radius {}",
                    num(center[0]),
                    num(center[1]),
                    num(*radius)
                ),
            )
        }
    };
    let doubles = q.len() + omega.len() + gain.len() + center.len() + m.len() + nx + domain_doubles;
    let uints = q_start.len() + omega_start.len() + goal.len() + vary.len() + fixed.len();
    let table_bytes = 8 * doubles + 4 * uints;

    let names = scenario.plant.plant().state_names();
    let vary_names: Vec<String> = init
        .vary
        .iter()
        .map(|&i| format!("x[{i}] ({})", names.get(i).copied().unwrap_or("?")))
        .collect();
    let base: Vec<String> = init.base_state.iter().map(|v| num(*v)).collect();
    let (plant_doc, input_doc, input_code) = match kind {
        Kind::PointMass => (
            "x = (px, vx, py, vy), u = omega",
            "u = omega",
            "    u[0] = w[0];\n    u[1] = w[1];\n".to_string(),
        ),
        Kind::RigidObject => (
            "x = (px, vx, py, vy, theta, theta'), F = R(theta^) omega with\n \
             *   R(theta) = [-sin theta, cos theta; cos theta, sin theta], theta^ = x_measured[4]",
            "F = R(theta^) omega, theta^ = x_measured[4]",
            "    s = sin(x_measured[4]);\n    c = cos(x_measured[4]);\n    \
             u[0] = -s * w[0] + c * w[1];\n    u[1] = c * w[0] + s * w[1];\n"
                .to_string(),
        ),
    };
    let plant_kind = scenario.plant.plant().kind();
    let input_bound = match &scenario.input {
        playsafe_plants::InputBound::Norm { max } => format!("||u||_2 <= {}", num(*max)),
        playsafe_plants::InputBound::Box { lower, upper } => format!(
            "componentwise {:?} <= u <= {:?}",
            lower.iter().map(|v| num(*v)).collect::<Vec<_>>(),
            upper.iter().map(|v| num(*v)).collect::<Vec<_>>()
        ),
    };
    let kg_min = cert
        .trajectories
        .iter()
        .map(|t| t.goal_step)
        .min()
        .unwrap_or(0);
    let kg_max = cert
        .trajectories
        .iter()
        .map(|t| t.goal_step)
        .max()
        .unwrap_or(0);

    // The header.
    let mut h = String::new();
    let _ = write!(
        h,
        r#"/* {HEADER_NAME} -- the certified sampled-data controller of scenario "{name}".
 *
 * Generated by playsafe {version} (`playsafe export --lang c`); do not edit.
 * Certificate SHA-256 (of the certificate file's bytes): {sha256}
 * Plant: {plant_kind} ({plant_doc}).
 *
 * THE CERTIFIED LOOP (DESIGN.md section 4.2). The certificate proves, for every initial state
 * in Init, that the nonlinear plant reaches Goal by the goal step k_g, never enters an Unsafe
 * set and keeps the input bound {input_bound}, when it is run as follows:
 *   - period h = {h} s: at each sample t_k = k h, k = 0 .. k_g - 1, the state is measured as
 *     x_measured with an error ||q^ - q||_2 <= E = {e} on the core state q = x[0..3]
 *     {angle_e};
 *   - the plant input u_k = ps_step(traj, k, x_measured) is applied with a zero-order hold
 *     on [t_k, t_(k+1)) (hold: {hold});
 *   - the plant may feel u_k + delta(t) with ||delta(t)||_2 <= D = {d} (plant-input units);
 *   - the sampled tube was checked on a grid of J = {grid} points per period.
 * Outside these assumptions (a longer or jittery period, larger errors or disturbances, a
 * different hold) the certificate promises nothing. It promises nothing after t_(k_g) either:
 * ps_step refuses k >= k_g (PS_BAD_K); k_g is {kg_min} .. {kg_max} samples here
 * (ps_goal_step).
 *
 * INIT. x0 = base state ({base}) with {vary} varied over
 * {domain_doc}; the other coordinates must equal the base state exactly.
 *
 * THE LAW. ps_select(x0) picks the serving trajectory: the first of the {ntraj} whose stated
 * ellipse {{d : (d - c)^T M (d - c) <= 1}} contains x0's Init offset d (the rule of
 * playsafe's Controller::from_certificate). ps_step(traj, k, x_measured) computes
 *   q^ = x_measured[0..3],  omega = omega*_k + K (q^ - q*_k)  (relative to the recorded
 *   sample q*_k),  and the plant input {input_doc}.
 *
 * USAGE. At t = 0 measure x0 and call ps_select once; on PS_OK keep `traj` and, at every
 * sample k = 0, 1, ... (every h seconds, from a timer, not a free-running loop), measure the
 * state, call ps_step(traj, k, x, u) and apply u until the next sample. Stop (or hand over
 * to another controller) at k = ps_goal_step(traj): the goal is reached. Any other return
 * code means the certificate does not cover the situation: do not apply u (it is left
 * untouched). The code uses no heap and no global mutable state (reentrant, thread-safe),
 * only <math.h> (sqrt, sin, cos, isfinite), <stddef.h> and <stdint.h>. Compile as C99 without
 * -ffast-math (and without floating-point contraction, the default of -std=c99) to compute
 * bit for bit what playsafe computes.
 */
#ifndef PLAYSAFE_CONTROLLER_H
#define PLAYSAFE_CONTROLLER_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {{
#endif

/* Identification. */
#define PS_PLAYSAFE_VERSION "{version}"
#define PS_CERT_SHA256 "{sha256}"
#define PS_SCENARIO "{name}"
#define PS_PLANT "{plant_kind}"

/* Dimensions: plant state, plant input, Init offset, trajectories. */
#define PS_NX {nx}
#define PS_NU {nu}
#define PS_NVARY 2
#define PS_NTRAJ {ntraj}

/* The certified loop: period h (s), disturbance bound D, state-error bound E, grid J. */
#define PS_PERIOD {h}
#define PS_DISTURBANCE {d}
#define PS_STATE_ERROR {e}
#define PS_GRID {grid}

/* Return codes. u_out and *traj are written only on PS_OK. */
#define PS_OK 0          /* success */
#define PS_NOT_SERVED 1  /* ps_select: x0 is in Init but no trajectory's ellipse contains it */
#define PS_NAN 2         /* an input entry is NaN or infinite, or the result would be */
#define PS_NOT_IN_INIT 3 /* ps_select: x0 is not an Init state (fixed coordinate or domain) */
#define PS_BAD_TRAJ 4    /* ps_step: traj >= PS_NTRAJ */
#define PS_BAD_K 5       /* ps_step: k >= ps_goal_step(traj): the certified run is over */
#define PS_NULL 6        /* a pointer argument is NULL */

/* Selects the trajectory serving the initial state x0 (all PS_NX coordinates). Returns PS_OK
 * and writes *traj, or PS_NULL, PS_NAN (checked first), PS_NOT_IN_INIT, PS_NOT_SERVED. */
int ps_select(const double x0[PS_NX], size_t *traj);

/* The plant input of sample k of trajectory traj from the measured state x_measured, to be
 * held for one period. Returns PS_OK and writes u_out, or PS_NULL, PS_BAD_TRAJ, PS_BAD_K,
 * PS_NAN (any non-finite entry of x_measured, or a non-finite result); checked in that
 * order. */
int ps_step(size_t traj, size_t k, const double x_measured[PS_NX], double u_out[PS_NU]);

/* The goal step k_g of trajectory traj (the number of samples ps_step serves), 0 if
 * traj >= PS_NTRAJ. */
size_t ps_goal_step(size_t traj);

#ifdef __cplusplus
}}
#endif

#endif /* PLAYSAFE_CONTROLLER_H */
"#,
        name = scenario.name,
        h = num(sampled.period),
        e = num(sampled.state_error),
        d = num(sampled.disturbance),
        grid = sampled.grid,
        hold = sampled.hold,
        angle_e = if kind == Kind::RigidObject {
            "(and |theta^ - theta| <= E on the angle)"
        } else {
            "(the other coordinates are not used)"
        },
        base = base.join(", "),
        vary = vary_names.join(" and "),
    );

    // The source.
    let mut s = String::new();
    let _ = write!(
        s,
        "/* playsafe_controller.c -- generated by playsafe {version} from the certificate with\n \
         * SHA-256 {sha256} (scenario \"{name}\"); do not edit.\n \
         * See playsafe_controller.h for the certified loop and the API.\n \
         * Tables: {table_bytes} bytes ({doubles} doubles, {uints} uint32_t). */\n\
         #include \"{HEADER_NAME}\"\n\n#include <math.h>\n#include <stdint.h>\n\n\
         #define PS_NQ {nq}\n\n",
        name = scenario.name,
    );
    let _ = writeln!(
        s,
        "/* Init: the base state, the varied and the fixed coordinates, the domain. */"
    );
    let _ = writeln!(
        s,
        "static const double ps_base_state[PS_NX] = {{ {} }};",
        base.join(", ")
    );
    let _ = writeln!(
        s,
        "static const uint32_t ps_vary[PS_NVARY] = {{ {} }};",
        ints(&vary)
    );
    let _ = writeln!(
        s,
        "#define PS_NFIXED {}\nstatic const uint32_t ps_fixed[PS_NFIXED] = {{ {} }};",
        fixed.len(),
        ints(&fixed)
    );
    s.push_str(&domain_tables);
    let _ = writeln!(
        s,
        "\n/* Per trajectory: k_g, where its q*_0 and omega*_0 rows start, K, the ellipse. */"
    );
    let _ = writeln!(
        s,
        "static const uint32_t ps_goal_steps[PS_NTRAJ] = {{ {} }};",
        ints(&goal)
    );
    let _ = writeln!(
        s,
        "static const uint32_t ps_q_start[PS_NTRAJ] = {{ {} }};",
        ints(&q_start)
    );
    let _ = writeln!(
        s,
        "static const uint32_t ps_omega_start[PS_NTRAJ] = {{ {} }};",
        ints(&omega_start)
    );
    s.push_str("static const double ps_gain[PS_NTRAJ][PS_NU][PS_NQ] = {\n");
    rows(&mut s, &gain, &[nu, nq], |i| {
        format!("/* K of trajectory {i} */")
    });
    s.push_str("};\nstatic const double ps_ellipse_center[PS_NTRAJ][PS_NVARY] = {\n");
    rows(&mut s, &center, &[2], |i| format!("/* {i} */"));
    s.push_str("};\nstatic const double ps_ellipse_m[PS_NTRAJ][PS_NVARY][PS_NVARY] = {\n");
    rows(&mut s, &m, &[2, 2], |i| format!("/* {i} */"));
    let _ = writeln!(
        s,
        "}};\n\n/* q*_0 .. q*_(k_g) of every trajectory, one sample a row ({} rows). */\n\
         static const double ps_q[{}][PS_NQ] = {{",
        q.len() / nq,
        q.len() / nq
    );
    let q_row = |i: usize| -> String {
        let t = q_start
            .iter()
            .rposition(|&st| st as usize <= i)
            .unwrap_or(0);
        format!("/* {t}:{} */", i - q_start[t] as usize)
    };
    rows(&mut s, &q, &[nq], q_row);
    let _ = writeln!(
        s,
        "}};\n\n/* omega*_0 .. omega*_(k_g - 1) of every trajectory ({} rows). */\n\
         static const double ps_omega[{}][PS_NU] = {{",
        omega.len() / nu,
        omega.len() / nu
    );
    let w_row = |i: usize| -> String {
        let t = omega_start
            .iter()
            .rposition(|&st| st as usize <= i)
            .unwrap_or(0);
        format!("/* {t}:{} */", i - omega_start[t] as usize)
    };
    rows(&mut s, &omega, &[nu], w_row);
    s.push_str("};\n\n");
    let _ = write!(
        s,
        r#"size_t ps_goal_step(size_t traj)
{{
    return traj < PS_NTRAJ ? (size_t)ps_goal_steps[traj] : 0;
}}

int ps_select(const double x0[PS_NX], size_t *traj)
{{
    double d[PS_NVARY];
    size_t i, j, t;
    if (x0 == NULL || traj == NULL) {{
        return PS_NULL;
    }}
    for (i = 0; i < PS_NX; ++i) {{
        if (!isfinite(x0[i])) {{
            return PS_NAN;
        }}
    }}
    for (i = 0; i < PS_NFIXED; ++i) {{
        if (x0[ps_fixed[i]] != ps_base_state[ps_fixed[i]]) {{
            return PS_NOT_IN_INIT;
        }}
    }}
    for (j = 0; j < PS_NVARY; ++j) {{
        d[j] = x0[ps_vary[j]];
    }}
{domain_check}    for (t = 0; t < PS_NTRAJ; ++t) {{
        double v[PS_NVARY], value = 0.0;
        for (i = 0; i < PS_NVARY; ++i) {{
            v[i] = d[i] - ps_ellipse_center[t][i];
        }}
        for (i = 0; i < PS_NVARY; ++i) {{
            double acc = 0.0;
            for (j = 0; j < PS_NVARY; ++j) {{
                acc += v[i] * ps_ellipse_m[t][i][j] * v[j];
            }}
            value += acc;
        }}
        if (value <= 1.0) {{
            *traj = t;
            return PS_OK;
        }}
    }}
    return PS_NOT_SERVED;
}}

int ps_step(size_t traj, size_t k, const double x_measured[PS_NX], double u_out[PS_NU])
{{
    const double *qs, *ws;
    double e[PS_NQ], w[PS_NU], u[PS_NU];
    size_t i, j;
{decl}    if (x_measured == NULL || u_out == NULL) {{
        return PS_NULL;
    }}
    if (traj >= PS_NTRAJ) {{
        return PS_BAD_TRAJ;
    }}
    if (k >= (size_t)ps_goal_steps[traj]) {{
        return PS_BAD_K;
    }}
    for (i = 0; i < PS_NX; ++i) {{
        if (!isfinite(x_measured[i])) {{
            return PS_NAN;
        }}
    }}
    qs = ps_q[ps_q_start[traj] + k];
    ws = ps_omega[ps_omega_start[traj] + k];
    /* omega = omega*_k + K (q^ - q*_k), q^ = x_measured[0..3]. */
    for (j = 0; j < PS_NQ; ++j) {{
        e[j] = x_measured[j] - qs[j];
    }}
    for (i = 0; i < PS_NU; ++i) {{
        double acc = ps_gain[traj][i][0] * e[0];
        for (j = 1; j < PS_NQ; ++j) {{
            acc = ps_gain[traj][i][j] * e[j] + acc;
        }}
        w[i] = ws[i] + acc;
    }}
    /* The plant input. */
{input_code}    for (i = 0; i < PS_NU; ++i) {{
        if (!isfinite(u[i])) {{
            return PS_NAN;
        }}
    }}
    for (i = 0; i < PS_NU; ++i) {{
        u_out[i] = u[i];
    }}
    return PS_OK;
}}
"#,
        decl = if kind == Kind::RigidObject {
            "    double s, c;\n"
        } else {
            ""
        },
    );
    Ok(CLibrary {
        header: h,
        source: s,
        table_bytes,
    })
}
