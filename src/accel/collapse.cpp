// SPDX-License-Identifier: MIT
// BVH2 -> BVH8 collapse and leaf packing.
#include "collapse.h"

#include <tritrace/core/assert.h>
#include <tritrace/geometry/hit.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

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
        plan_.resize(b_.nodes.size()); // (not cleared: only the nodes reached are set)
        solve(0, 0);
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
        std::uint32_t kids[8];
        int count = 0;
        const int k = static_cast<int>((plan_[bvh2_index] >> 24) & 7u);
        roots(n.first, k, kids, count);
        roots(n.first + 1, max_children_ - k, kids, count);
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

    /// Least SAH costs of a subtree as at most 1..8 children of one wide node.
    struct Costs {
        float s[8];
    };
    /// The choices behind them, 3 bits each: bits 3(j-1).. the slots that subtree i, given j
    /// slots, gives its left child (0: the subtree is one child); bits 24..26 the same for
    /// subtree i as a wide node of max_children_ slots.
    static unsigned split_of(std::uint32_t plan, int j) { return (plan >> (3 * (j - 1))) & 7u; }

    /// The collapse's plan: which BVH2 nodes become the children of each wide node, so that
    /// the tree's SAH cost (node and packet tests; BvhStats::sah_cost) is least, by dynamic
    /// programming over the binary tree (Ylitie, Karras and Laine 2017, "Efficient Incoherent
    /// Ray Traversal on GPUs Through Compressed Wide BVHs", without their leaf merging).
    Costs solve(std::uint32_t i, int depth) {
        const Bvh2Node& n = b_.nodes[i];
        const int m = max_children_;
        if (m < 2 || m > 8)
            __builtin_unreachable(); // (clamped by the constructor)
        Costs c;
        if (n.is_leaf()) {
            for (int j = 0; j < 8; ++j)
                c.s[j] = n.half_area() * static_cast<float>((n.count + 3) / 4);
            plan_[i] = 0;
            return c;
        }
        Costs l, r;
        if (depth < 8)
            tbb::parallel_invoke([&] { l = solve(n.first, depth + 1); },
                                 [&] { r = solve(n.first + 1, depth + 1); });
        else {
            l = solve(n.first, depth + 1);
            r = solve(n.first + 1, depth + 1);
        }
        float dist[9];
        unsigned arg[9];
        for (int j = 2; j <= m; ++j) {
            dist[j] = std::numeric_limits<float>::infinity();
            arg[j] = 1;
            for (int k = 1; k < j; ++k) {
                const float cost = l.s[k - 1] + r.s[j - k - 1];
                if (cost < dist[j]) {
                    dist[j] = cost;
                    arg[j] = static_cast<unsigned>(k);
                }
            }
        }
        std::uint32_t plan = arg[m] << 24;
        c.s[0] = n.half_area() + dist[m];
        unsigned last = 0;
        for (int j = 2; j <= 8; ++j) {
            if (j <= m && dist[j] < c.s[j - 2]) {
                c.s[j - 1] = dist[j];
                last = arg[j];
            } else {
                c.s[j - 1] = c.s[j - 2];
            }
            plan |= last << (3 * (j - 1));
        }
        plan_[i] = plan;
        return c;
    }
    /// Appends the BVH2 nodes that subtree i becomes as j children of one wide node.
    void roots(std::uint32_t i, int j, std::uint32_t* out, int& count) const {
        const unsigned k = split_of(plan_[i], j);
        if (k == 0) {
            out[count++] = i;
            return;
        }
        const Bvh2Node& n = b_.nodes[i];
        roots(n.first, static_cast<int>(k), out, count);
        roots(n.first + 1, j - static_cast<int>(k), out, count);
    }

    Bvh2& b_;
    LargeVector<std::uint32_t> plan_; ///< solve()'s choices, per BVH2 node reached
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
