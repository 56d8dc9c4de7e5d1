// SPDX-License-Identifier: MIT
// Binned SAH (Wald, "On fast Construction of SAH-based Bounding Volume Hierarchies", 2007):
// top-down, splitting each node at the best of K bin boundaries on each axis, recursing in
// parallel on large subtrees and binning in parallel on very large nodes.
#include "sah_builder.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <mutex>

namespace tritrace::detail {

namespace {

constexpr int kMaxBins = 64;
constexpr std::size_t kParallelRecursion = 4096;  // smaller subtrees are built by one task
constexpr std::size_t kParallelBinning = 1 << 16; // larger nodes are binned by several tasks
// Below this depth the SAH decides; deeper (adversarial inputs) the range is simply halved,
// which bounds the depth by kSahDepth + log2(n) and so the traversal stack.
constexpr int kSahDepth = 64;

struct Box3 { // a min/max box on plain floats: cheaper to extend than Aabb's Vec3 operators
    float lo[3] = {kInfF, kInfF, kInfF};
    float hi[3] = {-kInfF, -kInfF, -kInfF};
    static constexpr float kInfF = std::numeric_limits<float>::infinity();

    void extend(const PrimRef& r) {
        for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], r.lo[k]);
            hi[k] = std::max(hi[k], r.hi[k]);
        }
    }
    void extend(const Box3& b) {
        for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], b.lo[k]);
            hi[k] = std::max(hi[k], b.hi[k]);
        }
    }
    void extend_point(int k, float c) {
        lo[k] = std::min(lo[k], c);
        hi[k] = std::max(hi[k], c);
    }
    float half_area() const {
        const float dx = hi[0] - lo[0], dy = hi[1] - lo[1], dz = hi[2] - lo[2];
        return dx < 0 ? 0.0f : dx * dy + dy * dz + dz * dx;
    }
    Aabb aabb() const { return Aabb{{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}}; }
};

struct Bins {
    Box3 box[3][kMaxBins];
    std::uint32_t count[3][kMaxBins] = {};

    void merge(const Bins& o, int bins) {
        for (int a = 0; a < 3; ++a)
            for (int i = 0; i < bins; ++i) {
                box[a][i].extend(o.box[a][i]);
                count[a][i] += o.count[a][i];
            }
    }
};

struct Split {
    int axis = -1;
    int bin = 0; // refs in bins [0, bin] go left
    float cost = std::numeric_limits<float>::infinity();
};

class Builder {
public:
    Builder(std::vector<PrimRef>& refs, const BvhBuildConfig& cfg)
        : refs_(refs)
        , cfg_(cfg)
        , bins_(cfg.quality == BuildQuality::Fast ? 8 : cfg.quality == BuildQuality::High ? 64 : 16)
        , max_leaf_(std::clamp<std::size_t>(cfg.max_leaf_size, 1, 16)) {}

    Bvh2 run() {
        Bvh2 out;
        if (refs_.empty())
            return out;
        out.nodes.resize(2 * refs_.size() - 1);
        nodes_ = out.nodes.data();
        next_node_ = 1;
        Box3 box, cbox;
        bounds(0, refs_.size(), box, cbox);
        build(0, 0, refs_.size(), box, cbox, 0);
        if (cancelled_)
            throw BuildCancelled();
        out.nodes.resize(next_node_.load());
        return out;
    }

private:
    void bounds(std::size_t b, std::size_t e, Box3& box, Box3& cbox) const {
        struct Acc {
            Box3 box, cbox;
        };
        auto one = [&](std::size_t i0, std::size_t i1, Acc acc) {
            for (std::size_t i = i0; i < i1; ++i) {
                acc.box.extend(refs_[i]);
                for (int k = 0; k < 3; ++k)
                    acc.cbox.extend_point(k, refs_[i].centroid2(k));
            }
            return acc;
        };
        Acc acc;
        if (e - b >= kParallelBinning)
            acc = tbb::parallel_reduce(
                tbb::blocked_range<std::size_t>(b, e, kParallelBinning / 4), Acc{},
                [&](const tbb::blocked_range<std::size_t>& r, Acc a) { return one(r.begin(), r.end(), a); },
                [](Acc x, const Acc& y) {
                    x.box.extend(y.box);
                    x.cbox.extend(y.cbox);
                    return x;
                });
        else
            acc = one(b, e, Acc{});
        box = acc.box;
        cbox = acc.cbox;
    }

    void make_leaf(std::uint32_t node, std::size_t b, std::size_t e, const Box3& box) {
        nodes_[node] = {box.aabb(), static_cast<std::uint32_t>(b), 0, static_cast<std::uint32_t>(e - b)};
        report(e - b);
    }

