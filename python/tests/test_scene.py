# SPDX-License-Identifier: MIT
"""Scene construction, closest/any hit and occlusion against oracles."""
import math
import subprocess
import threading
import time

import numpy as np
import pytest

import tritrace
from conftest import box_mesh, random_rays, random_soup, uv_sphere


def moller_oracle(v, f, o, d):
    """Closest hit by Moller-Trumbore in float64, every triangle for every ray (numpy)."""
    v = v.astype(np.float64)
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    t_best = np.full(len(o), np.inf)
    prim = np.full(len(o), -1)
    for i, (oi, di) in enumerate(zip(o.astype(np.float64), d.astype(np.float64))):
        pv = np.cross(di, e2)
        det = np.einsum("ij,ij->i", e1, pv)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tv = oi - p0
        u = np.einsum("ij,ij->i", tv, pv) * inv
        qv = np.cross(tv, e1)
        w = (qv @ di) * inv
        t = np.einsum("ij,ij->i", e2, qv) * inv
        hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t >= 0)
        if hit.any():
            k = np.argmin(np.where(hit, t, np.inf))
            t_best[i], prim[i] = t[k], k
    return t_best, prim


def test_construction_and_properties():
    v, f = box_mesh()
    s = tritrace.Scene(v, f)
    assert s.triangle_count == 12 and s.vertex_count == 8
    assert s.bounds == ((-1, -1, -1), (1, 1, 1))
    assert s.accel == "bvh" and s.kernel == "watertight"
    assert s.memory_bytes > 0 and s.build_ms >= 0
    np.testing.assert_array_equal(s.vertices, v.astype(np.float32))
    np.testing.assert_array_equal(s.faces, f)
    assert "12 triangles" in repr(s)
    # Other integer and real dtypes are accepted.
    tritrace.Scene(v.astype(np.int32), f.astype(np.uint16))
    tritrace.Scene(v.astype(np.float16), f.astype(np.int32))
    tritrace.Scene(np.zeros((0, 3)), np.zeros((0, 3), dtype=int))  # empty scenes are fine


@pytest.mark.parametrize("vertices,faces,error,match", [
    (np.zeros((4, 2)), [[0, 1, 2]], ValueError, r"vertices must have shape \(N, 3\)"),
    (np.zeros(3), [[0, 1, 2]], ValueError, r"vertices must have shape \(N, 3\)"),
    (np.zeros((4, 3)), [[0, 1]], ValueError, r"faces must have shape \(M, 3\)"),
    (np.zeros((4, 3)), [[0, 1, 4]], ValueError, r"faces\[0\] refers to vertex 4, but there are 4"),
    (np.zeros((4, 3)), [[0, 1, 2], [0, -1, 2]], ValueError, r"faces\[1\] refers to vertex -1"),
    (np.zeros((4, 3)), [[0.0, 1.0, 2.0]], TypeError, r"faces must hold integers"),
    (np.zeros((4, 3), dtype=complex), [[0, 1, 2]], TypeError, r"vertices must hold real numbers"),
    (np.array([["a", "b", "c"]]), [[0, 0, 0]], TypeError, r"vertices must hold real numbers"),
    ([[0, 0, 0], [1, 0, math.nan], [0, 1, 0]], [[0, 1, 2]], ValueError, r"vertices\[1\] is not finite"),
    ([[0, 0, 0], [1, 0, math.inf], [0, 1, 0]], [[0, 1, 2]], ValueError, r"vertices\[1\] is not finite"),
])
def test_bad_meshes_raise(vertices, faces, error, match):
    with pytest.raises(error, match=match):
        tritrace.Scene(vertices, faces)


def test_empty_scene_misses_everything():
    s = tritrace.Scene(np.zeros((0, 3)), np.zeros((0, 3), dtype=int))
    h = s.intersect(np.zeros((4, 3)), [0, 0, 1])
    assert not h.hit.any() and np.isinf(h.t).all()
    assert not s.occluded(np.zeros((4, 3)), [0, 0, 1]).any()
    assert s.intersect_all(np.zeros((4, 3)), [0, 0, 1]).counts.sum() == 0
    assert not s.contains(np.zeros((4, 3))).any()
    # Zero rays are fine too.
    assert len(tritrace.Scene(*box_mesh()).intersect(np.zeros((0, 3)), np.zeros((0, 3)))) == 0


def test_bad_options_raise():
    v, f = box_mesh()
    with pytest.raises(ValueError, match="accel must be"):
        tritrace.Scene(v, f, accel="kd")
    with pytest.raises(ValueError, match="kernel must be"):
        tritrace.Scene(v, f, kernel="fast")
    s = tritrace.Scene(v, f)
    with pytest.raises(ValueError, match=r"origins must have shape \(N, 3\) or \(3,\), not \(5, 2\)"):
        s.intersect(np.zeros((5, 2)), [1, 0, 0])
    with pytest.raises(ValueError, match="differ in length: 5 and 4"):
        s.intersect(np.zeros((5, 3)), np.ones((4, 3)))
    with pytest.raises(ValueError, match=r"t_max must be a number or have shape \(5,\)"):
        s.intersect(np.zeros((5, 3)), [1, 0, 0], t_max=np.ones(4))
    with pytest.raises(TypeError, match="directions must hold real numbers"):
        s.occluded(np.zeros((5, 3)), np.zeros((5, 3), dtype=bool))
    with pytest.raises(ValueError, match="threads must be"):
        s.intersect(np.zeros((5, 3)), [1, 0, 0], threads=-1)


