// SPDX-License-Identifier: MIT
// node_width's 16-wide trees (compiled for AVX-512F; called only where the CPU has it). A
// 16-wide node is made from an 8-wide node by opening its children with the largest surface
// area, an inner child's children replacing it, while they fit in 16 slots: the same greedy rule
// as the library's collapse from the binary tree, in steps of up to 8 children.
#include "node_width_walk.h"

#include <algorithm>
#include <limits>
#include <vector>

// GCC 12's AVX-512 intrinsics trip -Wmaybe-uninitialized (GCC bug 105593), as in
// src/accel/traverse_avx512.cpp; the values are always defined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace tritrace::bench {

namespace {

/// Sixteen children: bounds[32 * axis + i] child i's lower bound, bounds[32 * axis + 16 + i] its
/// upper (unused slots: +inf / -inf). 448 bytes.
struct alignas(64) Bvh16Node {
    float bounds[96];
    NodeRef child[16];
};
static_assert(sizeof(Bvh16Node) == 448);

using Boxes16 = Boxes<Bvh16Node, 16>;

float half_area(const Bvh8Node& n, int i) {
    const float dx = n.hi(0, i) - n.lo(0, i), dy = n.hi(1, i) - n.lo(1, i),
                dz = n.hi(2, i) - n.lo(2, i);
    return dx * dy + dy * dz + dz * dx;
}

class Widener {
public:
    explicit Widener(const Bvh& b)
        : b_(b) {}

    std::vector<Bvh16Node> run(NodeRef& root) {
        if (!root.empty() && !root.is_leaf())
            root = NodeRef::inner(make(root.node()));
        return std::move(out_);
    }

private:
    struct Slot {
        const Bvh8Node* parent;
        int i;
    };

    std::uint32_t make(std::uint32_t node8) {
        std::vector<Slot> slots;
        auto add_children = [&](const Bvh8Node& n) {
            for (int i = 0; i < 8; ++i)
                if (!n.child[i].empty())
                    slots.push_back({&n, i});
        };
        add_children(b_.nodes()[node8]);
        for (;;) { // open the largest inner child whose children still fit
            int best = -1;
            float best_area = -1;
            for (std::size_t j = 0; j < slots.size(); ++j) {
                const NodeRef c = slots[j].parent->child[slots[j].i];
                if (c.is_leaf())
                    continue;
                int kids = 0;
                for (const NodeRef g : b_.nodes()[c.node()].child)
                    kids += !g.empty();
                const float area = half_area(*slots[j].parent, slots[j].i);
                if (slots.size() - 1 + kids <= 16 && area > best_area) {
                    best = static_cast<int>(j);
                    best_area = area;
                }
            }
            if (best < 0)
                break;
            const Bvh8Node& opened = b_.nodes()[slots[best].parent->child[slots[best].i].node()];
            slots.erase(slots.begin() + best);
            add_children(opened);
        }
        const auto index = static_cast<std::uint32_t>(out_.size());
        out_.emplace_back();
        Bvh16Node node;
        constexpr float inf = std::numeric_limits<float>::infinity();
        for (int i = 0; i < 16; ++i) {
            for (int k = 0; k < 3; ++k) {
                node.bounds[32 * k + i] = inf;
                node.bounds[32 * k + 16 + i] = -inf;
            }
            node.child[i] = NodeRef{};
        }
        for (std::size_t j = 0; j < slots.size(); ++j) {
            const Bvh8Node& p = *slots[j].parent;
            for (int k = 0; k < 3; ++k) {
                node.bounds[32 * k + j] = p.lo(k, slots[j].i);
                node.bounds[32 * k + 16 + j] = p.hi(k, slots[j].i);
            }
            const NodeRef c = p.child[slots[j].i];
            node.child[j] = c.is_leaf() ? c : NodeRef::inner(make(c.node()));
        }
        out_[index] = node;
        return index;
    }

    const Bvh& b_;
    std::vector<Bvh16Node> out_;
};

} // namespace

struct Wide16 {
    std::vector<Bvh16Node> nodes;
    NodeRef root;
};

std::shared_ptr<const Wide16> make_16_wide(const Bvh& bvh8) {
    auto w = std::make_shared<Wide16>();
    w->root = bvh8.root();
    w->nodes = Widener(bvh8).run(w->root);
    return w;
}

std::size_t node_bytes(const Wide16& w) {
    return w.nodes.size() * sizeof(Bvh16Node);
}

Hit trace_16(const Wide16& w, const Bvh& bvh8, const Ray& ray, Query q, Counts* counts) {
    return walk_query<Boxes16>(w.nodes.data(), PacketLeaves{bvh8.packets().data()}, w.root, ray, q,
                               counts);
}

} // namespace tritrace::bench