    void build(std::uint32_t node, std::size_t b, std::size_t e, const Box3& box, const Box3& cbox, int depth) {
        if (cancelled_.load(std::memory_order_relaxed))
            return;
        const std::size_t n = e - b;
        if (n <= 1) {
            make_leaf(node, b, e, box);
            return;
        }
        const Split split = depth < kSahDepth ? find_split(b, e, cbox) : Split{};
        const float leaf_cost = static_cast<float>(n);
        const float area = box.half_area();
        const float split_cost =
            cfg_.traversal_cost + (area > 0 ? split.cost / area : static_cast<float>(n));
        if (n <= max_leaf_ && (split.axis < 0 || leaf_cost <= split_cost)) {
            make_leaf(node, b, e, box);
            return;
        }
        std::size_t mid = split.axis < 0 ? b + n / 2 : partition(b, e, split, cbox);
        if (mid == b || mid == e) // all centroids in one bin (coincident triangles): halve the range
            mid = b + n / 2;

        Box3 lbox, lcbox, rbox, rcbox;
        bounds(b, mid, lbox, lcbox);
        bounds(mid, e, rbox, rcbox);
        const std::uint32_t left = next_node_.fetch_add(2);
        nodes_[node] = {box.aabb(), left, left + 1, 0};
        if (n >= kParallelRecursion)
            tbb::parallel_invoke([&] { build(left, b, mid, lbox, lcbox, depth + 1); },
                                 [&] { build(left + 1, mid, e, rbox, rcbox, depth + 1); });
        else {
            build(left, b, mid, lbox, lcbox, depth + 1);
            build(left + 1, mid, e, rbox, rcbox, depth + 1);
        }
    }

    int bin_of(const PrimRef& r, int axis, const Box3& cbox, float scale) const {
        const int i = static_cast<int>((r.centroid2(axis) - cbox.lo[axis]) * scale);
        return std::clamp(i, 0, bins_ - 1);
    }

    Split find_split(std::size_t b, std::size_t e, const Box3& cbox) const {
        float scale[3];
        for (int a = 0; a < 3; ++a) {
            const float ext = cbox.hi[a] - cbox.lo[a];
            scale[a] = ext > 0 ? static_cast<float>(bins_) * (1.0f - 1e-6f) / ext : 0.0f;
        }
        auto fill = [&](std::size_t i0, std::size_t i1, Bins& bins) {
            for (std::size_t i = i0; i < i1; ++i) {
                const PrimRef& r = refs_[i];
                for (int a = 0; a < 3; ++a) {
                    const int k = bin_of(r, a, cbox, scale[a]);
                    bins.box[a][k].extend(r);
                    ++bins.count[a][k];
                }
            }
        };
        Bins bins;
        if (e - b >= kParallelBinning) {
            bins = tbb::parallel_reduce(
                tbb::blocked_range<std::size_t>(b, e, kParallelBinning / 4), Bins{},
                [&](const tbb::blocked_range<std::size_t>& r, Bins acc) {
                    fill(r.begin(), r.end(), acc);
                    return acc;
                },
                [&](Bins x, const Bins& y) {
                    x.merge(y, bins_);
                    return x;
                });
        } else {
            fill(b, e, bins);
        }
        Split best;
        for (int a = 0; a < 3; ++a) {
            if (scale[a] == 0.0f)
                continue;
            float right_area[kMaxBins];
            Box3 acc;
            std::uint32_t right_count[kMaxBins];
            std::uint32_t cnt = 0;
            for (int i = bins_ - 1; i > 0; --i) {
                acc.extend(bins.box[a][i]);
                cnt += bins.count[a][i];
                right_area[i] = acc.half_area();
                right_count[i] = cnt;
            }
            Box3 left;
            std::uint32_t lcount = 0;
            for (int i = 0; i < bins_ - 1; ++i) {
                left.extend(bins.box[a][i]);
                lcount += bins.count[a][i];
                if (lcount == 0 || right_count[i + 1] == 0)
                    continue;
                const float cost = left.half_area() * static_cast<float>(lcount) +
                                   right_area[i + 1] * static_cast<float>(right_count[i + 1]);
                if (cost < best.cost)
                    best = {a, i, cost};
            }
        }
        return best;
    }

    std::size_t partition(std::size_t b, std::size_t e, const Split& s, const Box3& cbox) {
        const float ext = cbox.hi[s.axis] - cbox.lo[s.axis];
        const float scale = static_cast<float>(bins_) * (1.0f - 1e-6f) / ext;
        auto it = std::partition(refs_.begin() + static_cast<std::ptrdiff_t>(b),
                                 refs_.begin() + static_cast<std::ptrdiff_t>(e),
                                 [&](const PrimRef& r) { return bin_of(r, s.axis, cbox, scale) <= s.bin; });
        return static_cast<std::size_t>(it - refs_.begin());
    }

    void report(std::size_t placed) {
        if (!cfg_.progress)
            return;
        const std::size_t before = placed_.fetch_add(placed);
        const std::size_t total = refs_.size();
        // About a hundred calls per build, one thread at a time.
        const std::size_t step = std::max<std::size_t>(total / 100, 1);
        if ((before + placed) / step == before / step && before + placed != total)
            return;
        std::lock_guard lock(progress_mutex_);
        if (!cfg_.progress(static_cast<float>(before + placed) / static_cast<float>(total)))
            cancelled_ = true;
    }

    std::vector<PrimRef>& refs_;
    const BvhBuildConfig& cfg_;
    const int bins_;
    const std::size_t max_leaf_;
    Bvh2Node* nodes_ = nullptr;
    std::atomic<std::uint32_t> next_node_{0};
    std::atomic<std::size_t> placed_{0};
    std::atomic<bool> cancelled_{false};
    std::mutex progress_mutex_;
};

} // namespace

Bvh2 build_sah_bvh2(std::vector<PrimRef>& refs, const BvhBuildConfig& config) {
    return Builder(refs, config).run();
}

} // namespace tritrace::detail
