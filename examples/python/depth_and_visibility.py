#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""A depth image of the bunny and a visibility query, with tritrace and numpy only.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/depth_and_visibility.py [out.pgm]

Writes a 16-bit PGM depth image (any image viewer opens it; with matplotlib installed,
`plt.imshow(depth)` shows the same array) and prints how many of 10 000 random point pairs
around the bunny see each other.
"""
import pathlib
import sys

import numpy as np

import tritrace

here = pathlib.Path(__file__).resolve().parents[1]
scene = tritrace.load(here / "bunny.obj")
lo, hi = (np.array(b) for b in scene.bounds)
center, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2

# A pinhole camera on the +z side looking at the centre: one ray per pixel.
w, h, fov = 320, 240, np.radians(40)
eye = center + np.array([0.0, 0.0, 2.8 * radius])
ys, xs = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
half = np.tan(fov / 2)
px = (2 * (xs + 0.5) / w - 1) * half * w / h
py = (1 - 2 * (ys + 0.5) / h) * half
directions = np.stack([px, py, -np.ones_like(px)], axis=-1).reshape(-1, 3)
hits = scene.intersect(eye, directions)  # one origin for all rays

depth = np.where(hits.hit, hits.t, np.nan).reshape(h, w)
near, far = np.nanmin(depth), np.nanmax(depth)
image = np.where(np.isnan(depth), 0, 65535 * (1 - (depth - near) / (far - near) * 0.8))
out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "bunny_depth.pgm")
out.write_bytes(f"P5 {w} {h} 65535\n".encode() + image.astype(">u2").tobytes())
print(f"{out}: {hits.hit.sum()} of {w * h} pixels hit, depth {near:.3f}..{far:.3f}")

# Which random point pairs around the bunny can see each other?
rng = np.random.default_rng(0)
a = rng.uniform(lo - 0.1, hi + 0.1, size=(10_000, 3))
b = rng.uniform(lo - 0.1, hi + 0.1, size=(10_000, 3))
print(f"{scene.visible(a, b).sum()} of 10000 pairs see each other")
