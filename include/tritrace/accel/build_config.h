// SPDX-License-Identifier: MIT
// BvhBuildConfig: how a BVH is built (quality preset, SAH constants, leaf size, progress).
#pragma once

#include <cstddef>
#include <functional>
#include <stdexcept>

namespace tritrace {

/// Build presets, all top-down binned SAH: Fast uses 8 bins, Medium (the default) 16,
/// pre-splitting (presplit_budget below) and a full SAH sweep in subtrees of at most 16
/// triangles, High 64
/// and spatial splits (SBVH: triangles split at bin planes where children would overlap, up to
/// 25% more references). High builds 10-20x slower than Medium and pays off on scenes of long or
/// overlapping triangles (docs/benchmarks.md).
enum class BuildQuality { Fast, Medium, High };

struct BvhBuildConfig {
    BuildQuality quality = BuildQuality::Medium;
    /// Most triangles in one leaf (1..16). Leaves are stored as packets of 4 triangles, so 4 or
    /// 8 fill the SIMD lanes.
    std::size_t max_leaf_size = 8;
    /// Most children per node (2..8; values outside are clamped). The nodes are 8-wide either
    /// way: fewer children leave slots empty. For measuring narrower trees (docs/benchmarks.md,
    /// "Node width"); 8 is fastest with the SIMD walks.
    std::size_t max_children = 8;
    /// Medium quality only: before the build, long diagonal slivers whose boxes are far larger
    /// than their triangles and than most boxes are cut into pieces with tighter boxes, adding
    /// at most this fraction of the triangle count in references (0 turns it off). The soup of
    /// bench/ traces 1.05-1.09x faster with 0.1 than without, and 1.06-1.09x faster again with
    /// 0.2, storing 20% more references (57.8 bytes per triangle, Embree 60.1); scenes of
    /// well-shaped triangles get no pieces (docs/benchmarks.md, "Pre-splitting").
    float presplit_budget = 0.2f;
    /// SAH cost of visiting a node, relative to one triangle test.
    float traversal_cost = 1.0f;
    /// Use the CPU's SIMD extensions (AVX2) where the builder has code for them. The tree is the
    /// same either way; false (or TT_SIMD=scalar in the environment) runs the portable code.
    bool simd = true;
    /// Called from the building thread with the fraction of primitives placed so far (0..1).
    /// Returning false cancels the build, which then throws BuildCancelled.
    std::function<bool(float)> progress;
};

/// Thrown by Bvh::build() when the progress callback asked to stop.
class BuildCancelled : public std::runtime_error {
public:
    BuildCancelled()
        : std::runtime_error("BVH build cancelled") {}
};

} // namespace tritrace
