// SPDX-License-Identifier: MIT
// BVH2 -> BVH8 collapse and leaf packing.
#include "collapse.h"

#include <tritrace/core/assert.h>
#include <tritrace/geometry/hit.h>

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
    Collapser(const Bvh2& b, const std::vector<PrimRef>& refs, const TriangleMesh& mesh)
        : b_(b)
        , refs_(refs)
        , mesh_(mesh) {}

    WideBvh run() {
        WideBvh out;
        out_ = &out;
        if (b_.nodes.empty())
            return out;
        out.nodes.reserve(b_.nodes.size() / 4 + 1);
        out.packets.reserve(refs_.size() / 3 + 1);
        out.root = b_.nodes[0].is_leaf() ? make_leaf(b_.nodes[0]) : make_inner(0);
        return out;
    }

private:
    NodeRef make_leaf(const Bvh2Node& n) {
        const std::uint32_t first = static_cast<std::uint32_t>(out_->packets.size());
        const std::uint32_t count = (n.count + 3) / 4;
        if (first + count > NodeRef::kMaxFirstPacket)
            throw std::length_error("BVH: too many triangles for the node encoding");
        for (std::uint32_t k = 0; k < count; ++k) {
            TriPacket4 pk;
            for (int lane = 0; lane < 4; ++lane) {
                const std::uint32_t i = 4 * k + static_cast<std::uint32_t>(lane);
                if (i < n.count)
                    set_packet_lane(pk, lane, refs_[n.first + i].id, mesh_);
                else
                    clear_packet_lane(pk, lane);
            }
            out_->packets.push_back(pk);
        }
        return NodeRef::leaf(first, count);
    }

    NodeRef make_inner(std::uint32_t bvh2_index) {
        // Open the largest inner child until all 8 slots are used or only leaves remain.
        std::uint32_t kids[8] = {b_.nodes[bvh2_index].first, b_.nodes[bvh2_index].second};
        int count = 2;
        while (count < 8) {
            int best = -1;
            float best_area = -1;
            for (int i = 0; i < count; ++i) {
                const Bvh2Node& c = b_.nodes[kids[i]];
                if (!c.is_leaf() && c.box.half_area() > best_area) {
                    best = i;
                    best_area = c.box.half_area();
                }
            }
            if (best < 0)
                break;
            const Bvh2Node& opened = b_.nodes[kids[best]];
            kids[best] = opened.first;
            kids[count++] = opened.second;
        }
        const std::uint32_t index = static_cast<std::uint32_t>(out_->nodes.size());
        out_->nodes.emplace_back();
        Bvh8Node node;
        for (int i = 0; i < 8; ++i) {
            node.lo_x[i] = node.lo_y[i] = node.lo_z[i] = std::numeric_limits<float>::infinity();
            node.hi_x[i] = node.hi_y[i] = node.hi_z[i] = -std::numeric_limits<float>::infinity();
            node.child[i] = NodeRef{};
        }
        for (int i = 0; i < count; ++i) {
            const Bvh2Node& c = b_.nodes[kids[i]];
            node.lo_x[i] = c.box.lo.x;
            node.lo_y[i] = c.box.lo.y;
            node.lo_z[i] = c.box.lo.z;
            node.hi_x[i] = c.box.hi.x;
            node.hi_y[i] = c.box.hi.y;
            node.hi_z[i] = c.box.hi.z;
            node.child[i] = c.is_leaf() ? make_leaf(c) : make_inner(kids[i]);
        }
        out_->nodes[index] = node;
        return NodeRef::inner(index);
    }

    const Bvh2& b_;
    const std::vector<PrimRef>& refs_;
    const TriangleMesh& mesh_;
    WideBvh* out_ = nullptr;
};

} // namespace

WideBvh collapse_to_bvh8(const Bvh2& bvh2, const std::vector<PrimRef>& refs, const TriangleMesh& mesh) {
    return Collapser(bvh2, refs, mesh).run();
}

} // namespace tritrace::detail
