"""The tube SDP of DESIGN.md §2.1 in CVXPY + Clarabel, on the exact normalised data that
playsafe-lmi hands to Clarabel (written by `crates/certify/examples/sdp_baseline.rs`).

    python cvxpy_baseline.py PROBLEMS.json RESULTS.json [REPEATS]

Run it through `benches/cvxpy_baseline.sh`. For every problem it formulates

    maximize τ  s.t.  −(A Q + Q Aᵀ + B Y + Yᵀ Bᵀ + 2α Q) − δ I ⪰ 0
                      b_y² I − C Q Cᵀ ⪰ 0
                      [b_u² I, Y; Yᵀ, Q] ⪰ 0
                      Q − τ Π Πᵀ − ε I ⪰ 0,  τ ≥ 0

as a researcher would (a symmetric matrix variable, `>>` constraints, `cp.bmat`), solves it
with `solver=cp.CLARABEL` and measures, after warm-up,
  (a) building the `cp.Problem` and `prob.solve(...)`: one α evaluation from scratch;
  (b) `prob.solve(...)` alone on a prebuilt problem (CVXPY caches its compilation);
  (c) `prob.solver_stats.solve_time`, Clarabel's own time inside Python.
It checks |τ_cvxpy − τ_rust| / τ_rust ≤ 1e-6 and exits non-zero otherwise.
"""

import json
import os
import platform
import statistics
import sys
import time

import clarabel
import cvxpy as cp
import numpy as np
import scipy
import threadpoolctl

WARMUP = 10
REL_TOL = 1e-6
# Clarabel's settings through CVXPY: its defaults (tol_gap_abs = tol_gap_rel = tol_feas = 1e-8),
# the same as playsafe-lmi uses; they reach the 1e-6 agreement without tightening.
CLARABEL_OPTIONS = {}


def build(d):
    """The CVXPY problem of one normalised SDP; returns (problem, τ variable)."""
    a, b, c, pi = d["A"], d["B"], d["C"], d["Pi"]
    n, m, ny = a.shape[0], b.shape[1], c.shape[0]
    q = cp.Variable((n, n), symmetric=True)
    y = cp.Variable((m, n))
    tau = cp.Variable()
    constraints = [
        -(a @ q + q @ a.T + b @ y + y.T @ b.T + 2 * d["alpha"] * q) - d["delta"] * np.eye(n) >> 0,
        d["budget_y"] ** 2 * np.eye(ny) - c @ q @ c.T >> 0,
        cp.bmat([[d["budget_u"] ** 2 * np.eye(m), y], [y.T, q]]) >> 0,
        q - tau * (pi @ pi.T) - d["epsilon"] * np.eye(n) >> 0,
        tau >= 0,
    ]
    return cp.Problem(cp.Maximize(tau), constraints), tau


def solve(prob, tau):
    prob.solve(solver=cp.CLARABEL, **CLARABEL_OPTIONS)
    if prob.status != cp.OPTIMAL:
        raise SystemExit(f"CVXPY/Clarabel status {prob.status!r} (only 'optimal' is accepted)")
    return float(tau.value)


def stats(seconds):
    return {"median_s": statistics.median(seconds), "min_s": min(seconds), "runs": len(seconds)}


def bench(pr, repeats):
    d = {k: np.array(pr[k], dtype=float) for k in ("a", "b", "c", "pi")}
    d = {"A": d["a"], "B": d["b"], "C": d["c"], "Pi": d["pi"]}
    d.update({k: pr[k] for k in ("alpha", "delta", "epsilon", "budget_y", "budget_u")})

    for _ in range(WARMUP):
        prob, tau = build(d)
        solve(prob, tau)
    # (a) build + solve, and (c) Clarabel's own time along the way.
    build_solve, taus = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        prob, tau = build(d)
        taus.append(solve(prob, tau))
        build_solve.append(time.perf_counter() - t0)
    # (b) solve alone on one prebuilt (and once solved, so compiled) problem.
    prob, tau = build(d)
    solve(prob, tau)
    for _ in range(WARMUP):
        solve(prob, tau)
    solve_only, clarabel_time = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        taus.append(solve(prob, tau))
        solve_only.append(time.perf_counter() - t0)
        clarabel_time.append(prob.solver_stats.solve_time)
    # The conic problem CVXPY hands to Clarabel (outside the timings).
    data, _, _ = prob.get_problem_data(cp.CLARABEL)
    rust_tau = pr["tau"]
    rel = max(abs(t - rust_tau) / abs(rust_tau) for t in taus)
    return {
        "name": pr["name"],
        "reduced": pr["reduced"],
        "n": pr["n"],
        "psd_blocks": pr["psd_blocks"],
        "clarabel_shape_rust": [pr["clarabel_rows"], pr["clarabel_cols"]],
        "clarabel_shape_cvxpy": list(data["A"].shape),
        "tau_rust": rust_tau,
        "tau_cvxpy": taus[0],
        "rel_diff": rel,
        "iterations_rust": pr["iterations"],
        "iterations_cvxpy": prob.solver_stats.num_iters,
        "rust": pr["timings"],
        "cvxpy": {
            "build_solve": stats(build_solve),
            "solve": stats(solve_only),
            "clarabel_solve_time": stats(clarabel_time),
        },
    }


