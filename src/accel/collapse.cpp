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
        // The top kTopLevels levels of wide nodes are made here; each inner child below them is
        // a task. Tasks are counted in parallel (wide nodes, leaves, packets), their runs placed
        // one after another behind the top's, and made in parallel straight into place: the
        // layout depends only on the tree (every parent before its children), not on threads.
        // (Made serially, the wide nodes took half the collapse: 18-70 ms on the 2M-triangle
        // terrain, whose whole collapse now takes 43 instead of 53-75 ms.)
        std::vector<Bvh8Node> top_nodes;
        std::vector<Leaf> top_leaves;
        Cursor top;
        out.root = make<Mode::Top>(0, top, &top_nodes, &top_leaves, 0);
        std::vector<Cursor> base(tasks_.size() + 1);
        base[0] = top;
        tbb::parallel_for(std::size_t(0), tasks_.size(), [&](std::size_t t) {
            Cursor c;
            make<Mode::Count>(tasks_[t].bvh2, c, nullptr, nullptr, 0);
            base[t + 1] = c;
        });
        for (std::size_t t = 1; t <= tasks_.size(); ++t) { // sizes into starts
            base[t].node += base[t - 1].node;
            base[t].leaf += base[t - 1].leaf;
            base[t].packet += base[t - 1].packet;
        }
        const Cursor total = base.back();
        if (total.packet > NodeRef::kMaxFirstPacket || total.node > NodeRef::kMaxNodes)
            throw std::length_error("BVH: too many triangles for the node encoding");
        // Fresh pages are a large part of the build time (in a VM, up to 5 ms per 2 MiB page
        // on first touch): the arrays are sized once, in huge pages. (The nodes' constructors
        // touch theirs here; the leaves' and packets' are first touched by the tasks filling
        // them. Bvh::build freed the references already: the tree keeps the ids.)
        out.nodes.resize(total.node);
        leaves_.resize(total.leaf);
        std::copy(top_nodes.begin(), top_nodes.end(), out.nodes.begin());
        std::copy(top_leaves.begin(), top_leaves.end(), leaves_.begin());
        tbb::parallel_for(std::size_t(0), tasks_.size(), [&](std::size_t t) {
            Cursor c = base[t];
            const NodeRef ref = make<Mode::Write>(tasks_[t].bvh2, c, nullptr, nullptr, 0);
            out.nodes[tasks_[t].parent].child[tasks_[t].slot] = ref;
        });
        // The binary tree goes back to the allocator before the packets (the largest array) are
        // allocated, which may then reuse its pages.
        LargeVector<Bvh2Node>().swap(b_.nodes); // (clear() would keep the memory)
        out.packets.resize(total.packet);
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
    /// Where the next wide node, leaf and packet go (or, counting, how many there are).
    struct Cursor {
        std::uint32_t node = 0, leaf = 0, packet = 0;
    };
    /// A subtree made by one task: binary node `bvh2`, the child `slot` of top node `parent`.
    struct Task {
        std::uint32_t bvh2, parent;
        int slot;
    };
    /// Wide levels made before the tasks: up to 8^2 = 64 subtrees, enough to balance the
    /// threads of one machine.
    static constexpr int kTopLevels = 2;

    /// Top: the first kTopLevels levels, into top_nodes and top_leaves, queuing the inner
    /// children below as tasks (their references are set when they are made). Count: only
    /// advances `at`. Write: into out_'s nodes and leaves_ at `at`.
    enum class Mode { Top, Count, Write };

    template <Mode M>
    NodeRef make(std::uint32_t bvh2_index, Cursor& at, std::vector<Bvh8Node>* top_nodes,
                 std::vector<Leaf>* top_leaves, int level) {
        const Bvh2Node& n = b_.nodes[bvh2_index];
        if (n.is_leaf()) {
            const std::uint32_t count = (n.count + 3) / 4;
            const NodeRef ref = NodeRef::leaf(at.packet, count);
            if constexpr (M == Mode::Top)
                top_leaves->push_back({at.packet, n.first, n.count});
            else if constexpr (M == Mode::Write)
                leaves_[at.leaf] = {at.packet, n.first, n.count};
            at.packet += count;
            ++at.leaf;
            return ref;
        }
        // Open the largest inner child until all slots are used or only leaves remain.
        std::uint32_t kids[8] = {n.first, n.first + 1};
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
        const std::uint32_t index = at.node++;
        if constexpr (M == Mode::Count) {
            for (int i = 0; i < count; ++i)
                make<M>(kids[i], at, nullptr, nullptr, level + 1);
            return NodeRef::inner(index);
        } else {
            Bvh8Node node;
            for (int i = 0; i < 8; ++i) {
                node.lo(0, i) = node.lo(1, i) = node.lo(2, i) =
                    std::numeric_limits<float>::infinity();
                node.hi(0, i) = node.hi(1, i) = node.hi(2, i) =
                    -std::numeric_limits<float>::infinity();
                node.child[i] = NodeRef{};
            }
            if constexpr (M == Mode::Top)
                top_nodes->emplace_back();
            for (int i = 0; i < count; ++i) {
                const Bvh2Node& c = b_.nodes[kids[i]];
                node.lo(0, i) = c.lo[0];
                node.lo(1, i) = c.lo[1];
                node.lo(2, i) = c.lo[2];
                node.hi(0, i) = c.hi[0];
                node.hi(1, i) = c.hi[1];
                node.hi(2, i) = c.hi[2];
                if (M == Mode::Top && !c.is_leaf() && level + 1 >= kTopLevels)
                    tasks_.push_back({kids[i], index, i}); // made later, into this slot
                else
                    node.child[i] = make<M>(kids[i], at, top_nodes, top_leaves, level + 1);
            }
            if constexpr (M == Mode::Top)
                (*top_nodes)[index] = node;
            else
                out_->nodes[index] = node;
            return NodeRef::inner(index);
        }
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

    Bvh2& b_;
    const TriangleMesh& mesh_;
    const int max_children_;
    WideBvh* out_ = nullptr;
    std::vector<Task> tasks_;
    LargeVector<Leaf> leaves_;
};

} // namespace

WideBvh collapse_to_bvh8(Bvh2&& bvh2, const TriangleMesh& mesh, std::size_t max_children) {
    return Collapser(bvh2, mesh, max_children).run();
}

} // namespace tritrace::detail