def test_bvh_matches_brute_force_bit_for_bit_and_the_double_oracle():
    v, f = random_soup(1, 3000)
    o, d = random_rays(2, 2000)
    bvh = tritrace.Scene(v, f).intersect(o, d)
    brute = tritrace.Scene(v, f, accel="brute").intersect(o, d)
    for name in ("t", "u", "v", "prim"):
        np.testing.assert_array_equal(getattr(bvh, name), getattr(brute, name))
    for quality in ("fast", "high"):  # spatial splits change the tree, never the answer
        other = tritrace.Scene(v, f, bvh_quality=quality).intersect(o, d)
        for name in ("t", "u", "v", "prim"):
            np.testing.assert_array_equal(getattr(other, name), getattr(brute, name))
    with pytest.raises(ValueError, match="bvh_quality must be"):
        tritrace.Scene(v, f, bvh_quality="best")
    assert bvh.t.dtype == np.float32 and bvh.prim.dtype == np.int32
    t_ref, prim_ref = moller_oracle(v, f, o[:300], d[:300])
    agree = prim_ref == bvh.prim[:300]
    assert agree.mean() > 0.99  # the rest are ties at shared t within rounding
    np.testing.assert_allclose(bvh.t[:300][agree & (prim_ref >= 0)],
                               t_ref[agree & (prim_ref >= 0)], rtol=1e-4)
    assert bvh.hit.sum() > 500


def test_layouts_dtypes_and_broadcasting_give_the_same_answer():
    v, f = random_soup(3, 500)
    o, d = random_rays(4, 300)
    s = tritrace.Scene(v, f)
    ref = s.intersect(o, d)
    fortran = s.intersect(np.asfortranarray(o), np.asfortranarray(d))
    big = np.zeros((300, 6), dtype=np.float32)
    big[:, ::2] = o  # non-contiguous rows and columns
    strided = s.intersect(big[:, ::2], d)
    as64 = s.intersect(o.astype(np.float64), d.astype(np.float64))
    for r in (fortran, strided, as64):
        np.testing.assert_array_equal(r.prim, ref.prim)
        np.testing.assert_array_equal(r.t, ref.t)
    one = s.intersect(o[7], d)  # one origin for every ray
    each = s.intersect(np.repeat(o[7:8], 300, axis=0), d)
    np.testing.assert_array_equal(one.prim, each.prim)
    # Lists work too.
    assert tritrace.Scene(*box_mesh()).intersect([[0, 0, 5]], [[0, 0, -1]]).t[0] == 4.0


def test_ray_interval_and_invalid_rays():
    s = tritrace.Scene(*box_mesh())
    o = np.array([[-5, 0.1, 0.2]] * 6)
    d = np.array([[1, 0, 0]] * 4 + [[0, 0, 0], [math.nan, 1, 0]], dtype=float)
    t_min = np.array([0, 4.5, 0, 7, 0, 0])
    t_max = np.array([np.inf, np.inf, 3, 8, np.inf, np.inf])
    h = s.intersect(o, d, t_min, t_max)
    np.testing.assert_allclose(h.t, [4, 6, np.inf, np.inf, np.inf, np.inf], rtol=1e-12)
    np.testing.assert_array_equal(h.hit, [True, True, False, False, False, False])
    np.testing.assert_array_equal(s.occluded(o, d, t_min, t_max), h.hit)


def test_points_normals_and_any_hit():
    v, f = uv_sphere()
    s = tritrace.Scene(v, f)
    rng = np.random.default_rng(5)
    d = rng.normal(size=(1000, 3))
    h = s.intersect([0, 0, 0], d, points=True, normals=True)
    assert h.hit.all()
    r = np.linalg.norm(h.points, axis=1)
    assert np.all((r > 0.99) & (r <= 1.0 + 1e-6))
    np.testing.assert_allclose(np.linalg.norm(h.normals, axis=1), 1, rtol=1e-5)
    # Outward normals point along the ray leaving the centre.
    assert np.all(np.einsum("ij,ij->i", h.normals, d) > 0)
    miss = s.intersect([5, 5, 5], [1, 0, 0], points=True, normals=True)
    assert np.isnan(miss.points).all() and np.isnan(miss.normals).all()
    # Any hit: some hit in range; here the only one.
    a = s.intersect_any([0, 0, 0], d)
    np.testing.assert_array_equal(a.prim, h.prim)
    # Visibility between point pairs: through the sphere is blocked, inside is free.
    inside = rng.uniform(-0.5, 0.5, size=(100, 3))
    outside = inside * 10 + 5
    assert s.visible(inside, -inside).all()
    assert not s.visible(inside, outside).any()


