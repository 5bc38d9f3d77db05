#!/usr/bin/env python3
"""Minimum-energy steering inputs for the shipped example datasets (no dependencies).

Each output axis of the playsafe linear cores is an independent chain
    rigid object / point mass:  p'' = bias - stiffness p + damping p' + w   (order 2)
    planar quadrotor:           eta'''' = omega                               (order 4)
This script computes the piecewise-constant (zero-order hold, step h) input of least energy
that reaches a target state at time T and passes a waypoint position at time T_w, exactly
for the sampled system, and writes it as a CSV for `playsafe simulate --input-kind core`.
The resulting recordings are labelled source `external`: the inputs come from this script,
not from a person and not from playsafe's planner.

usage: steer.py rigid|quadrotor OUT.csv
"""
import math
import sys


def expm(a, t, terms=40):
    """exp(a t) for a small square matrix (list of lists) by its Taylor series."""
    n = len(a)
    result = [[float(i == j) for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for k in range(1, terms):
        term = [[sum(term[i][l] * a[l][j] for l in range(n)) * t / k for j in range(n)] for i in range(n)]
        result = [[result[i][j] + term[i][j] for j in range(n)] for i in range(n)]
    return result


def matvec(m, v):
    return [sum(mi * vi for mi, vi in zip(row, v)) for row in m]


def solve(m, b):
    """Gaussian elimination with partial pivoting."""
    n = len(b)
    a = [row[:] + [b[i]] for i, row in enumerate(m)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(a[r][c]))
        a[c], a[p] = a[p], a[c]
        for r in range(n):
            if r != c:
                f = a[r][c] / a[c][c]
                a[r] = [x - f * y for x, y in zip(a[r], a[c])]
    return [a[i][n] / a[i][i] for i in range(n)]


def axis_inputs(a, c, x0, target, waypoints, h, steps):
    """Least-energy inputs w_0..w_{K-1} with x(K) = target and position(k) = p for (k, p) in waypoints."""
    n = len(a)
    aug = [row[:] + [1.0 if i == n - 1 else 0.0] + [c[i]] for i, row in enumerate(a)]
    aug += [[0.0] * (n + 2), [0.0] * (n + 2)]
    e = expm(aug, h)
    phi = [row[:n] for row in e[:n]]
    gb = [row[n] for row in e[:n]]
    gc = [row[n + 1] for row in e[:n]]
    def propagate(x, w_at):
        xs = [x]
        for k in range(steps):
            x = [p + gb[i] * w_at(k) + gc[i] for i, p in enumerate(matvec(phi, x))]
            xs.append(x)
        return xs
    free = propagate(x0, lambda k: 0.0)
    rows = []  # constrained quantities: (step, state component)
    base = []
    for i in range(n):
        rows.append((steps, i))
        base.append(target[i] - free[steps][i])
    for k_w, p in waypoints:
        rows.append((k_w, 0))
        base.append(p - free[k_w][0])
    g = [[0.0] * steps for _ in rows]
    for j in range(steps):
        # State response at time k > j to a unit input at step j: phi^(k-j-1) gb.
        cur = gb[:]
        resp = {j + 1: cur}
        for k in range(j + 2, steps + 1):
            cur = matvec(phi, cur)
            resp[k] = cur
        for r, (k, i) in enumerate(rows):
            g[r][j] = resp[k][i] if k in resp else 0.0
    gram = [[sum(g[r][j] * g[s][j] for j in range(steps)) for s in range(len(rows))] for r in range(len(rows))]
    lam = solve(gram, base)
    return [sum(g[r][j] * lam[r] for r in range(len(rows))) for j in range(steps)]


def main():
    kind, out = sys.argv[1], sys.argv[2]
    h = 0.02
    if kind == "rigid":
        a = [[0.0, 1.0], [-1.0, 0.1]]
        c = [0.0, 1.0]
        T = 9.0
        starts = [[0.0, 0.0], [0.0, 1.0]]           # (X, Xdot), (Y, Ydot) at Init's centre
        targets = [[2.0, 0.0], [0.0, 0.0]]
        # (t, X) and (t, Y): pass below the unsafe disk at (1, 1).
        waypoints = [[(1.5, 0.4), (3.0, 1.0), (4.5, 1.6), (6.0, 1.9)], [(1.5, 0.5), (3.0, 0.35), (4.5, 0.25), (6.0, 0.1)]]
    elif kind == "quadrotor":
        a = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0] * 4]
        c = [0.0] * 4
        T = 8.0
        starts = [[0.0] * 4, [0.0] * 4]
        targets = [[5.0, 0.0, 0.0, 0.0], [2.0, 0.0, 0.0, 0.0]]
        waypoints = [[(4.0, 2.5)], [(4.0, 0.45)]]     # below the unsafe disk at (2.5, 1.5)
    else:
        sys.exit(__doc__)
    steps = round(T / h)
    w = [
        axis_inputs(a, c, starts[i], targets[i], [(round(t / h), p) for t, p in waypoints[i]], h, steps)
        for i in range(2)
    ]
    peak = max(math.hypot(w[0][k], w[1][k]) for k in range(steps))
    with open(out, "w") as f:
        f.write(f"# {kind}: least-energy ZOH inputs (h = {h} s, T = {T} s), peak |w| = {peak:.4f}\n")
        f.write("# written by datasets/tools/steer.py\n")
        f.write("w1,w2\n")
        for k in range(steps):
            f.write(f"{w[0][k]!r},{w[1][k]!r}\n")
    print(f"{out}: {steps} steps, peak |w| = {peak:.4f}")


if __name__ == "__main__":
    main()
