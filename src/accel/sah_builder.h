// SPDX-License-Identifier: MIT
// Private: top-down binned SAH builder producing a binary BVH over primitive boxes.
#pragma once

#include <tritrace/accel/build_config.h>
#include <tritrace/core/memory.h>
#include <tritrace/geometry/mesh.h>
#include <tritrace/math/aabb.h>

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace tritrace::detail {

/// A primitive as the builder sees it: its box and its id (32 bytes, moved around in place).
struct PrimRef {
    float lo[3];
    std::uint32_t id;
    float hi[3];
    std::uint32_t mark; ///< of the preparing pass (kMarkDegenerate, kMarkSliver); 0 in the builder

    float centroid2(int axis) const { return lo[axis] + hi[axis]; } ///< twice the centre
};

constexpr std::uint32_t kMarkDegenerate = 1; ///< left out: no ray can hit it
constexpr std::uint32_t kMarkSliver = 2;     ///< a pre-splitting candidate (PresplitTest)

/// A binary node. Inner nodes have count == 0 and children `first` (left) and `first + 1`
/// (right); leaves have count > 0 and own refs [first, first + count).
struct Bvh2Node { // trivially constructible: the builder allocates 2n-1 without touching them
    float lo[3], hi[3];
    std::uint32_t first;
    std::uint32_t count;
    bool is_leaf() const { return count > 0; }
    float half_area() const {
        const float dx = hi[0] - lo[0], dy = hi[1] - lo[1], dz = hi[2] - lo[2];
        return dx * dy + dy * dz + dz * dx;
    }
};

/// The tree: nodes[0] is the root, and only the nodes reached from it are defined (each task's
/// subtree gets a block of slots, which it may not fill). ids[i] is the triangle of reference
/// i for every reference in a leaf.
struct Bvh2 {
    LargeVector<Bvh2Node> nodes; ///< empty when there are no prims
    LargeVector<std::uint32_t> ids;
    std::size_t leaves = 0, packets = 0, inner = 0; ///< packets: 4-triangle groups of leaves
};

/// Builds over `refs`, reordering them so every leaf owns a contiguous run. Deterministic: the
/// tree depends only on the input, not on the thread count (node numbering may differ).
/// Throws BuildCancelled when config.progress returns false.
///
/// With BuildQuality::High, `mesh` (the triangles the ids refer to) enables spatial splits
/// (Stich, Friedrich, Dietrich 2009, "Spatial Splits in Bounding Volume Hierarchies"): a node may
/// split a triangle at a plane, one reference to each side, each with the box of its clipped
/// part. `refs` then grows by at most a quarter; runs between leaves may be left unused.
Bvh2 build_sah_bvh2(LargeVector<PrimRef>& refs, const BvhBuildConfig& config,
                    const TriangleMesh* mesh = nullptr);

/// Pre-splitting (BuildQuality::Medium): references whose box is far larger than their triangle
/// (long diagonal slivers) and than most boxes are cut into up to 4 pieces before the build,
/// each with the box of its clipped part (as the spatial splits' pieces). Karras and Aila 2013,
/// "Fast Parallel Construction of High-Quality Bounding Volume Hierarchies", share a budget of
/// extra references the same way, by box area.
///
/// Which triangles qualify: the preparing pass marks them kMarkSliver by wants().
struct PresplitTest {
    float min_area = std::numeric_limits<float>::infinity(); ///< box half-area to exceed

    /// min_area from a fixed sample of the mesh's boxes (twice their median); none qualify
    /// when `on` is false.
    static PresplitTest from_sample(const TriangleMesh& mesh, bool on);
    /// A box more than 32 times its triangle's area (not a well-shaped or axis-aligned
    /// triangle) and larger than min_area (a small sliver among large boxes changes nothing).
    bool wants(const std::array<Vec3, 3>& c, const Vec3& lo, const Vec3& hi) const {
        const float box = Aabb{lo, hi}.half_area();
        if (!(box > min_area) || !(box < std::numeric_limits<float>::infinity()))
            return false;
        const Vec3 n = cross(c[1] - c[0], c[2] - c[0]); // |n| = twice the area
        return box * box > 32.0f * 32.0f * 0.25f * dot(n, n);
    }
};

/// Cuts the references marked kMarkSliver (and clears every mark), adding at most `budget`
/// times refs.size() references after the original ones; each piece keeps its triangle's id.
/// Deterministic. Returns the number of references added.
std::size_t presplit_refs(LargeVector<PrimRef>& refs, const TriangleMesh& mesh, float budget);

} // namespace tritrace::detail
