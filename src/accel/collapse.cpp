// SPDX-License-Identifier: MIT
// BVH2 -> BVH8 collapse and leaf packing.
#include "collapse.h"

#include <tritrace/core/assert.h>
#include <tritrace/geometry/hit.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace tritrace::detail {

void set_packet_lane(TriPacket4& pk, int lane, std::uint32_t prim, const TriangleMesh& mesh) {
    const auto c = mesh.corners(prim);
    for (int v = 0; v < 3; ++v)
        for (int k = 0; k < 3; ++k)
            pk.p[v][k][lane] = c[v][k];
    pk.prim[lane] = prim;
}

void clear_packet_lane(TriPacket4& pk, int lane) {
    for (int v = 0; v < 3; ++v)
        for (int k = 0; k < 3; ++k)
            pk.p[v][k][lane] = std::numeric_limits<float>::quiet_NaN();
    pk.prim[lane] = kInvalidPrim;
}

namespace {

class Collapser {
public:
    Collapser(Bvh2& b, const TriangleMesh& mesh, std::size_t max_children)
        : b_(b)
        , mesh_(mesh)
        , max_children_(static_cast<int>(std::clamp<std::size_t>(max_children, 2, 8))) {}

    WideBvh run() {
        WideBvh out;
        out_ = &out;
        if (b_.nodes.empty())
            return out;
        // Fresh pages are a large part of the build time (in a VM, up to 5 ms per 2 MiB page
        // on first touch), so the binary tree goes back to the allocator as soon as the 8-wide
        // nodes are made, before the packets (the largest array) are allocated, which may then
        // reuse its pages. (Bvh::build freed the references already: the tree keeps the ids.)
        // Reserved, in huge pages: a growing std::vector faults in 4 KiB pages one by one.
        leaves_.reserve(b_.leaves);
        // (A wide node opens max_children - 1 binary ones at best, 3 or more on the scenes.)
        out.nodes.reserve(b_.inner / (max_children_ < 4 ? max_children_ - 1 : 3) + 1);
        out.root = b_.nodes[0].is_leaf() ? make_leaf(b_.nodes[0]) : make_inner(0);
        LargeVector<Bvh2Node>().swap(b_.nodes); // (clear() would keep the memory)
        out.packets.resize(b_.packets);
        // Packing the triangles is the costly part (random reads of the mesh): in parallel.
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves_.size(), 256),
                          [&](const auto& r) {
                              for (std::size_t l = r.begin(); l < r.end(); ++l)
                                  fill_leaf(leaves_[l]);
                          });
        return out;
    }

private:
    struct Leaf {
        std::uint32_t first_packet, first_ref, count;
    };

    NodeRef make_leaf(const Bvh2Node& n) {
        const std::uint32_t first = next_packet_;
        const std::uint32_t count = (n.count + 3) / 4;
        if (first + count > NodeRef::kMaxFirstPacket)
            throw std::length_error("BVH: too many triangles for the node encoding");
        next_packet_ += count;
        leaves_.push_back({first, n.first, n.count});
        return NodeRef::leaf(first, count);
    }

    void fill_leaf(const Leaf& leaf) {
        for (std::uint32_t k = 0; k < (leaf.count + 3) / 4; ++k) {
            TriPacket4& pk = out_->packets[leaf.first_packet + k];
            for (int lane = 0; lane < 4; ++lane) {
                const std::uint32_t i = 4 * k + static_cast<std::uint32_t>(lane);
                if (i < leaf.count)
                    set_packet_lane(pk, lane, b_.ids[leaf.first_ref + i], mesh_);
                else
                    clear_packet_lane(pk, lane);
            }
        }
    }

    NodeRef make_inner(std::uint32_t bvh2_index) {
        // Open the largest inner child until all slots are used or only leaves remain.
        std::uint32_t kids[8] = {b_.nodes[bvh2_index].first, b_.nodes[bvh2_index].first + 1};
        int count = 2;
        while (count < max_children_) {
            int best = -1;
            float best_area = -1;
            for (int i = 0; i < count; ++i) {
                const Bvh2Node& c = b_.nodes[kids[i]];
                if (!c.is_leaf() && c.half_area() > best_area) {
                    best = i;
                    best_area = c.half_area();
                }
            }
            if (best < 0)
                break;
            const Bvh2Node& opened = b_.nodes[kids[best]];
            kids[best] = opened.first;
            kids[count++] = opened.first + 1;
        }
        const std::uint32_t index = static_cast<std::uint32_t>(out_->nodes.size());
        out_->nodes.emplace_back();
        Bvh8Node node;
        for (int i = 0; i < 8; ++i) {
            node.lo(0, i) = node.lo(1, i) = node.lo(2, i) = std::numeric_limits<float>::infinity();
            node.hi(0, i) = node.hi(1, i) = node.hi(2, i) = -std::numeric_limits<float>::infinity();
            node.child[i] = NodeRef{};
        }
        for (int i = 0; i < count; ++i) {
            const Bvh2Node& c = b_.nodes[kids[i]];
            node.lo(0, i) = c.lo[0];
            node.lo(1, i) = c.lo[1];
            node.lo(2, i) = c.lo[2];
            node.hi(0, i) = c.hi[0];
            node.hi(1, i) = c.hi[1];
            node.hi(2, i) = c.hi[2];
            node.child[i] = c.is_leaf() ? make_leaf(c) : make_inner(kids[i]);
        }
        out_->nodes[index] = node;
        return NodeRef::inner(index);
    }

    Bvh2& b_;
    const TriangleMesh& mesh_;
    const int max_children_;
    WideBvh* out_ = nullptr;
    std::uint32_t next_packet_ = 0;
    LargeVector<Leaf> leaves_;
};

} // namespace

WideBvh collapse_to_bvh8(Bvh2&& bvh2, const TriangleMesh& mesh, std::size_t max_children) {
    return Collapser(bvh2, mesh, max_children).run();
}

} // namespace tritrace::detail
