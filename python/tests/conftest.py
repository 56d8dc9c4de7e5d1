# SPDX-License-Identifier: MIT
"""Shared meshes for the Python tests: built in numpy, so each answer is known in closed form."""
import os
import pathlib

import numpy as np
import pytest

SOURCE_DIR = pathlib.Path(os.environ.get("TT_SOURCE_DIR", pathlib.Path(__file__).parents[2]))


def box_mesh(lo=-1.0, hi=1.0, dtype=np.float64):
    """Axis-aligned cube as 12 outward-facing triangles sharing 8 corners."""
    v = np.array([[hi if i & 1 else lo, hi if i & 2 else lo, hi if i & 4 else lo] for i in range(8)],
                 dtype=dtype)
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    f = []
    for a, b, c, d in quads:
        f += [[a, b, c], [a, c, d]]
    return v, np.array(f, dtype=np.int64)


def uv_sphere(rings=24, segments=48, radius=1.0):
    """Closed, outward-facing UV sphere: one vertex per pole, triangle fans around them."""
    verts = [[0.0, 0.0, radius]]
    for i in range(1, rings):
        th = np.pi * i / rings
        for j in range(segments):
            ph = 2 * np.pi * j / segments
            verts.append([radius * np.sin(th) * np.cos(ph), radius * np.sin(th) * np.sin(ph),
                          radius * np.cos(th)])
    verts.append([0.0, 0.0, -radius])
    south = len(verts) - 1
    ring = lambda i, j: 1 + (i - 1) * segments + (j % segments)
    faces = []
    for j in range(segments):
        faces.append([0, ring(1, j), ring(1, j + 1)])
        faces.append([south, ring(rings - 1, j + 1), ring(rings - 1, j)])
    for i in range(1, rings - 1):
        for j in range(segments):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            faces += [[a, c, d], [a, d, b]]
    return np.array(verts), np.array(faces)


def random_soup(seed, count):
    rng = np.random.default_rng(seed)
    v = rng.uniform(-1, 1, size=(3 * count, 3)).astype(np.float32)
    return v, np.arange(3 * count).reshape(count, 3)


def random_rays(seed, count):
    rng = np.random.default_rng(seed)
    o = rng.uniform(-2, 2, size=(count, 3)).astype(np.float32)
    d = (rng.uniform(-1, 1, size=(count, 3)) - o).astype(np.float32)
    return o, d


@pytest.fixture(scope="session")
def bunny_path():
    return SOURCE_DIR / "examples" / "bunny.obj"
