# SPDX-License-Identifier: MIT
"""intersect_all and contains: every surface crossing counted once."""
import numpy as np
import pytest

import tritrace
from conftest import box_mesh, random_rays, random_soup, uv_sphere


def test_rays_through_vertices_and_edges_of_a_closed_mesh_cross_twice():
    v, f = uv_sphere()
    s = tritrace.Scene(v, f)
    # Aim at every vertex and every edge midpoint from outside, roughly along the normal.
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    targets = np.concatenate([v, v[edges].mean(axis=1)])
    origins = targets * 3 + np.array([0.1, -0.2, 0.15])
    hits = s.intersect_all(origins, targets - origins)
    np.testing.assert_array_equal(hits.counts, 2)  # never 1 (a leak) nor 3+ (a double count)
    np.testing.assert_allclose(hits.t[hits.offsets[:-1]], 1.0, atol=1e-5)
    first = hits.of(0)
    assert len(first.t) == 2 and first.t[0] < first.t[1]
    np.testing.assert_array_equal(hits.ray[:4], [0, 0, 1, 1])


def test_matches_brute_force_and_closest_hit():
    v, f = random_soup(11, 1500)
    o, d = random_rays(12, 400)
    a = tritrace.Scene(v, f).intersect_all(o, d)
    b = tritrace.Scene(v, f, accel="brute").intersect_all(o, d)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    np.testing.assert_array_equal(a.prim, b.prim)
    closest = tritrace.Scene(v, f).intersect(o, d)
    has = a.counts > 0
    np.testing.assert_array_equal(has, closest.hit)
    np.testing.assert_array_equal(a.t[a.offsets[:-1][has]], closest.t[has])
    assert a.counts.max() > 3
    for i in range(len(a)):
        t = a.of(i).t
        assert np.all(np.diff(t) >= 0)


def test_interval_limits_crossings():
    s = tritrace.Scene(*box_mesh())
    h = s.intersect_all([[-5, 0.1, 0.2]] * 3, [1, 0, 0], t_min=[0, 4.5, 0], t_max=[np.inf, np.inf, 3])
    np.testing.assert_array_equal(h.counts, [2, 1, 0])
    np.testing.assert_allclose(h.t, [4, 6, 6], rtol=1e-12)


@pytest.mark.parametrize("mesh", ["box", "sphere"])
def test_contains_matches_the_shape(mesh):
    v, f = box_mesh() if mesh == "box" else uv_sphere(rings=32, segments=64)
    s = tritrace.Scene(v, f)
    rng = np.random.default_rng(13)
    p = rng.uniform(-1.5, 1.5, size=(20000, 3))
    if mesh == "box":
        m = np.abs(p).max(axis=1)
        inside, clear = m < 1, np.abs(m - 1) > 1e-6
    else:
        r = np.linalg.norm(p, axis=1)
        inside, clear = r < 1, np.abs(r - 1) > 0.01  # the faceted sphere lies within 0.01
    np.testing.assert_array_equal(s.contains(p)[clear], inside[clear])
    # Reversed faces: still inside (the winding number is -1 rather than +1).
    flipped = tritrace.Scene(v, f[:, ::-1].copy())
    np.testing.assert_array_equal(flipped.contains(p)[clear], inside[clear])
    assert not s.contains([[np.nan, 0, 0]])[0]


def test_contains_on_a_grid_aligned_with_the_box():
    s = tritrace.Scene(*box_mesh())
    g = np.arange(-1.5, 1.51, 0.25)
    p = np.stack(np.meshgrid(g, g, g), axis=-1).reshape(-1, 3)
    m = np.abs(p).max(axis=1)
    keep = m != 1
    np.testing.assert_array_equal(s.contains(p)[keep], (m < 1)[keep])
