#!/usr/bin/env python3
"""Prints `[[unsafe]]` tables of shape "halfplanes" for convex polygons given by their vertices.

A polygon (vertices counter-clockwise) becomes {y : n_i . y <= c_i}, one unit outward normal n_i
per edge and c_i = n_i . v_i, rounded to 6 decimals *outwards* (c_i rounded up), so the
half-plane set printed contains the polygon drawn. Used to write the car scenarios' worlds
(datasets/car-sbend, datasets/car-wide); run it with a scenario's polygon list, e.g.

    python3 datasets/tools/polygons.py sbend
"""
import math
import sys


def halfplanes(vertices):
    n = len(vertices)
    area = sum(vertices[i][0] * vertices[(i + 1) % n][1] - vertices[(i + 1) % n][0] * vertices[i][1]
               for i in range(n))
    if area <= 0:
        raise SystemExit(f"polygon {vertices} is not counter-clockwise")
    normals, offsets = [], []
    for i in range(n):
        (x0, y0), (x1, y1) = vertices[i], vertices[(i + 1) % n]
        ex, ey = x1 - x0, y1 - y0
        length = math.hypot(ex, ey)
        nx, ny = round(ey / length, 6), round(-ex / length, 6)
        c = max(nx * x + ny * y for (x, y) in vertices)
        normals.append([nx, ny])
        offsets.append(math.ceil(c * 1e6) / 1e6)
    return normals, offsets


def table(name, vertices):
    normals, offsets = halfplanes(vertices)
    fmt = lambda v: "[" + ", ".join(f"{x + 0.0:g}" for x in v) + "]"
    return "\n".join([
        f"# {name}: {', '.join(f'({x:g}, {y:g})' for x, y in vertices)}",
        "[[unsafe]]",
        'shape = "halfplanes"',
        "normals = [" + ", ".join(fmt(nn) for nn in normals) + "]",
        "offsets = " + fmt(offsets),
    ])


def box(x0, y0, x1, y1):
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


WORLDS = {
    # The S-bend: along y = 0, up a 45° channel 1.0 m wide, along y = 3.5 to Goal at (8, 3.5).
    "sbend": [
        ("floor", box(-1.5, -1.5, 9.5, -0.9)),
        ("ceiling", box(-1.5, 4.4, 9.5, 5.0)),
        ("left wall", box(-1.5, -0.9, -0.9, 4.4)),
        ("right wall", box(9.0, -0.9, 9.5, 4.4)),
        ("upper block (its right edge x - y = 1.6)", [(-0.9, 0.9), (2.5, 0.9), (6.0, 4.4), (-0.9, 4.4)]),
        ("lower block (its left edge x - y = 3.014)", [(2.114, -0.9), (9.0, -0.9), (9.0, 2.6), (5.614, 2.6)]),
        ("floor bump", [(0.6, -0.9), (1.6, -0.9), (1.1, -0.5)]),
        ("ceiling tooth", [(6.2, 4.4), (6.6, 3.95), (7.0, 4.4)]),
        ("kerb", [(6.9, 2.6), (7.7, 2.6), (7.5, 2.85), (7.1, 2.85)]),
    ],
    # A wide Init behind a gate: two posts and a few rocks between Init and Goal.
    "wide": [
        ("floor", box(-2.0, -2.2, 8.0, -1.6)),
        ("ceiling", box(-2.0, 2.2, 8.0, 2.8)),
        ("upper post", [(3.0, 0.75), (3.6, 0.6), (3.9, 2.2), (3.0, 2.2)]),
        ("lower post", [(3.0, -1.6), (3.9, -1.6), (3.6, -0.6), (3.0, -0.75)]),
        ("rock", [(1.2, 1.3), (1.8, 1.1), (2.1, 1.6), (1.5, 1.9)]),
        ("pebble", [(1.4, -1.35), (2.0, -1.5), (2.2, -1.05), (1.7, -0.9)]),
    ],
}

if __name__ == "__main__":
    world = sys.argv[1] if len(sys.argv) > 1 else "sbend"
    print("\n\n".join(table(n, v) for n, v in WORLDS[world]))
