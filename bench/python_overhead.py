#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The Python module's overhead over the C++ batch path, for the same rays in one process.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_overhead.py [scene.obj] [--rays N]

Times `Scene.intersect(origins, directions)` (numpy in, numpy out: conversion, GIL release,
tracing, result arrays) against `Scene::intersect(span<Ray>, span<Hit>)` on rays converted
beforehand, alternating the two, and prints medians and the overhead as JSON.
"""
import argparse
import json
import pathlib
import statistics
import time

import numpy as np

import tritrace


def camera_rays(scene, n):
    """Primary rays of a square camera looking at the scene from the front, and diffuse-like
    random directions from points on the bounding box (incoherent), half each."""
    lo, hi = (np.array(b, dtype=np.float64) for b in scene.bounds)
    c, r = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    side = int(np.sqrt(n // 2))
    ys, xs = np.meshgrid(np.linspace(-1, 1, side), np.linspace(-1, 1, side), indexing="ij")
    eye = c + np.array([0, 0, 2.5 * r])
    d1 = np.stack([xs.ravel() * r, ys.ravel() * r, np.full(xs.size, -2.5 * r)], axis=1)
    o1 = np.broadcast_to(eye, d1.shape)
    rng = np.random.default_rng(1)
    m = n - len(d1)
    o2 = rng.uniform(lo, hi, size=(m, 3))
    d2 = rng.normal(size=(m, 3))
    return (np.concatenate([o1, o2]).astype(np.float32),
            np.concatenate([d1, d2]).astype(np.float32))


def main():
    here = pathlib.Path(__file__).resolve().parents[1]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=str(here / "examples" / "bunny.obj"))
    ap.add_argument("--rays", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--threads", type=int, default=0)
    a = ap.parse_args()
    scene = tritrace.load(a.scene)
    o, d = camera_rays(scene, a.rays)
    scene.intersect(o, d, threads=a.threads)  # warm up: page in, spin up the thread pool
    py_ms, cpp_ms = [], []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        scene.intersect(o, d, threads=a.threads)
        py_ms.append((time.perf_counter() - t0) * 1e3)
        cpp_ms += scene._s._time_batch(o, d, 1, a.threads)
    py, cpp = statistics.median(py_ms), statistics.median(cpp_ms)
    print(json.dumps({"scene": pathlib.Path(a.scene).name, "triangles": scene.triangle_count,
                      "rays": len(o), "threads": a.threads or tritrace.hardware_threads(),
                      "python_ms": round(py, 2), "cpp_batch_ms": round(cpp, 2),
                      "overhead_pct": round(100 * (py / cpp - 1), 2)}))


if __name__ == "__main__":
    main()