def test_double_precision_scenes_refine_t():
    # A triangle far from the origin: float32 rounds its position; the float64 answer is exact.
    offset = 12345.678901
    v = np.array([[offset, 0, 0], [offset, 1, 0], [offset, 0, 1]], dtype=np.float64)
    s = tritrace.Scene(v, [[0, 1, 2]])
    o = np.array([[0.0, 0.25, 0.25]])
    h = s.intersect(o, [1.0, 0, 0], points=True)
    assert h.t.dtype == np.float64
    assert abs(h.t[0] - offset) < 1e-9
    assert abs(h.points[0, 0] - offset) < 1e-9
    f32 = tritrace.Scene(v.astype(np.float32), [[0, 1, 2]]).intersect(o, [1.0, 0, 0])
    assert abs(float(f32.t[0]) - offset) > 1e-5  # what float32 alone would give


def test_same_answers_for_any_thread_count():
    v, f = random_soup(6, 5000)
    o, d = random_rays(7, 50000)
    s = tritrace.Scene(v, f)
    one = s.intersect(o, d, threads=1)
    all_ = s.intersect(o, d, threads=0)
    np.testing.assert_array_equal(one.prim, all_.prim)
    np.testing.assert_array_equal(one.t, all_.t)


def test_the_gil_is_released_while_tracing():
    s = tritrace.Scene(*uv_sphere(rings=64, segments=128))
    n = 3_000_000
    o = np.zeros((n, 3), dtype=np.float32)
    d = np.random.default_rng(9).normal(size=(n, 3)).astype(np.float32)
    done = threading.Event()
    span = []

    def work():
        t0 = time.perf_counter()
        s.intersect(o, d, threads=1)
        span.extend([t0, time.perf_counter()])
        done.set()

    worker = threading.Thread(target=work)
    ticks = []
    worker.start()
    while not done.is_set():
        ticks.append(time.perf_counter())
    worker.join()
    t0, t1 = span
    inside = np.array([t for t in ticks if t0 <= t <= t1])
    # Had the call held the GIL, this thread would have stalled for all of it (t1 - t0, about
    # half a second); released, it keeps running Python throughout.
    gaps = np.diff(np.concatenate([[t0], inside, [t1]]))
    assert t1 - t0 > 0.05 and gaps.max() < 0.5 * (t1 - t0), (gaps.max(), t1 - t0)


def test_agrees_with_the_command_line(tmp_path, bunny_path):
    import os
    cli = os.environ.get("TT_CLI")
    if not cli:
        pytest.skip("TT_CLI not set (run through ctest)")
    s = tritrace.load(bunny_path)
    lo, hi = np.array(s.bounds)
    rng = np.random.default_rng(10)
    o = rng.uniform(lo - 0.2, hi + 0.2, size=(5000, 3)).astype(np.float32)
    d = (rng.uniform(lo, hi, size=(5000, 3)) - o).astype(np.float32)
    rec = np.zeros((5000, 8), dtype="<f4")
    rec[:, 0:3], rec[:, 3], rec[:, 4:7], rec[:, 7] = o, 0.0, d, np.inf
    rays = tmp_path / "r.rays"
    rays.write_bytes(b"TTRAYS01" + np.uint64(5000).tobytes() + rec.tobytes())
    hits = tmp_path / "r.hits"
    subprocess.run([cli, "trace", str(bunny_path), str(rays), "-o", str(hits)], check=True,
                   capture_output=True)
    raw = hits.read_bytes()
    assert raw[:8] == b"TTHITS01"
    table = np.frombuffer(raw[16:], dtype=[("t", "<f4"), ("u", "<f4"), ("v", "<f4"), ("prim", "<u4")])
    h = s.intersect(o, d)
    np.testing.assert_array_equal(h.t, table["t"])
    np.testing.assert_array_equal(h.u, table["u"])
    np.testing.assert_array_equal(np.where(h.hit, h.prim, 0xFFFFFFFF).astype(np.uint32), table["prim"])
    assert h.hit.sum() > 1000


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="cannot open"):
        tritrace.load(tmp_path / "missing.obj")
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n")
    with pytest.raises(ValueError, match=r"bad.obj:4: "):
        tritrace.load(bad)


def test_the_tutorial_example_runs(tmp_path):
    import os
    import sys
    script = os.path.join(os.environ.get("TT_SOURCE_DIR", ""), "examples", "python",
                          "depth_and_visibility.py")
    if not os.path.exists(script):
        pytest.skip("example not found")
    out = tmp_path / "depth.pgm"
    r = subprocess.run([sys.executable, script, str(out)], capture_output=True, text=True,
                       check=True)
    assert "pixels hit" in r.stdout and "pairs see each other" in r.stdout
    header = out.read_bytes()[:20]
    assert header.startswith(b"P5 320 240 65535\n")
