// SPDX-License-Identifier: MIT
// Private: the entry points of the per-ISA traversal translation units.
#pragma once

#include <tritrace/accel/bvh_node.h>
#include <tritrace/geometry/hit.h>
#include <tritrace/geometry/ray.h>

#include <cstddef>

namespace tritrace::detail {

/// What traversal reads: plain pointers, so the per-ISA code calls no shared inline functions.
struct BvhView {
    const Bvh8Node* nodes;
    const TriPacket4* packets;
    std::uint32_t root; ///< NodeRef bits
    /// Coherent-packet hints (Bvh::traversal_hints): a 16-ray packet goes through one frustum
    /// walk when its beam is at most `beam_limit` wide across the scene (0: never).
    float beam_limit;
    float center[3]; ///< of the root box
    float radius;    ///< half the root box's diagonal
    /// The leaf boxes' total volume over the root box's, at least 1: above 1 the leaves overlap
    /// (a triangle soup), and any-hit packet walks pay only for proportionally narrower beams.
    float leaf_overlap;
    IncoherentRays incoherent; ///< Bvh::incoherent_rays()
};

/// The node an inner reference's bits point at (NodeRef::inner).
inline const Bvh8Node& node_at(const BvhView& bvh, std::uint32_t ref) {
    static_assert(sizeof(Bvh8Node) == 8 * NodeRef::kNodeScale);
    return *reinterpret_cast<const Bvh8Node*>(reinterpret_cast<const char*>(bvh.nodes) +
                                              NodeRef{ref}.node_offset());
}

// kShortDirection: bvh_node.h.

using TraverseFn = void (*)(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count,
                            Query q) noexcept;

// Each is defined in its own file compiled for its instruction set (traverse_<isa>.cpp); the
// AVX ones exist only when the compiler targets x86-64 (TT_HAVE_X86_SIMD).
void traverse_scalar(const BvhView&, const Ray*, Hit*, std::size_t, Query) noexcept;
void traverse_avx2(const BvhView&, const Ray*, Hit*, std::size_t, Query) noexcept;
void traverse_avx512(const BvhView&, const Ray*, Hit*, std::size_t, Query) noexcept;

/// One ray, straight into its walk (the single-ray API: no batch dispatch on the way).
using TraceOneFn = Hit (*)(const BvhView& bvh, const Ray& ray, Query q) noexcept;
Hit trace_one_scalar(const BvhView&, const Ray&, Query) noexcept;
Hit trace_one_avx2(const BvhView&, const Ray&, Query) noexcept;
Hit trace_one_avx512(const BvhView&, const Ray&, Query) noexcept;

/// The scalar walk, also counting the nodes and packets it tests for each ray (counts[2*i] and
/// counts[2*i+1]). The order of work is the same on every path, so the counts are too.
void traverse_scalar_counted(const BvhView&, const Ray*, Hit*, std::uint32_t* counts, std::size_t,
                             Query) noexcept;

} // namespace tritrace::detail