def ms(x):
    return f"{1e3 * x:.3f}"


def shape(rc):
    return f"{rc[0]}×{rc[1]}"


def table(results):
    head = (
        "| problem | size (n; PSD blocks) | Rust `solve_sdp` ms | Rust `solve_tube_with` ms "
        "| CVXPY build+solve ms | CVXPY `solve` ms | Clarabel-in-Python ms | Clarabel-in-Rust ms "
        "| build+solve / Rust | `solve` / Rust | Clarabel py / rs | Clarabel `A` rs / py "
        "| iterations rs / py "
        "| rel. Δτ̃ |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in results:
        rs = r["rust"]["solve_sdp"]["median_s"]
        rt = r["rust"]["solve_tube_with"]["median_s"]
        rc = r["rust"]["clarabel_solve_time"]["median_s"]
        cb = r["cvxpy"]["build_solve"]["median_s"]
        cs = r["cvxpy"]["solve"]["median_s"]
        cc = r["cvxpy"]["clarabel_solve_time"]["median_s"]
        blocks = ", ".join(str(b) for b in r["psd_blocks"])
        lines.append(
            f"| {r['name']} | {r['n']}; {blocks} | {ms(rs)} | {ms(rt)} | {ms(cb)} | {ms(cs)} "
            f"| {ms(cc)} | {ms(rc)} | {cb / rs:.1f}× | {cs / rs:.1f}× | {cc / rc:.1f}× "
            f"| {shape(r['clarabel_shape_rust'])} / {shape(r['clarabel_shape_cvxpy'])} "
            f"| {r['iterations_rust']} / {r['iterations_cvxpy']} | {r['rel_diff']:.1e} |"
        )
    return "\n".join(lines)


def end_to_end(results):
    """Per scenario: what each side does by default for one α. A researcher solves the full
    core in CVXPY; playsafe solves the reduced one-axis SDP (same optimum) and verifies a tube."""
    lines = [
        "| scenario | CVXPY build+solve, full core, ms | playsafe `solve_tube_with` "
        "(default: reduced + verified) ms | ratio | rel. Δτ̃ (full CVXPY vs playsafe's SDP) |",
        "|---|---|---|---|---|",
    ]
    scenarios = sorted({r["name"].rsplit(" ", 1)[0] for r in results})
    for s in scenarios:
        full = next((r for r in results if r["name"] == s + " full"), None)
        default = next((r for r in results if r["name"] == s + " reduced"), full)
        if full is None:
            continue
        cb = full["cvxpy"]["build_solve"]["median_s"]
        rt = default["rust"]["solve_tube_with"]["median_s"]
        rel = abs(full["tau_cvxpy"] - default["tau_rust"]) / abs(default["tau_rust"])
        lines.append(f"| {s} | {ms(cb)} | {ms(rt)} | {cb / rt:.1f}× | {rel:.1e} |")
    return "\n".join(lines)


def main():
    if len(sys.argv) not in (3, 4):
        raise SystemExit(__doc__)
    problems_path, results_path = sys.argv[1], sys.argv[2]
    repeats = int(sys.argv[3]) if len(sys.argv) == 4 else 200
    with open(problems_path) as f:
        problems = json.load(f)
    loadavg_before = os.getloadavg()
    results = []
    for pr in problems["problems"]:
        r = bench(pr, repeats)
        print(f"{r['name']}: rel. Δτ̃ = {r['rel_diff']:.1e}", file=sys.stderr)
        results.append(r)
    env = {k: os.environ.get(k) for k in (
        "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
        "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}
    doc = {
        "versions": {
            "python": platform.python_version(),
            "cvxpy": cp.__version__,
            "clarabel_python": clarabel.__version__,
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "clarabel_crate": problems.get("clarabel_crate"),
        },
        "nproc": problems.get("nproc"),
        # Other processes' load distorts timings: recorded for both sides, not corrected for.
        "loadavg": {
            "rust_before": problems.get("loadavg_before"),
            "rust_after": problems.get("loadavg_after"),
            "python_before": loadavg_before,
            "python_after": os.getloadavg(),
        },
        "repeats": repeats,
        "warmup": WARMUP,
        "clarabel_options": CLARABEL_OPTIONS,
        "environment": env,
        # Every BLAS loaded in this process (numpy's, and scipy's, which clarabel-python calls).
        "blas": threadpoolctl.threadpool_info(),
        "results": results,
    }
    with open(results_path, "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    print(table(results))
    print()
    print(end_to_end(results))
    print()
    blas = ", ".join(
        f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')} "
        f"({i.get('num_threads')} thread{'s' if i.get('num_threads') != 1 else ''}, "
        f"{os.path.basename(i.get('filepath', ''))})"
        for i in doc["blas"])
    print(f"Python BLAS: {blas}")
    la = doc["loadavg"]
    print(f"load average: Rust run {la['rust_before']} → {la['rust_after']}; "
          f"Python run {la['python_before']} → {la['python_after']}")
    print(f"wrote {results_path}")
    bad = [r["name"] for r in results if not r["rel_diff"] <= REL_TOL]
    if bad:
        raise SystemExit(f"optimum differs by more than {REL_TOL:g} relative: {bad}")


if __name__ == "__main__":
    main()
