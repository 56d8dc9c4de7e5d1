// SPDX-License-Identifier: MIT
// The BVH's memory layout: 8-wide nodes of SoA child boxes, and leaves as packets of 4 triangles.
#pragma once

#include <cstddef>
#include <cstdint>

namespace tritrace {

namespace detail {
/// Directions shorter than this in every component: the walks' clamp of the inverse to at most
/// 1e30 would change the box test's decisions (a slab's distances too short by the clamp's
/// factor), so every set-up refuses them, as it does null directions, and Bvh::intersect
/// traces them scaled by a power of two (the generic traverse() enters every box for them). Above
/// it, a component below 1e-30 changes no decision: its slab's distances are off only for an origin
/// within 1e-30 / 2^-64 (2e-11) of the scene's extent from a face, closer than a float resolves
/// unless it is on the face, where both distances are 0.
constexpr float kShortDirection = 0x1p-64f;
} // namespace detail

/// A reference to a child: an inner node, a leaf (a run of triangle packets) or nothing.
/// Leaf: bit 31 set, bits 27..30 hold the packet count minus one (1..16 packets), bits 0..26 the
/// first packet. Inner: the node index times kNodeScale (below; node() gives the index back).
struct NodeRef {
    std::uint32_t bits = kEmpty;

    static constexpr std::uint32_t kEmpty = 0xFFFFFFFFu;
    static constexpr std::uint32_t kLeafBit = 0x80000000u;
    static constexpr std::uint32_t kMaxFirstPacket = (1u << 27) - 2; // keeps kEmpty unambiguous

    /// An inner reference holds the node's byte offset in the node array divided by 8 (index
    /// times 28), so the walks find a node at nodes + 8 * bits, which x86 addressing does in
    /// the load itself; an index took three dependent operations (x 7, x 32, + base) on the
    /// walk's critical path: single shadow rays +1.4..4%, diffuse +0.3..1.6% (bench/ab.sh).
    /// Bit 31 stays clear, so at most kMaxNodes nodes (76.7 million).
    static constexpr std::uint32_t kNodeScale = 28;
    static constexpr std::uint32_t kMaxNodes = 0x7FFFFFFFu / kNodeScale + 1;
    static constexpr NodeRef inner(std::uint32_t node) { return {node * kNodeScale}; }
    static constexpr NodeRef leaf(std::uint32_t first_packet, std::uint32_t packet_count) {
        return {kLeafBit | ((packet_count - 1) << 27) | first_packet};
    }
    constexpr bool empty() const { return bits == kEmpty; }
    constexpr bool is_leaf() const { return (bits & kLeafBit) != 0; }
    constexpr std::uint32_t node() const { return bits / kNodeScale; }
    /// An inner node's byte offset in the node array (the walks' address, without node()'s
    /// division).
    constexpr std::size_t node_offset() const { return std::size_t(bits) * 8; }
    constexpr std::uint32_t first_packet() const { return bits & ((1u << 27) - 1); }
    constexpr std::uint32_t packet_count() const { return ((bits >> 27) & 0xFu) + 1; }
};

/// Eight child boxes stored axis by axis so one SIMD load gets one bound of all children:
/// bounds[16 * axis + i] is child i's lower bound on that axis, bounds[16 * axis + 8 + i] its
/// upper bound (one flat array, so traversal's "lower or upper by ray direction" offsets stay
/// inside it). An unused slot has lo = +inf and hi = -inf, which no ray can enter. 224 bytes.
struct alignas(32) Bvh8Node {
    float bounds[48];
    NodeRef child[8];

    float& lo(int axis, int i) { return bounds[16 * axis + i]; }
    float& hi(int axis, int i) { return bounds[16 * axis + 8 + i]; }
    float lo(int axis, int i) const { return bounds[16 * axis + i]; }
    float hi(int axis, int i) const { return bounds[16 * axis + 8 + i]; }
};
static_assert(sizeof(Bvh8Node) == 224);

/// Four triangles by corner, axis and lane: p[corner][axis][lane]. These are the input
/// vertices unchanged, which the watertight test needs. An unused lane has NaN corners and prim
/// kInvalidPrim; it never hits. 160 bytes.
struct alignas(16) TriPacket4 {
    float p[3][3][4];
    std::uint32_t prim[4];
};
static_assert(sizeof(TriPacket4) == 160);

/// How the batch API traces the closest hits of incoherent rays (diffuse bounces: rays that do
/// not form coherent groups). Either way gives the same hits; only the speed differs. (Here
/// rather than in bvh.h, beside the other data the per-ISA traversal code reads: BvhView.)
enum class IncoherentRays {
    /// Each thread times both ways on its batches now and then and keeps the faster (the
    /// default: streams win where the tree is tested more than fetched, walks where the rays
    /// wait on memory).
    Auto,
    /// Octant streams: rays of one octant walk the tree together, each node loaded once for
    /// all the rays that enter it.
    Streams,
    /// Eight single-ray walks taking turns a step at a time, so that each walk's next node or
    /// leaf loads while the others work.
    Walks,
};

} // namespace tritrace
