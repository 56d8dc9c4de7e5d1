// SPDX-License-Identifier: MIT
// Private: turning the binary SAH tree into 8-wide nodes and 4-triangle packets.
#pragma once

#include "sah_builder.h"

#include <tritrace/accel/bvh_node.h>
#include <tritrace/core/memory.h>
#include <tritrace/geometry/mesh.h>

#include <vector>

namespace tritrace::detail {

struct WideBvh {
    LargeVector<Bvh8Node> nodes;
    LargeVector<TriPacket4> packets;
    NodeRef root;
};

/// Collapses `bvh2` into wide nodes of at most `max_children` (clamped to 2..8) children, chosen
/// by dynamic programming so that the tree's SAH cost (BvhStats::sah_cost) is least. Nodes
/// are numbered in depth-first pre-order (a parent before its children) within the top two wide
/// levels and within each subtree below them, the subtrees in order after the top; so the layout
/// depends only on the tree, not on the threads that made it. Consumes `bvh2`: its nodes are freed
/// before the packets are allocated.
WideBvh collapse_to_bvh8(Bvh2&& bvh2, const TriangleMesh& mesh, std::size_t max_children = 8);

/// Fills lane `lane` of a packet with triangle `prim` of `mesh`.
void set_packet_lane(TriPacket4& packet, int lane, std::uint32_t prim, const TriangleMesh& mesh);
/// Marks a lane unused: NaN corners, which make every test fail, and prim kInvalidPrim.
void clear_packet_lane(TriPacket4& packet, int lane);

} // namespace tritrace::detail
