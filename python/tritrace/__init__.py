# SPDX-License-Identifier: MIT
"""tritrace: watertight ray-triangle queries on a BVH, for numpy arrays.

    >>> import numpy as np, tritrace
    >>> scene = tritrace.Scene(vertices, faces)          # (N, 3) floats, (M, 3) ints
    >>> hits = scene.intersect(origins, directions)      # (K, 3) each, or (3,) for all rays
    >>> hits.t, hits.prim, hits.hit                       # prim == -1 where a ray misses

Every query runs in C++ without the GIL, on all cores unless ``threads`` says otherwise, and
answers exactly what the C++ library and the ``tritrace`` command line answer for the same rays.
A ray through an edge or vertex shared by several triangles hits one of them (the watertight
test of Woop, Benthin and Wald); ``intersect_all`` reports such a crossing once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import _tritrace

__all__ = ["Scene", "Hits", "AllHits", "load", "render", "hardware_threads"]

hardware_threads = _tritrace.hardware_threads


@dataclass(frozen=True)
class Hits:
    """Closest hits, one entry per ray.

    ``t``, ``u``, ``v``: distance along the ray (in units of the direction's length) and the
    barycentrics of the hit on triangle ``prim``: the point is ``(1-u-v)*p0 + u*p1 + v*p2``.
    float32, or float64 for scenes built from float64 vertices (then recomputed in double on
    the triangle found). ``prim`` is int32, ``-1`` where the ray misses (then ``t == inf`` and
    ``u == v == 0``).
    ``points`` (hit positions) and ``normals`` (unit geometric normals, ``(p1-p0) x (p2-p0)``
    normalised) are present when asked for, NaN where the ray misses.
    """

    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    prim: np.ndarray
    points: Optional[np.ndarray] = None
    normals: Optional[np.ndarray] = None

    @property
    def hit(self) -> np.ndarray:
        """Boolean mask of the rays that hit something."""
        return self.prim >= 0

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class AllHits:
    """Every surface crossing of every ray, flattened in ray order and sorted by t per ray.

    The crossings of ray ``i`` are entries ``offsets[i]:offsets[i+1]`` (int64) of ``t``, ``u``,
    ``v`` and ``prim`` (and ``ray[j]`` says which ray entry ``j`` belongs to). A crossing through an
    edge or vertex shared by several triangles appears once.
    """

    offsets: np.ndarray
    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    prim: np.ndarray

    @property
    def counts(self) -> np.ndarray:
        """Number of crossings per ray."""
        return np.diff(self.offsets)

    @property
    def ray(self) -> np.ndarray:
        """The ray each crossing belongs to."""
        return np.repeat(np.arange(len(self.offsets) - 1), self.counts)

    def of(self, i: int) -> Hits:
        """The crossings of ray ``i`` as a Hits."""
        s = slice(int(self.offsets[i]), int(self.offsets[i + 1]))
        return Hits(self.t[s], self.u[s], self.v[s], self.prim[s])

    def __len__(self) -> int:
        return len(self.offsets) - 1


class Scene:
    """A triangle mesh and the acceleration structure built over it.

    ``vertices``: (N, 3) float32 or float64 (other real dtypes are converted); must be finite.
    ``faces``: (M, 3) integers indexing ``vertices``. Degenerate triangles are kept and never hit.
    ``accel``: ``"bvh"`` (default) or ``"brute"`` (every triangle for every ray: the oracle).
    ``kernel``: ``"watertight"`` (default; never leaks through shared edges), ``"moller"`` or
    ``"seed"``.
    ``bvh_quality``: ``"medium"`` (default), ``"fast"``, or ``"high"`` (spatial splits: slower to
    build, faster on scenes of long or overlapping triangles); the answers are the same.

    Queries take ``origins`` and ``directions`` as (K, 3) arrays (either may be a single (3,)
    point or direction for all rays; directions need not be unit length), and ``t_min`` /
    ``t_max`` as numbers or (K,) arrays. float32 and float64 arrays are read in place, with any
    strides. ``threads=0`` uses every core. Bad shapes or dtypes raise ValueError / TypeError.
    Rays with NaN/Inf components, zero directions or an empty t range miss.
    """

    def __init__(self, vertices, faces, *, accel: str = "bvh", kernel: str = "watertight",
                 bvh_quality: str = "medium", _native=None):
        self._s = _native if _native is not None else _tritrace._Scene(vertices, faces, accel,
                                                                       kernel, bvh_quality)

    # -- the mesh ---------------------------------------------------------------------------
    @property
    def vertices(self) -> np.ndarray:
        """(N, 3) float32 vertex positions as stored (a copy)."""
        return self._s.vertices

    @property
    def faces(self) -> np.ndarray:
        """(M, 3) uint32 vertex indices (a copy)."""
        return self._s.faces

    @property
    def triangle_count(self) -> int:
        return self._s.triangle_count

    @property
    def vertex_count(self) -> int:
        return self._s.vertex_count

    @property
    def bounds(self):
        """((xmin, ymin, zmin), (xmax, ymax, zmax)) of the vertices used by triangles."""
        return self._s.bounds

    @property
    def build_ms(self) -> float:
        """Milliseconds the acceleration structure took to build."""
        return self._s.build_ms

    @property
    def memory_bytes(self) -> int:
        """Bytes of the acceleration structure (nodes, triangle records, indices)."""
        return self._s.memory_bytes

    @property
    def accel(self) -> str:
        return self._s.accel

    @property
    def kernel(self) -> str:
        return self._s.kernel

    def __repr__(self) -> str:
        return (f"tritrace.Scene({self.triangle_count} triangles, {self.vertex_count} vertices, "
                f"accel={self.accel!r}, kernel={self.kernel!r})")

    # -- queries ----------------------------------------------------------------------------
    def intersect(self, origins, directions, t_min=0.0, t_max=math.inf, *, points: bool = False,
                  normals: bool = False, threads: int = 0) -> Hits:
        """The closest hit of each ray in [t_min, t_max] (ties go to the lower triangle id)."""
        t, u, v, prim, p, n = self._s.intersect(origins, directions, t_min, t_max, False, points,
                                                normals, _threads(threads))
        return Hits(t, u, v, prim, p, n)

    def intersect_any(self, origins, directions, t_min=0.0, t_max=math.inf, *,
                      threads: int = 0) -> Hits:
        """Some hit of each ray in [t_min, t_max] (the first found; cheaper than the closest)."""
        t, u, v, prim, _, _ = self._s.intersect(origins, directions, t_min, t_max, True, False,
                                                False, _threads(threads))
        return Hits(t, u, v, prim)

    def occluded(self, origins, directions, t_min=0.0, t_max=math.inf, *,
                 threads: int = 0) -> np.ndarray:
        """Boolean array: whether anything lies on each ray in [t_min, t_max]."""
        return self._s.occluded(origins, directions, t_min, t_max, _threads(threads))

    def visible(self, points_a, points_b, *, threads: int = 0) -> np.ndarray:
        """Boolean array: whether the segment from each point in ``points_a`` to the matching
        point in ``points_b`` is unblocked (the end points themselves excluded)."""
        a = np.asarray(points_a, dtype=np.float64)
        b = np.asarray(points_b, dtype=np.float64)
        eps = 1e-4
        return ~self._s.occluded(a, b - a, eps, 1.0 - eps, _threads(threads))

    def intersect_all(self, origins, directions, t_min=0.0, t_max=math.inf, *,
                      threads: int = 0) -> AllHits:
        """Every surface crossing of each ray in [t_min, t_max], sorted by t."""
        return AllHits(*self._s.intersect_all(origins, directions, t_min, t_max,
                                              _threads(threads)))

    def contains(self, points, *, threads: int = 0) -> np.ndarray:
        """Boolean array: whether each (K, 3) point is inside the mesh.

        By the winding number along three skewed directions (majority vote), so the mesh must
        be closed and consistently oriented (either way); points on the surface may go either
        way, non-finite points are outside."""
        return self._s.contains(points, _threads(threads))


def _threads(threads: int) -> int:
    if not isinstance(threads, (int, np.integer)) or threads < 0:
        raise ValueError(f"threads must be a non-negative integer, not {threads!r}")
    return int(threads)


def load(path, *, accel: str = "bvh", kernel: str = "watertight",
         bvh_quality: str = "medium") -> Scene:
    """Loads an OBJ or PLY mesh (as the command line does) and builds its Scene.

    Raises FileNotFoundError when the file cannot be opened and ValueError, naming the file and
    line, when it is malformed."""
    return Scene(None, None, _native=_tritrace._load(str(path), accel, kernel, bvh_quality))


def render(scene_file, *, width: int = 512, height: int = 512, spp: Optional[int] = None,
           return_aovs: bool = False, **settings):
    """Renders a scene file (OBJ+MTL, glTF/GLB, PLY, STL or a JSON scene) with the path tracer
    and returns the linear RGB radiance as an (H, W, 3) float32 array (exposure applied, no
    tone curve).

    Keyword settings are those of ``tritrace render`` (docs/scene-format.md): ``integrator``
    ("path", "preview", "headlight"), ``time`` (seconds), ``max_depth``, ``filter``,
    ``filter_radius``, ``exposure``, ``seed``, ``fov``, ``eye``/``target``/``up`` (3 numbers),
    ``aov`` (a list of "albedo", "normal", "depth", "heat"). They override the scene file's
    "render" object. With ``return_aovs=True`` the result is ``(image, dict)``, the dict holding
    the AOV arrays asked for and ``samples``, ``seconds`` and ``rays``. The GIL is released
    while rendering; Ctrl-C stops it (KeyboardInterrupt). The image is the same for any number
    of threads."""
    opts = {"width": width, "height": height, **settings}
    if spp is not None:
        opts["spp"] = spp
    text = {}
    for key, value in opts.items():
        if isinstance(value, (list, tuple, np.ndarray)):
            value = ",".join(str(float(x)) if not isinstance(x, str) else x for x in value)
        elif isinstance(value, bool) or value is None:
            raise TypeError(f"{key}: expected a number or a name, not {value!r}")
        text[key] = str(value)
    return _tritrace._render(str(scene_file), text, bool(return_aovs))
