// SPDX-License-Identifier: MIT
// Binned SAH (Wald, "On fast Construction of SAH-based Bounding Volume Hierarchies", 2007):
// top-down, splitting each node at the best of K bin boundaries on each axis, recursing in
// parallel on large subtrees and binning in parallel on very large nodes.
#include "sah_builder.h"

#include <tritrace/accel/bvh.h>
#include <tritrace/core/assert.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(TT_HAVE_X86_SIMD)
#include <immintrin.h>
#endif
#include <atomic>
#include <mutex>
#include <vector>

namespace tritrace::detail {

namespace {

constexpr int kMaxBins = 64;
constexpr std::size_t kParallelRecursion = 4096;  // smaller subtrees are built by one task
constexpr std::size_t kParallelBinning = 1 << 16; // larger nodes are binned by several tasks
// Larger nodes are partitioned by several tasks, in this many blocks (a fixed number, so the
// result does not depend on the threads).
constexpr std::size_t kParallelPartition = 1 << 18;
constexpr std::size_t kPartitionBlocks = 16;
// Medium and fast builds choose the splits of nodes of kSampleMinRefs+ references from every
// kSampleStride-th one: a sample of a thousand or more chooses planes as good as the whole
// (SAH cost of the benchmark scenes' trees within 0.1%, some lower) and binning, the builder's
// costliest loop, does a quarter of the work there. The children's boxes are still exact (the
// partition computes them).
constexpr std::size_t kSampleStride = 4;
constexpr std::size_t kSampleMinRefs = 1 << 12;
// Below this depth the SAH decides; deeper (adversarial inputs) the range is simply halved,
// which bounds the depth by kSahDepth + log2(n) and so the traversal stack.
constexpr int kSahDepth = 64;
// Spatial splits (BuildQuality::High): bins per axis, the extra references allowed (a fraction
// of the triangles), and SBVH's alpha: a spatial split is searched only where the best object
// split's children overlap by more than this fraction of the root's area.
constexpr int kSpatialBins = 32;
constexpr double kSpatialBudget = 0.25;
constexpr float kSpatialAlpha = 1e-5f;
constexpr std::size_t kSpatialMinRefs = 16; // smaller nodes: object splits only (measured)
// Medium builds split subtrees of at most kSweepMaxRefs references by a full SAH sweep: every
// partition of the references sorted by centroid on each axis, where the 4-8 bins of such
// nodes see a few. Leaves fill their 4-triangle packets better (0-4% fewer packets), and single
// rays ran 0..+3% faster on the seven benchmark scenes (the soup +3%, the bunny +1.5..3%, the
// sphereflake +1.6..1.8% on camera and diffuse rays), batches 0..+3.8%, for builds 1.5-5%
// longer. With 32, the soup gained 5% but the engine lost 1.3-2.6% and builds took 4-8.5%
// longer.
constexpr std::size_t kSweepMaxRefs = 16;
static_assert(kSweepMaxRefs <= 32, "the sweep's keys hold the index in 5 bits");

/// A box as two 4-float vectors (the 4th lane unused), matching PrimRef's two halves so one SSE
/// min and one max extend it. Portable loops where SSE2 is not available.
/// Trivially constructible (bin arrays are big and mostly unused): start from Box4::empty().
struct alignas(16) Box4 {
    float lo[4];
    float hi[4];
    static constexpr float kInf = std::numeric_limits<float>::infinity();

    static Box4 empty() { return {{kInf, kInf, kInf, kInf}, {-kInf, -kInf, -kInf, -kInf}}; }

    void extend(const float* l, const float* h) {
#if defined(__SSE2__)
        _mm_store_ps(lo, _mm_min_ps(_mm_load_ps(lo), _mm_loadu_ps(l)));
        _mm_store_ps(hi, _mm_max_ps(_mm_load_ps(hi), _mm_loadu_ps(h)));
#else
        for (int k = 0; k < 4; ++k) {
            lo[k] = std::min(lo[k], l[k]);
            hi[k] = std::max(hi[k], h[k]);
        }
#endif
    }
    void extend(const PrimRef& r) {
        extend(r.lo, r.hi);
    } // lane 3 (id, pad) is ignored
    void extend(const Box4& b) {
        extend(b.lo, b.hi);
    }
    /// The centroid (doubled, as PrimRef::centroid2) as a degenerate box.
    void extend_centroid(const PrimRef& r) {
#if defined(__SSE2__) // in registers: a float[4] on the stack stalls its reload
        const __m128 c = _mm_add_ps(_mm_loadu_ps(r.lo), _mm_loadu_ps(r.hi));
        _mm_store_ps(lo, _mm_min_ps(_mm_load_ps(lo), c));
        _mm_store_ps(hi, _mm_max_ps(_mm_load_ps(hi), c));
#else
        float c[4] = {r.lo[0] + r.hi[0], r.lo[1] + r.hi[1], r.lo[2] + r.hi[2], 0};
        extend(c, c);
#endif
    }
    float half_area() const {
        const float dx = hi[0] - lo[0], dy = hi[1] - lo[1], dz = hi[2] - lo[2];
        return dx < 0 ? 0.0f : dx * dy + dy * dz + dz * dx;
    }
    void store(Bvh2Node& n) const {
        for (int k = 0; k < 3; ++k) {
            n.lo[k] = lo[k];
            n.hi[k] = hi[k];
        }
    }
};

/// The box of the part of triangle `r.id` of `mesh` with lo <= x_a <= hi, within r's box: the
/// corners and edge crossings inside the slab, widened by 2^-20 of their magnitude against
/// the rounding of the crossings (the slab's own planes are exact). Empty when nothing is
/// left.
Box4 clip_triangle(const TriangleMesh& mesh, const PrimRef& r, int a, float lo, float hi) {
    const auto v = mesh.corners(r.id);
    Box4 out = Box4::empty();
    auto add = [&](const Vec3& p) {
        const float c[4] = {p.x, p.y, p.z, 0};
        out.extend(c, c);
    };
    for (int i = 0; i < 3; ++i) {
        const Vec3 p = v[i], q = v[(i + 1) % 3];
        if (p[a] >= lo && p[a] <= hi)
            add(p);
        for (const float plane : {lo, hi}) {
            if ((p[a] < plane) == (q[a] < plane) || p[a] == q[a])
                continue;
            const float t = (plane - p[a]) / (q[a] - p[a]);
            Vec3 c = p + (q - p) * t;
            c[a] = plane;
            add(c);
        }
    }
    if (out.lo[0] > out.hi[0])
        return out;
    for (int k = 0; k < 3; ++k) {
        const float m = std::max(std::fabs(out.lo[k]), std::fabs(out.hi[k]));
        const float pad = m * (1.0f / (1 << 20)) + std::numeric_limits<float>::min();
        out.lo[k] = std::max(out.lo[k] - pad, r.lo[k]);
        out.hi[k] = std::min(out.hi[k] + pad, r.hi[k]);
    }
    out.lo[a] = std::max(out.lo[a], lo);
    out.hi[a] = std::min(out.hi[a], hi);
    if (out.lo[0] > out.hi[0] || out.lo[1] > out.hi[1] || out.lo[2] > out.hi[2])
        return Box4::empty();
    return out;
}

/// `r` (its triangle) with the box of a clipped part of it.
PrimRef with_clipped_box(const PrimRef& r, const Box4& box) {
    PrimRef out = r;
    for (int k = 0; k < 3; ++k) {
        out.lo[k] = box.lo[k];
        out.hi[k] = box.hi[k];
    }
    return out;
}

/// Object bins per axis. A bin's box is kept as (-lo, hi), 8 floats, so one max (a 256-bit one
/// with AVX2) extends it; lanes 3 and 7 are unused.
struct Bins {
    alignas(32) float box[3][kMaxBins][8];
    std::uint32_t count[3][kMaxBins];

    explicit Bins(int bins) {
        for (int a = 0; a < 3; ++a)
            for (int i = 0; i < bins; ++i) {
                for (float& v : box[a][i])
                    v = -Box4::kInf;
                count[a][i] = 0;
            }
    }
    Box4 bin_box(int a, int i) const {
        Box4 out;
        for (int k = 0; k < 4; ++k) {
            out.lo[k] = -box[a][i][k];
            out.hi[k] = box[a][i][4 + k];
        }
        return out;
    }
    void merge(const Bins& o, int bins) {
        for (int a = 0; a < 3; ++a)
            for (int i = 0; i < bins; ++i) {
                for (int k = 0; k < 8; ++k)
                    box[a][i][k] = std::max(box[a][i][k], o.box[a][i][k]);
                count[a][i] += o.count[a][i];
            }
    }
};

struct Split {
    int axis = -1;
    int bin = 0; // refs in bins [0, bin] go left
    float cost = std::numeric_limits<float>::infinity();
    Box4 left = Box4::empty(), right = Box4::empty(); // exact bounds of both sides, from the bins
};

/// Maps a doubled centroid to its bin on each axis; the same arithmetic for binning and
/// partitioning, so both agree on every primitive. The float is clamped to [0, last] before it
/// is truncated, so out-of-range values never reach the integer conversion.
struct Binner {
    alignas(16) float origin[4];
    alignas(16) float scale[4];
    float last_f;
    int last;

    int count() const { return last + 1; }

    Binner(const Box4& cbox, int bins)
        : last_f(static_cast<float>(bins - 1))
        , last(bins - 1) {
        for (int a = 0; a < 3; ++a) {
            const float ext = cbox.hi[a] - cbox.lo[a];
            origin[a] = cbox.lo[a];
            scale[a] = ext > 0 ? static_cast<float>(bins) * (1.0f - 1e-6f) / ext : 0.0f;
        }
        origin[3] = scale[3] = 0;
    }
    float position(const PrimRef& r, int a) const {
        return (r.centroid2(a) - origin[a]) * scale[a];
    }
    int bin(const PrimRef& r, int a) const {
        const float f = position(r, a);
        return static_cast<int>(f > 0 ? (f < last_f ? f : last_f) : 0.0f);
    }
    /// The bins of all three axes at once.
    void bins3(const PrimRef& r, int out[4]) const {
#if defined(__SSE2__)
        const __m128 c = _mm_add_ps(_mm_loadu_ps(r.lo), _mm_loadu_ps(r.hi));
        __m128 f = _mm_mul_ps(_mm_sub_ps(c, _mm_load_ps(origin)), _mm_load_ps(scale));
        f = _mm_min_ps(_mm_max_ps(f, _mm_setzero_ps()), _mm_set1_ps(last_f));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm_cvttps_epi32(f));
#else
        for (int a = 0; a < 3; ++a)
            out[a] = bin(r, a);
#endif
    }
    /// bin(r, a) <= k, without the conversion: for k < last the two are the same test.
    bool left_of(const PrimRef& r, int a, float k_plus_1) const {
        return position(r, a) < k_plus_1;
    }
};

/// Bins refs[i0], refs[i0 + stride], ... below i1, alternately into `even` and `odd` (which
/// may be the same set). Two sets help because neighbouring references mostly fall into the
/// same bins, and one set chains every update through the previous one's store.
/// Portable and SSE2 code; bin_refs_avx2 below does the same with one 256-bit max per bin.
void bin_refs_base(const PrimRef* refs, std::size_t i0, std::size_t i1, std::size_t stride,
                   const Binner& binner, Bins& even, Bins& odd) {
    auto add = [&](const PrimRef& r, Bins& bins) {
        int k[4];
        binner.bins3(r, k);
#if defined(__SSE2__)
        const __m128 sign = _mm_castsi128_ps(_mm_set_epi32(0, INT32_MIN, INT32_MIN, INT32_MIN));
        const __m128 lanes3 = _mm_castsi128_ps(_mm_set_epi32(0, -1, -1, -1));
        const __m128 nlo = _mm_xor_ps(_mm_and_ps(_mm_loadu_ps(r.lo), lanes3), sign);
        const __m128 hi = _mm_and_ps(_mm_loadu_ps(r.hi), lanes3);
        for (int a = 0; a < 3; ++a) {
            float* box = bins.box[a][k[a]];
            _mm_store_ps(box, _mm_max_ps(_mm_load_ps(box), nlo));
            _mm_store_ps(box + 4, _mm_max_ps(_mm_load_ps(box + 4), hi));
            ++bins.count[a][k[a]];
        }
#else
        for (int a = 0; a < 3; ++a) {
            float* box = bins.box[a][k[a]];
            for (int c = 0; c < 3; ++c) {
                box[c] = std::max(box[c], -r.lo[c]);
                box[4 + c] = std::max(box[4 + c], r.hi[c]);
            }
            ++bins.count[a][k[a]];
        }
#endif
    };
    std::size_t i = i0;
    for (; i + stride < i1; i += 2 * stride) {
        add(refs[i], even);
        add(refs[i + stride], odd);
    }
    if (i < i1)
        add(refs[i], even);
}

#if defined(TT_HAVE_X86_SIMD)
__attribute__((target("avx2"))) inline void add_avx2(const PrimRef& r, const Binner& binner,
                                                     Bins& bins) {
    int k[4];
    binner.bins3(r, k);
    // (lo, id, hi, pad) -> (-lo, 0, hi, 0): one max extends a bin's (-lo, hi).
    const __m256 sign =
        _mm256_castsi256_ps(_mm256_set_epi32(0, 0, 0, 0, 0, INT32_MIN, INT32_MIN, INT32_MIN));
    const __m256 lanes = _mm256_castsi256_ps(_mm256_set_epi32(0, -1, -1, -1, 0, -1, -1, -1));
    const __m256 p = _mm256_xor_ps(_mm256_and_ps(_mm256_loadu_ps(r.lo), lanes), sign);
    for (int a = 0; a < 3; ++a) {
        float* box = bins.box[a][k[a]];
        _mm256_store_ps(box, _mm256_max_ps(_mm256_load_ps(box), p));
        ++bins.count[a][k[a]];
    }
}

__attribute__((target("avx2"))) void bin_refs_avx2(const PrimRef* refs, std::size_t i0,
                                                   std::size_t i1, std::size_t stride,
                                                   const Binner& binner, Bins& even, Bins& odd) {
    std::size_t i = i0;
    for (; i + stride < i1; i += 2 * stride) {
        add_avx2(refs[i], binner, even);
        add_avx2(refs[i + stride], binner, odd);
    }
    if (i < i1)
        add_avx2(refs[i], binner, even);
}
#endif

#if defined(TT_HAVE_X86_SIMD)
/// bin_refs_avx2 over four sets in turn, for long ranges: each set's updates then wait on the
/// store of four references before, not two (the SAH phase 1-4% faster on the large scenes,
/// the same bins and tree).
__attribute__((target("avx2"))) void bin_refs4_avx2(const PrimRef* refs, std::size_t i0,
                                                    std::size_t i1, std::size_t stride,
                                                    const Binner& binner, Bins* sets[4]) {
    std::size_t i = i0;
    for (; i + 3 * stride < i1; i += 4 * stride) {
        add_avx2(refs[i], binner, *sets[0]);
        add_avx2(refs[i + stride], binner, *sets[1]);
        add_avx2(refs[i + 2 * stride], binner, *sets[2]);
        add_avx2(refs[i + 3 * stride], binner, *sets[3]);
    }
    for (; i < i1; i += stride)
        add_avx2(refs[i], binner, *sets[0]);
}
#endif

void bin_refs(bool avx2, const PrimRef* refs, std::size_t i0, std::size_t i1, std::size_t stride,
              const Binner& binner, Bins& even, Bins& odd) {
#if defined(TT_HAVE_X86_SIMD)
    if (avx2)
        return bin_refs_avx2(refs, i0, i1, stride, binner, even, odd);
#else
    (void)avx2;
#endif
    bin_refs_base(refs, i0, i1, stride, binner, even, odd);
}

class Builder {
public:
    Builder(LargeVector<PrimRef>& refs, const BvhBuildConfig& cfg, const TriangleMesh* mesh)
        : refs_(refs)
        , cfg_(cfg)
        , mesh_(cfg.quality == BuildQuality::High ? mesh : nullptr)
        , bins_(cfg.quality == BuildQuality::Fast   ? 8
                : cfg.quality == BuildQuality::High ? 64
                                                    : 16)
        , max_leaf_(std::clamp<std::size_t>(cfg.max_leaf_size, 1, 16))
        , simd_(cfg.simd && default_simd_path() != SimdPath::Scalar)
        // The bins are the same either way (max is exact): a question of speed, not of tree.
        , avx2_(simd_ && simd_path_supported(SimdPath::Avx2)) {}

    Bvh2 run() {
        Bvh2 out;
        if (refs_.empty())
            return out;
        const std::size_t n = refs_.size();
        total_ = n;
        // Spatial splits write their extra references into slack after each node's run.
        const std::size_t capacity =
            mesh_ ? n + static_cast<std::size_t>(kSpatialBudget * static_cast<double>(n)) : n;
        refs_.resize(capacity);
        out.nodes.resize(2 * capacity - 1); // default-initialised: no clearing
        node_slots_ = out.nodes.size();
        out.ids.resize(capacity);
        nodes_ = out.nodes.data();
        ids_ = out.ids.data();
        next_node_ = 1;
        Box4 box = Box4::empty(), cbox = Box4::empty();
        bounds(0, n, box, cbox);
        root_area_ = box.half_area();
        build(0, 0, n, capacity, box, cbox, 0, nullptr);
        if (cancelled_)
            throw BuildCancelled();
        out.leaves = leaves_.load();
        out.packets = packets_.load();
        out.inner = inner_.load();
        return out;
    }

    void bounds(std::size_t b, std::size_t e, Box4& box, Box4& cbox) const {
        struct Acc {
            Box4 box = Box4::empty(), cbox = Box4::empty();
        };
        auto one = [&](std::size_t i0, std::size_t i1, Acc acc) {
            for (std::size_t i = i0; i < i1; ++i) {
                acc.box.extend(refs_[i]);
                acc.cbox.extend_centroid(refs_[i]);
            }
            return acc;
        };
        Acc acc;
        if (e - b >= kParallelBinning)
            acc = tbb::parallel_reduce(
                tbb::blocked_range<std::size_t>(b, e, kParallelBinning / 4), Acc{},
                [&](const tbb::blocked_range<std::size_t>& r, Acc a) {
                    return one(r.begin(), r.end(), a);
                },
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

    /// The node slots of one subtree built by one task, and its counts. The task takes its
    /// slots from the shared counter a chunk at a time, within its budget (the most nodes its
    /// subtree can have), so its nodes are nearly contiguous, other threads write next to them
    /// only at the chunk edges (false sharing of cache lines had cost 12-20% of the SAH
    /// phase), the unused tail of the array is never touched, and it counts without atomics.
    struct Block {
        std::uint32_t next = 0, end = 0;
        std::size_t budget = 0; // slots not yet taken
        std::size_t leaves = 0, packets = 0, inner = 0;
    };
    static constexpr std::size_t kChunk = 512; // slots (16 KiB)

    /// Two adjacent node slots for the children of a node.
    std::uint32_t allocate_pair(Block* blk) {
        if (!blk) {
            const std::uint32_t left = next_node_.fetch_add(2);
            TT_ASSERT(left + 2 <= node_slots_);
            return left;
        }
        if (blk->next + 2 > blk->end) { // chunk sizes and the budget are even
            const std::size_t take = std::min(kChunk, blk->budget);
            TT_ASSERT(take >= 2);
            blk->budget -= take;
            blk->next = next_node_.fetch_add(static_cast<std::uint32_t>(take));
            blk->end = blk->next + static_cast<std::uint32_t>(take);
            TT_ASSERT(blk->end <= node_slots_);
        }
        const std::uint32_t left = blk->next;
        blk->next += 2;
        return left;
    }

    /// Makes `node` an inner node over `box`; returns the slot of its left child (the right
    /// one is the next).
    std::uint32_t make_inner(std::uint32_t node, const Box4& box, Block* blk) {
        const std::uint32_t left = allocate_pair(blk);
        Bvh2Node& out = nodes_[node];
        box.store(out);
        out.first = left;
        out.count = 0;
        if (blk)
            ++blk->inner;
        else
            inner_.fetch_add(1);
        return left;
    }

    void make_leaf(std::uint32_t node, std::size_t b, std::size_t e, const Box4& box, Block* blk) {
        Bvh2Node& out = nodes_[node];
        box.store(out);
        out.first = static_cast<std::uint32_t>(b);
        out.count = static_cast<std::uint32_t>(e - b);
        for (std::size_t i = b; i < e; ++i) // the leaf's run is final: keep its triangle ids
            ids_[i] = refs_[i].id;
        if (blk) {
            ++blk->leaves;
            blk->packets += (e - b + 3) / 4;
        } else {
            leaves_.fetch_add(1);
            packets_.fetch_add((e - b + 3) / 4);
        }
        report(e - b);
    }

    /// Leaves are tested 4 triangles at a time, so the SAH counts packets, not triangles
    /// (as Embree's "block size"): this fills the SIMD lanes and keeps leaves few.
    static float packets(std::size_t n) { return static_cast<float>((n + 3) / 4); }

    /// A node of n references needs no split search: at most one, or one packet's worth, where
    /// a leaf costs one packet test and any split at least the traversal cost.
    bool leaf_without_search(std::size_t n) const {
        return n <= 1 || (n <= 4 && n <= max_leaf_ && cfg_.traversal_cost >= 1.0f);
    }
    /// The SAH's choice: a leaf when n fits one and no split was found (`split` false) or the
    /// best split's cost (area * packets summed over its sides) is no lower than the leaf's.
    bool leaf_is_cheaper(std::size_t n, bool split, float cost, const Box4& box) const {
        const float area = box.half_area();
        const float split_cost = cfg_.traversal_cost + (area > 0 ? cost / area : packets(n));
        return n <= max_leaf_ && (!split || packets(n) <= split_cost);
    }

    /// Node `node` over refs [b, e), which may grow into [e, x) by spatial splits.
    void build(std::uint32_t node, std::size_t b, std::size_t e, std::size_t x, const Box4& box,
               const Box4& cbox, int depth, Block* blk) {
        if (cancelled_.load(std::memory_order_relaxed))
            return;
        if (!blk && e - b < kParallelRecursion && x - b >= 2) {
            // This task builds the whole subtree: it has at most 2 (x - b) - 1 nodes (x - b
            // references at most), this one included. The budgets of disjoint subtrees, and
            // the nodes above them, fit in the 2 capacity - 1 slots of the array.
            Block local;
            local.budget = 2 * (x - b) - 2;
            build(node, b, e, x, box, cbox, depth, &local);
            leaves_.fetch_add(local.leaves);
            packets_.fetch_add(local.packets);
            inner_.fetch_add(local.inner);
            return;
        }
        const std::size_t n = e - b;
        if (leaf_without_search(n)) {
            make_leaf(node, b, e, box, blk);
            return;
        }
        // Small subtrees of Medium builds: full sweeps (one task builds them, in blk; at most
        // kSweepMaxRefs - 1 levels more, so the depth cap still holds).
        if (blk && cfg_.quality == BuildQuality::Medium && n <= kSweepMaxRefs &&
            depth + static_cast<int>(kSweepMaxRefs) < kSahDepth) {
            build_small(node, b, e, box, blk);
            return;
        }
        // Small nodes get fewer bins: the sweep's fixed cost would otherwise dominate them.
        const int bins =
            static_cast<int>(std::clamp<std::size_t>(n / 2, 4, static_cast<std::size_t>(bins_)));
        const Binner binner(cbox, bins);
        const std::size_t stride = !mesh_ && n >= kSampleMinRefs ? kSampleStride : 1;
        const Split split = depth < kSahDepth ? find_split(b, e, binner, stride) : Split{};
        SpatialSplit spatial;
        if (mesh_ && depth < kSahDepth && x > e && n >= kSpatialMinRefs) {
            Box4 overlap = split.left; // SBVH's criterion
            for (int k = 0; k < 3; ++k) {
                overlap.lo[k] = std::max(overlap.lo[k], split.right.lo[k]);
                overlap.hi[k] = std::min(overlap.hi[k], split.right.hi[k]);
            }
            if (split.axis < 0 || overlap.half_area() > kSpatialAlpha * root_area_)
                spatial = find_spatial_split(b, e, box);
            if (spatial.axis >= 0 &&
                (!(spatial.cost < split.cost) || spatial.left + spatial.right > n + (x - e)))
                spatial.axis = -1; // not better, or no room for the extra references
        }
        const float best_cost = spatial.axis >= 0 ? spatial.cost : split.cost;
        if (leaf_is_cheaper(n, split.axis >= 0 || spatial.axis >= 0, best_cost, box)) {
            make_leaf(node, b, e, box, blk);
            return;
        }
        Box4 lbox = Box4::empty(), lcbox = Box4::empty(), rbox = Box4::empty(),
             rcbox = Box4::empty();
        std::size_t lb = b, le, rb, re, rx = x;
        if (spatial.axis >= 0 && spatial_partition(b, e, x, box, spatial, le, rb, re)) {
            bounds(lb, le, lbox, lcbox);
            bounds(rb, re, rbox, rcbox);
        } else {
            std::size_t mid = b;
            if (split.axis >= 0)
                mid = stride == 1 ? partition(b, e, split, binner, lcbox, rcbox)
                      : n >= kParallelPartition
                          ? parallel_partition(b, e, split, binner, lcbox, rcbox, lbox, rbox)
                          : partition_with_boxes(b, e, split, binner, lcbox, rcbox, lbox, rbox);
            if (mid == b || mid == e) {
                // All centroids in one place (coincident triangles) or past the depth cap: halve.
                mid = b + n / 2;
                bounds(b, mid, lbox, lcbox);
                bounds(mid, e, rbox, rcbox);
            } else if (stride == 1) { // the bins saw every reference: their boxes are exact
                lbox = split.left;
                rbox = split.right;
            }
            // Share the slack in proportion to the children's sizes: move the right run up.
            const std::size_t slack = (x - e) * (mid - b) / n;
            if (slack > 0)
                std::copy_backward(refs_.data() + mid, refs_.data() + e, refs_.data() + e + slack);
            le = mid;
            rb = mid + slack;
            re = e + slack;
        }
        const std::uint32_t left = make_inner(node, box, blk);
        if (!blk)
            tbb::parallel_invoke(
                [&] { build(left, lb, le, rb, lbox, lcbox, depth + 1, nullptr); },
                [&] { build(left + 1, rb, re, rx, rbox, rcbox, depth + 1, nullptr); });
        else {
            build(left, lb, le, rb, lbox, lcbox, depth + 1, blk);
            build(left + 1, rb, re, rx, rbox, rcbox, depth + 1, blk);
        }
    }

    // ---- small subtrees: full sweeps ---------------------------------------------------------

    /// A subtree's references (at most kSweepMaxRefs) and their orders by centroid on each axis
    /// (indices into refs; ties by index). Each node owns the same range [lo, hi) of all three
    /// orders: a split partitions the other two orders stably, so both sides stay sorted.
    struct SmallSet {
        PrimRef refs[kSweepMaxRefs];
        std::uint8_t order[3][kSweepMaxRefs];
        std::uint8_t left[kSweepMaxRefs]; // scratch of a split: 1 for the left side
    };

    /// The subtree of refs [b, e) (at most kSweepMaxRefs), every split the cheapest partition
    /// of a sorted order (the SAH as in build(), with exact boxes).
    void build_small(std::uint32_t node, std::size_t b, std::size_t e, const Box4& box,
                     Block* blk) {
        const std::size_t n = e - b;
        SmallSet s;
        std::copy(refs_.data() + b, refs_.data() + e, s.refs);
        for (int a = 0; a < 3; ++a) {
            // Keys: the centroid as an order-preserving integer, its lowest 5 bits replaced by
            // the index (a total order, so every way of sorting gives this one; centroids
            // within 2^-19 of each other count as equal), sorted by rank: each key's position
            // is the number of smaller ones (no branch; the loop vectorises).
            std::int32_t key[kSweepMaxRefs];
            for (std::size_t i = 0; i < n; ++i) {
                const float c = s.refs[i].centroid2(a) + 0.0f; // -0 as +0
                std::uint32_t u;
                std::memcpy(&u, &c, sizeof u);
                u = (u & 0x80000000u) ? ~u : (u | 0x80000000u);
                key[i] = static_cast<std::int32_t>(((u & ~31u) | static_cast<std::uint32_t>(i)) ^
                                                   0x80000000u);
            }
            for (std::size_t i = 0; i < n; ++i) {
                const std::int32_t k = key[i];
                std::uint32_t rank = 0;
                for (std::size_t j = 0; j < n; ++j)
                    rank += key[j] < k;
                s.order[a][rank] = static_cast<std::uint8_t>(i);
            }
        }
        build_small(s, node, 0, n, b, box, blk);
    }

    /// Node `node` over entries [lo, hi) of s's orders, whose references go to
    /// refs_[b + lo, b + hi).
    void build_small(SmallSet& s, std::uint32_t node, std::size_t lo, std::size_t hi, std::size_t b,
                     const Box4& box, Block* blk) {
        const std::size_t n = hi - lo;
        auto leaf = [&] {
            for (std::size_t k = lo; k < hi; ++k)
                refs_[b + k] = s.refs[s.order[0][k]];
            make_leaf(node, b + lo, b + hi, box, blk);
        };
        if (leaf_without_search(n)) {
            leaf();
            return;
        }
        // The sweep: on each axis, every split after the i-th reference of its order.
        int axis = -1;
        std::size_t mid = 0;
        float best = std::numeric_limits<float>::infinity();
        float right_cost[kSweepMaxRefs];
        for (int a = 0; a < 3; ++a) {
            const std::uint8_t* o = s.order[a] + lo;
            Box4 acc = Box4::empty();
            for (std::size_t i = n - 1; i > 0; --i) {
                acc.extend(s.refs[o[i]]);
                right_cost[i] = acc.half_area() * packets(n - i);
            }
            Box4 left = Box4::empty();
            for (std::size_t i = 1; i < n; ++i) {
                left.extend(s.refs[o[i - 1]]);
                const float cost = left.half_area() * packets(i) + right_cost[i];
                if (cost < best) {
                    best = cost;
                    axis = a;
                    mid = i;
                }
            }
        }
        if (leaf_is_cheaper(n, axis >= 0, best, box)) {
            leaf();
            return;
        }
        if (axis < 0) { // no finite cost (NaN areas): halve
            axis = 0;
            mid = n / 2;
        }
        // Both sides' boxes, and the other orders partitioned stably.
        Box4 lbox = Box4::empty(), rbox = Box4::empty();
        for (std::size_t i = 0; i < n; ++i) {
            const std::uint8_t r = s.order[axis][lo + i];
            s.left[r] = i < mid;
            (i < mid ? lbox : rbox).extend(s.refs[r]);
        }
        for (int a = 0; a < 3; ++a) {
            if (a == axis)
                continue;
            std::uint8_t tmp[kSweepMaxRefs];
            std::size_t l = 0, r = mid;
            for (std::size_t i = lo; i < hi; ++i) {
                const std::uint8_t x = s.order[a][i];
                tmp[s.left[x] ? l++ : r++] = x;
            }
            std::copy(tmp, tmp + n, s.order[a] + lo);
        }
        const std::uint32_t left = make_inner(node, box, blk);
        build_small(s, left, lo, lo + mid, b, lbox, blk);
        build_small(s, left + 1, lo + mid, hi, b, rbox, blk);
    }

    // ---- spatial splits --------------------------------------------------------------------

    struct SpatialSplit {
        int axis = -1;
        int bin = 0;     // references ending in bins [0, bin] go left, starting after it right
        float plane = 0; // the boundary after `bin`
        float cost = std::numeric_limits<float>::infinity();
        std::size_t left = 0, right = 0; // reference counts, straddlers on both sides
    };

    /// The spatial bins of one axis of a node's box: their boundaries, computed one way for
    /// binning and partitioning alike.
    struct SpatialBins {
        int count; // a quarter of the node's references, 4 to kSpatialBins
        float plane[kSpatialBins + 1];
        float lo, scale;

        SpatialBins(const Box4& box, int a, std::size_t refs)
            : count(static_cast<int>(
                  std::clamp<std::size_t>(refs / 4, 4, static_cast<std::size_t>(kSpatialBins))))
            , lo(box.lo[a])
            , scale(static_cast<float>(count) / (box.hi[a] - box.lo[a])) {
            for (int k = 0; k <= count; ++k)
                plane[k] = box.lo[a] + (box.hi[a] - box.lo[a]) *
                                           (static_cast<float>(k) / static_cast<float>(count));
            plane[count] = box.hi[a];
        }
        /// The bin holding coordinate v: plane[k] <= v < plane[k + 1] (clamped to the box).
        int bin(float v) const {
            int k = std::clamp(static_cast<int>((v - lo) * scale), 0, count - 1);
            while (k > 0 && v < plane[k])
                --k;
            while (k < count - 1 && v >= plane[k + 1])
                ++k;
            return k;
        }
    };

    Box4 clip(const PrimRef& r, int a, float lo, float hi) const {
        return clip_triangle(*mesh_, r, a, lo, hi);
    }

    SpatialSplit find_spatial_split(std::size_t b, std::size_t e, const Box4& box) const {
        SpatialSplit best;
        for (int a = 0; a < 3; ++a) {
            if (!(box.hi[a] > box.lo[a]))
                continue;
            const SpatialBins sb(box, a, e - b);
            const int nb = sb.count;
            Box4 bin_box[kSpatialBins];
            std::uint32_t enter[kSpatialBins] = {}, exit[kSpatialBins] = {};
            for (Box4& bb : bin_box)
                bb = Box4::empty();
            for (std::size_t i = b; i < e; ++i) {
                const PrimRef& r = refs_[i];
                const int b0 = sb.bin(r.lo[a]);
                const int b1 = std::max(b0, sb.bin(r.hi[a]));
                ++enter[b0];
                ++exit[b1];
                if (b0 == b1) {
                    bin_box[b0].extend(r);
                    continue;
                }
                // Clipped exactly when it spans a few bins; a wider span costs a clip per bin,
                // so there each bin gets the reference's box cut to the slab (larger, cheap).
                const bool exact = b1 - b0 < 4;
                for (int k = b0; k <= b1; ++k) {
                    Box4 part = Box4::empty();
                    if (exact) {
                        part = clip(r, a, sb.plane[k], sb.plane[k + 1]);
                    } else {
                        part.extend(r.lo, r.hi);
                        part.lo[a] = std::max(part.lo[a], sb.plane[k]);
                        part.hi[a] = std::min(part.hi[a], sb.plane[k + 1]);
                    }
                    if (part.lo[0] <= part.hi[0])
                        bin_box[k].extend(part);
                }
            }
            float right_cost[kSpatialBins];
            std::size_t right_count[kSpatialBins];
            Box4 acc = Box4::empty();
            std::size_t cnt = 0;
            for (int k = nb - 1; k > 0; --k) {
                acc.extend(bin_box[k]);
                cnt += exit[k];
                right_count[k] = cnt;
                right_cost[k] = acc.half_area() * packets(cnt);
            }
            Box4 left = Box4::empty();
            std::size_t lcount = 0;
            for (int k = 0; k < nb - 1; ++k) {
                left.extend(bin_box[k]);
                lcount += enter[k];
                if (lcount == 0 || right_count[k + 1] == 0)
                    continue;
                const float cost = left.half_area() * packets(lcount) + right_cost[k + 1];
                if (cost < best.cost) {
                    best.axis = a;
                    best.bin = k;
                    best.plane = sb.plane[k + 1];
                    best.cost = cost;
                    best.left = lcount;
                    best.right = right_count[k + 1];
                }
            }
        }
        return best;
    }

    /// Splits [b, e) at the spatial split: left references to [b, le), right ones to [rb, re),
    /// the remaining slack up to x shared in proportion. False (nothing moved) if a side would
    /// be empty.
    bool spatial_partition(std::size_t b, std::size_t e, std::size_t x, const Box4& node,
                           const SpatialSplit& s, std::size_t& le, std::size_t& rb,
                           std::size_t& re) {
        const int a = s.axis;
        const SpatialBins sb(node, a, e - b);
        thread_local std::vector<PrimRef> left, right; // reused: no allocation per node
        left.clear();
        right.clear();
        for (std::size_t i = b; i < e; ++i) {
            const PrimRef& r = refs_[i];
            const int b0 = sb.bin(r.lo[a]);
            const int b1 = std::max(b0, sb.bin(r.hi[a]));
            if (b1 <= s.bin) {
                left.push_back(r);
            } else if (b0 > s.bin) {
                right.push_back(r);
            } else { // straddles the plane: a reference to each part
                const float inf = std::numeric_limits<float>::infinity();
                const Box4 l = clip(r, a, -inf, s.plane), h = clip(r, a, s.plane, inf);
                const bool has_l = l.lo[0] <= l.hi[0], has_h = h.lo[0] <= h.hi[0];
                if (has_l)
                    left.push_back(with_clipped_box(r, l));
                if (has_h)
                    right.push_back(with_clipped_box(r, h));
                if (!has_l && !has_h) // cannot happen for a real part; keep it whole
                    (r.lo[a] + r.hi[a] <= 2 * s.plane ? left : right).push_back(r);
            }
        }
        if (left.empty() || right.empty() || left.size() + right.size() > x - b)
            return false;
        const std::size_t slack =
            (x - b - left.size() - right.size()) * left.size() / (left.size() + right.size());
        std::copy(left.begin(), left.end(), refs_.data() + b);
        le = b + left.size();
        rb = le + slack;
        std::copy(right.begin(), right.end(), refs_.data() + rb);
        re = rb + right.size();
        return true;
    }

    /// The best object split of refs [b, e), binning refs b, b + stride, b + 2 stride, ...
    /// (with stride > 1 the split's costs and boxes describe the sample only).
    Split find_split(std::size_t b, std::size_t e, const Binner& binner, std::size_t stride) const {
        const int nb = binner.count();
        // Two bin sets for the odd and even references of large ranges (see bin_refs), four for
        // the longest ones with AVX2.
        auto fill2 = [&](std::size_t i0, std::size_t i1, Bins& bins) {
            if (i1 - i0 < 128 * stride) {
                bin_refs(avx2_, refs_.data(), i0, i1, stride, binner, bins, bins);
                return;
            }
#if defined(TT_HAVE_X86_SIMD)
            if (avx2_ && i1 - i0 >= 512 * stride) {
                Bins s1(nb), s2(nb), s3(nb);
                Bins* sets[4] = {&bins, &s1, &s2, &s3};
                bin_refs4_avx2(refs_.data(), i0, i1, stride, binner, sets);
                bins.merge(s1, nb);
                bins.merge(s2, nb);
                bins.merge(s3, nb);
                return;
            }
#endif
            Bins odd(nb);
            bin_refs(avx2_, refs_.data(), i0, i1, stride, binner, bins, odd);
            bins.merge(odd, nb);
        };
        Bins bins(nb);
        if (e - b >= kParallelBinning) {
            bins = tbb::parallel_reduce(
                tbb::blocked_range<std::size_t>(b, e, kParallelBinning / 4), Bins(nb),
                [&](const tbb::blocked_range<std::size_t>& r, Bins acc) {
                    // Start on the sample's grid: b, b + stride, ...
                    const std::size_t first =
                        r.begin() + (stride - (r.begin() - b) % stride) % stride;
                    fill2(first, r.end(), acc);
                    return acc;
                },
                [&](Bins x, const Bins& y) {
                    x.merge(y, nb);
                    return x;
                });
        } else {
            fill2(b, e, bins);
        }
#if defined(__SSE2__)
        if (simd_)
            return best_split_sse(bins, binner);
#endif
        return best_split(bins, binner);
    }

    /// The SAH sweep: the cost of splitting after bin i is area(left) * packets(left) +
    /// area(right) * packets(right); the cheapest split of the lowest axis, then bin, wins.
    /// The portable reference for best_split_sse.
    static Split best_split(const Bins& bins, const Binner& binner) {
        const int nb = binner.count();
        Split best;
        for (int a = 0; a < 3; ++a) {
            if (binner.scale[a] == 0.0f)
                continue;
            float right_cost[kMaxBins]; // area * packets of bins [i, nb)
            Box4 acc = Box4::empty();
            std::uint32_t cnt = 0;
            for (int i = nb - 1; i > 0; --i) {
                acc.extend(bins.bin_box(a, i));
                cnt += bins.count[a][i];
                right_cost[i] = cnt ? acc.half_area() * packets(cnt) : -1.0f;
            }
            Box4 left = Box4::empty();
            std::uint32_t lcount = 0;
            for (int i = 0; i < nb - 1; ++i) {
                left.extend(bins.bin_box(a, i));
                lcount += bins.count[a][i];
                if (lcount == 0 || right_cost[i + 1] < 0)
                    continue;
                const float cost = left.half_area() * packets(lcount) + right_cost[i + 1];
                if (cost < best.cost) {
                    best.axis = a;
                    best.bin = i;
                    best.cost = cost;
                }
            }
        }
        finish(best, bins, binner);
        return best;
    }

#if defined(__SSE2__)
    /// best_split with the three axes in the lanes of SSE vectors and no branches: the same
    /// operations in the same order, so the same split (for small nodes the sweep, not the
    /// binning, is most of the search).
    static Split best_split_sse(const Bins& bins, const Binner& binner) {
        const int nb = binner.count();
        struct Acc { // three boxes as (-lo, hi), and three counts
            __m128 nlo[3], hi[3];
            __m128i count = _mm_setzero_si128();
            Acc() {
                for (int a = 0; a < 3; ++a)
                    nlo[a] = hi[a] = _mm_set1_ps(-Box4::kInf);
            }
            /// Adds bin i; returns the three boxes' half areas.
            __m128 add(const Bins& bins, int i) {
                __m128 d[4];
                for (int a = 0; a < 3; ++a) {
                    nlo[a] = _mm_max_ps(nlo[a], _mm_load_ps(bins.box[a][i]));
                    hi[a] = _mm_max_ps(hi[a], _mm_load_ps(bins.box[a][i] + 4));
                    d[a] = _mm_add_ps(hi[a], nlo[a]); // hi - lo, exactly
                }
                d[3] = _mm_setzero_ps();
                _MM_TRANSPOSE4_PS(d[0], d[1], d[2], d[3]); // d[k] = extent k of the 3 boxes
                count = _mm_add_epi32(count, _mm_set_epi32(0, static_cast<int>(bins.count[2][i]),
                                                           static_cast<int>(bins.count[1][i]),
                                                           static_cast<int>(bins.count[0][i])));
                const __m128 area =
                    _mm_add_ps(_mm_add_ps(_mm_mul_ps(d[0], d[1]), _mm_mul_ps(d[1], d[2])),
                               _mm_mul_ps(d[2], d[0]));
                return _mm_andnot_ps(_mm_cmplt_ps(d[0], _mm_setzero_ps()), area);
            }
            /// packets(count) for the three axes.
            __m128 packets() const {
                return _mm_cvtepi32_ps(_mm_srli_epi32(_mm_add_epi32(count, _mm_set1_epi32(3)), 2));
            }
            __m128 nonempty() const {
                return _mm_castsi128_ps(
                    _mm_xor_si128(_mm_cmpeq_epi32(count, _mm_setzero_si128()), _mm_set1_epi32(-1)));
            }
        };
        alignas(16) float right_cost[kMaxBins][4];
        alignas(16) float right_ok[kMaxBins][4];
        {
            Acc r;
            for (int i = nb - 1; i > 0; --i) {
                const __m128 area = r.add(bins, i);
                _mm_store_ps(right_cost[i], _mm_mul_ps(area, r.packets()));
                _mm_store_ps(right_ok[i], r.nonempty());
            }
        }
        const __m128 axis_ok = _mm_castsi128_ps(_mm_set_epi32(0, binner.scale[2] != 0.0f ? -1 : 0,
                                                              binner.scale[1] != 0.0f ? -1 : 0,
                                                              binner.scale[0] != 0.0f ? -1 : 0));
        __m128 best_cost = _mm_set1_ps(Box4::kInf);
        __m128i best_bin = _mm_set1_epi32(-1);
        Acc l;
        for (int i = 0; i + 1 < nb; ++i) {
            const __m128 area = l.add(bins, i);
            const __m128 cost =
                _mm_add_ps(_mm_mul_ps(area, l.packets()), _mm_load_ps(right_cost[i + 1]));
            const __m128 better = _mm_and_ps(
                _mm_and_ps(_mm_and_ps(l.nonempty(), _mm_load_ps(right_ok[i + 1])), axis_ok),
                _mm_cmplt_ps(cost, best_cost));
            best_cost = _mm_or_ps(_mm_and_ps(better, cost), _mm_andnot_ps(better, best_cost));
            const __m128i b = _mm_castps_si128(better);
            best_bin =
                _mm_or_si128(_mm_and_si128(b, _mm_set1_epi32(i)), _mm_andnot_si128(b, best_bin));
        }
        alignas(16) float costs[4];
        alignas(16) int bins_at[4];
        _mm_store_ps(costs, best_cost);
        _mm_store_si128(reinterpret_cast<__m128i*>(bins_at), best_bin);
        Split best;
        for (int a = 0; a < 3; ++a)
            if (bins_at[a] >= 0 && costs[a] < best.cost) {
                best.axis = a;
                best.bin = bins_at[a];
                best.cost = costs[a];
            }
        finish(best, bins, binner);
        return best;
    }
#endif

    /// The two sides' exact bounds, from the bins.
    static void finish(Split& best, const Bins& bins, const Binner& binner) {
        if (best.axis >= 0)
            for (int i = 0; i < binner.count(); ++i)
                (i <= best.bin ? best.left : best.right).extend(bins.bin_box(best.axis, i));
    }

    /// Partitions refs [b, e) by the split's bin, returning where the right side starts, and
    /// gathers each side's centroid bounds. Branch-free (Lomuto's scheme: every reference is
    /// swapped with the first right one, which only moves when the reference goes left): the
    /// side of a reference is a coin toss to the branch predictor, and for the nodes that fit
    /// in cache this measured 2-10% faster than a Hoare partition's two loops.
    std::size_t partition(std::size_t b, std::size_t e, const Split& s, const Binner& binner,
                          Box4& lcbox, Box4& rcbox) {
        const int axis = s.axis;
        const float k1 = static_cast<float>(s.bin + 1);
        PrimRef* refs = refs_.data();
        std::size_t m = b;
#if defined(__SSE2__)
        __m128 llo = _mm_load_ps(lcbox.lo), lhi = _mm_load_ps(lcbox.hi);
        __m128 rlo = _mm_load_ps(rcbox.lo), rhi = _mm_load_ps(rcbox.hi);
        const __m128 inf = _mm_set1_ps(Box4::kInf), ninf = _mm_set1_ps(-Box4::kInf);
        // c where the mask is set, `other` elsewhere.
        auto pick = [](__m128 mask, __m128 c, __m128 other) {
            return _mm_or_ps(_mm_and_ps(mask, c), _mm_andnot_ps(mask, other));
        };
        for (std::size_t k = b; k < e; ++k) {
            const __m128 l = _mm_loadu_ps(refs[k].lo), h = _mm_loadu_ps(refs[k].hi);
            const __m128 c = _mm_add_ps(l, h);
            const bool left = binner.left_of(refs[k], axis, k1);
            const __m128 is_left = _mm_castsi128_ps(_mm_set1_epi32(left ? -1 : 0));
            llo = _mm_min_ps(llo, pick(is_left, c, inf));
            lhi = _mm_max_ps(lhi, pick(is_left, c, ninf));
            rlo = _mm_min_ps(rlo, pick(is_left, inf, c));
            rhi = _mm_max_ps(rhi, pick(is_left, ninf, c));
            const __m128 ml = _mm_loadu_ps(refs[m].lo), mh = _mm_loadu_ps(refs[m].hi);
            _mm_storeu_ps(refs[k].lo, ml);
            _mm_storeu_ps(refs[k].hi, mh);
            _mm_storeu_ps(refs[m].lo, l);
            _mm_storeu_ps(refs[m].hi, h);
            m += left ? 1 : 0;
        }
        _mm_store_ps(lcbox.lo, llo);
        _mm_store_ps(lcbox.hi, lhi);
        _mm_store_ps(rcbox.lo, rlo);
        _mm_store_ps(rcbox.hi, rhi);
#else
        for (std::size_t k = b; k < e; ++k) {
            const bool left = binner.left_of(refs[k], axis, k1);
            (left ? lcbox : rcbox).extend_centroid(refs[k]);
            std::swap(refs[k], refs[m]);
            m += left ? 1 : 0;
        }
#endif
        return m;
    }

    /// The same partition for large nodes whose split was chosen from a sample: Hoare's scheme
    /// (each misplaced pair swapped once: half the memory traffic, which dominates out of
    /// cache), gathering each side's bounds as well as its centroid bounds.
    std::size_t partition_with_boxes(std::size_t b, std::size_t e, const Split& s,
                                     const Binner& binner, Box4& lcbox, Box4& rcbox, Box4& lbox,
                                     Box4& rbox) {
        const int axis = s.axis;
        const float k1 = static_cast<float>(s.bin + 1);
        PrimRef* refs = refs_.data();
        std::size_t i = b, j = e;
#if defined(__SSE2__)
        __m128 llo = _mm_load_ps(lcbox.lo), lhi = _mm_load_ps(lcbox.hi);
        __m128 rlo = _mm_load_ps(rcbox.lo), rhi = _mm_load_ps(rcbox.hi);
        const Box4 none = Box4::empty();
        __m128 lblo = _mm_load_ps(none.lo), lbhi = _mm_load_ps(none.hi);
        __m128 rblo = lblo, rbhi = lbhi;
        // One reference into a side's centroid bounds and bounds.
        auto take = [](const PrimRef& r, __m128& clo, __m128& chi, __m128& blo, __m128& bhi) {
            const __m128 l = _mm_loadu_ps(r.lo), h = _mm_loadu_ps(r.hi), c = _mm_add_ps(l, h);
            clo = _mm_min_ps(clo, c);
            chi = _mm_max_ps(chi, c);
            blo = _mm_min_ps(blo, l);
            bhi = _mm_max_ps(bhi, h);
        };
        for (;;) {
            while (i < j && binner.left_of(refs[i], axis, k1))
                take(refs[i++], llo, lhi, lblo, lbhi);
            while (i < j && !binner.left_of(refs[j - 1], axis, k1))
                take(refs[--j], rlo, rhi, rblo, rbhi);
            if (i >= j)
                break;
            std::swap(refs[i], refs[j - 1]);
        }
        _mm_store_ps(lcbox.lo, llo);
        _mm_store_ps(lcbox.hi, lhi);
        _mm_store_ps(rcbox.lo, rlo);
        _mm_store_ps(rcbox.hi, rhi);
        _mm_store_ps(lbox.lo, lblo);
        _mm_store_ps(lbox.hi, lbhi);
        _mm_store_ps(rbox.lo, rblo);
        _mm_store_ps(rbox.hi, rbhi);
#else
        lbox = rbox = Box4::empty();
        for (;;) {
            while (i < j && binner.left_of(refs[i], axis, k1)) {
                lbox.extend(refs[i]);
                lcbox.extend_centroid(refs[i++]);
            }
            while (i < j && !binner.left_of(refs[j - 1], axis, k1)) {
                --j;
                rbox.extend(refs[j]);
                rcbox.extend_centroid(refs[j]);
            }
            if (i >= j)
                break;
            std::swap(refs[i], refs[j - 1]);
        }
#endif
        return i;
    }

    /// partition_with_boxes for the largest nodes (a serial pass over the root's references
    /// took 11 ms of a 2M-triangle build while the other threads waited): each of
    /// kPartitionBlocks blocks is partitioned by a task, then the right runs that lie before the
    /// split point and the left runs after it swap places, also in parallel. The same two sets
    /// and boxes as the serial partition; the order within each side differs, and depends only
    /// on the references.
    std::size_t parallel_partition(std::size_t b, std::size_t e, const Split& s,
                                   const Binner& binner, Box4& lcbox, Box4& rcbox, Box4& lbox,
                                   Box4& rbox) {
        struct Piece {
            std::size_t begin, mid, end;
            Box4 lc, rc, lb, rb;
        };
        Piece blocks[kPartitionBlocks];
        const std::size_t n = e - b;
        tbb::parallel_for(std::size_t(0), kPartitionBlocks, [&](std::size_t k) {
            Piece& blk = blocks[k];
            blk.begin = b + n * k / kPartitionBlocks;
            blk.end = b + n * (k + 1) / kPartitionBlocks;
            blk.lc = blk.rc = Box4::empty();
            blk.mid =
                partition_with_boxes(blk.begin, blk.end, s, binner, blk.lc, blk.rc, blk.lb, blk.rb);
        });
        lbox = rbox = Box4::empty();
        std::size_t m = b;
        for (const Piece& blk : blocks) {
            lcbox.extend(blk.lc);
            rcbox.extend(blk.rc);
            lbox.extend(blk.lb);
            rbox.extend(blk.rb);
            m += blk.mid - blk.begin;
        }
        // Runs [from, to) in order: right references before m, left ones after it. Both lists
        // hold the same number of references; the k-th of one swaps with the k-th of the other.
        struct Run {
            std::size_t from, to;
        };
        std::vector<Run> rights, lefts;
        for (const Piece& blk : blocks) {
            if (blk.mid < m)
                rights.push_back({blk.mid, std::min(blk.end, m)});
            if (blk.end > m)
                lefts.push_back({std::max(blk.begin, m), blk.mid > m ? blk.mid : m});
        }
        auto drop_empty = [](std::vector<Run>& runs) {
            runs.erase(std::remove_if(runs.begin(), runs.end(),
                                      [](const Run& r) { return r.from >= r.to; }),
                       runs.end());
        };
        drop_empty(rights);
        drop_empty(lefts);
        std::size_t misplaced = 0;
        for (const Run& r : rights)
            misplaced += r.to - r.from;
        // Position `k` of a run list, as (run index, offset into it).
        auto locate = [](const std::vector<Run>& runs, std::size_t k) {
            std::size_t i = 0;
            while (k >= runs[i].to - runs[i].from) {
                k -= runs[i].to - runs[i].from;
                ++i;
            }
            return std::pair{i, runs[i].from + k};
        };
        constexpr std::size_t kSwapChunk = 1 << 14;
        PrimRef* refs = refs_.data();
        tbb::parallel_for(std::size_t(0), (misplaced + kSwapChunk - 1) / kSwapChunk,
                          [&](std::size_t c) {
                              std::size_t k = c * kSwapChunk;
                              const std::size_t end = std::min(misplaced, k + kSwapChunk);
                              auto [ri, rp] = locate(rights, k);
                              auto [li, lp] = locate(lefts, k);
                              for (; k < end; ++k) {
                                  if (rp == rights[ri].to)
                                      rp = rights[++ri].from;
                                  if (lp == lefts[li].to)
                                      lp = lefts[++li].from;
                                  std::swap(refs[rp++], refs[lp++]);
                              }
                          });
        return m;
    }

    void report(std::size_t placed) {
        if (!cfg_.progress)
            return;
        const std::size_t before = placed_.fetch_add(placed);
        const std::size_t total = total_; // spatial splits place some twice: clamp below
        // About a hundred calls per build, one thread at a time.
        const std::size_t step = std::max<std::size_t>(total / 100, 1);
        if ((before + placed) / step == before / step && before + placed != total)
            return;
        std::lock_guard lock(progress_mutex_);
        const float done =
            std::min(1.0f, static_cast<float>(before + placed) / static_cast<float>(total));
        // Another thread may have counted later but taken the lock first: the callback sees a
        // fraction that never goes back.
        if (done <= reported_)
            return;
        reported_ = done;
        if (!cfg_.progress(done))
            cancelled_ = true;
    }

    LargeVector<PrimRef>& refs_;
    const BvhBuildConfig& cfg_;
    const TriangleMesh* mesh_; // spatial splits when set
    float root_area_ = 0;
    std::size_t total_ = 0; // references at the start, for progress
    float reported_ = 0;    // the last fraction given to the callback (under progress_mutex_)
    const int bins_;
    const std::size_t max_leaf_;
    const bool simd_; // SSE2 code where it is not the only code (see BvhBuildConfig::simd)
    const bool avx2_; // and AVX2 where the CPU has it
    Bvh2Node* nodes_ = nullptr;
    std::uint32_t* ids_ = nullptr;
    std::size_t node_slots_ = 0;
    std::atomic<std::uint32_t> next_node_{0};
    std::atomic<std::size_t> leaves_{0}, packets_{0}, inner_{0};
    std::atomic<std::size_t> placed_{0};
    std::atomic<bool> cancelled_{false};
    std::mutex progress_mutex_;
};

} // namespace

// ---- pre-splitting ----------------------------------------------------------------------------

namespace {

// A split must leave at most kPresplitMaxGain of the box area, or the piece stays whole.
constexpr float kPresplitMaxGain = 0.7f;
// At most kPresplitMaxPieces pieces per triangle: with 16, the engine of bench/ put its whole
// budget into 878 long slivers (11k pieces; its batches -3.5%), with 4 it adds 2.6k; the soup's
// slivers get at most 3 splits either way.
constexpr std::uint32_t kPresplitMaxPieces = 4;

Aabb box_of(const PrimRef& r) {
    return {{r.lo[0], r.lo[1], r.lo[2]}, {r.hi[0], r.hi[1], r.hi[2]}};
}

/// Splits `r` into at most `max_pieces` pieces, each time the largest at the middle of its
/// longest axis, into `out`; returns the number of pieces (1: left whole).
std::uint32_t split_ref(const TriangleMesh& mesh, const PrimRef& r, std::uint32_t max_pieces,
                        PrimRef* out) {
    out[0] = r;
    std::uint32_t count = 1;
    std::uint32_t final_mask = 0; // pieces that no split improves
    while (count < max_pieces) {
        int best = -1;
        float best_area = -1;
        for (std::uint32_t j = 0; j < count; ++j) {
            const float area = box_of(out[j]).half_area();
            if (!(final_mask >> j & 1u) && area > best_area) {
                best = static_cast<int>(j);
                best_area = area;
            }
        }
        if (best < 0)
            break;
        const PrimRef piece = out[best];
        const int a = box_of(piece).largest_axis();
        const float plane = 0.5f * (piece.lo[a] + piece.hi[a]);
        const float inf = std::numeric_limits<float>::infinity();
        const Box4 l = clip_triangle(mesh, piece, a, -inf, plane);
        const Box4 h = clip_triangle(mesh, piece, a, plane, inf);
        const bool ok = l.lo[0] <= l.hi[0] && h.lo[0] <= h.hi[0] &&
                        l.half_area() + h.half_area() <= kPresplitMaxGain * best_area;
        if (!ok) {
            final_mask |= 1u << best;
            continue;
        }
        out[best] = with_clipped_box(piece, l);
        out[count++] = with_clipped_box(piece, h);
    }
    return count;
}

} // namespace

PresplitTest PresplitTest::from_sample(const TriangleMesh& mesh, bool on) {
    PresplitTest t;
    const std::size_t n = mesh.triangle_count(), vertices = mesh.vertex_count();
    if (!on || n == 0)
        return t;
    const std::size_t step = std::max<std::size_t>(1, n / 16384);
    std::vector<float> sample;
    for (std::size_t i = 0; i < n; i += step) {
        const auto& tri = mesh.triangles[i];
        if (tri[0] >= vertices || tri[1] >= vertices || tri[2] >= vertices)
            continue; // the preparing pass reports it
        const auto c = mesh.corners(i);
        sample.push_back(Aabb{min(min(c[0], c[1]), c[2]), max(max(c[0], c[1]), c[2])}.half_area());
    }
    if (sample.empty())
        return t;
    std::nth_element(sample.begin(), sample.begin() + sample.size() / 2, sample.end());
    t.min_area = 2.0f * sample[sample.size() / 2];
    return t;
}

std::size_t presplit_refs(LargeVector<PrimRef>& refs, const TriangleMesh& mesh, float budget) {
    const std::size_t n = refs.size();
    const std::size_t allowed =
        budget > 0 ? static_cast<std::size_t>(double(budget) * double(n)) : 0;
    // The candidates, in reference order (blocks gathered in parallel, joined in order).
    struct Candidate {
        std::uint32_t ref;
        float area;
    };
    constexpr std::size_t kBlock = 1 << 14;
    const std::size_t blocks = (n + kBlock - 1) / kBlock;
    std::vector<std::vector<Candidate>> found(blocks);
    tbb::parallel_for(std::size_t(0), blocks, [&](std::size_t b) {
        for (std::size_t i = b * kBlock; i < std::min(n, (b + 1) * kBlock); ++i)
            if (refs[i].mark == kMarkSliver) {
                refs[i].mark = 0;
                if (allowed > 0)
                    found[b].push_back(
                        {static_cast<std::uint32_t>(i), box_of(refs[i]).half_area()});
            }
    });
    std::vector<Candidate> cands;
    for (const auto& f : found)
        cands.insert(cands.end(), f.begin(), f.end());
    if (cands.empty())
        return 0;
    // Splits per candidate: floor(beta * area) (at most kPresplitMaxPieces - 1), the largest
    // beta whose total stays within the budget (Karras and Aila 2013 share a budget this way).
    auto splits = [&](double beta, const Candidate& c) {
        return static_cast<std::uint32_t>(
            std::min<double>(std::floor(beta * double(c.area)), kPresplitMaxPieces - 1));
    };
    auto total = [&](double beta) {
        return tbb::parallel_reduce(
            tbb::blocked_range<std::size_t>(0, cands.size(), 4096), std::size_t(0),
            [&](const tbb::blocked_range<std::size_t>& r, std::size_t acc) {
                for (std::size_t i = r.begin(); i < r.end(); ++i)
                    acc += splits(beta, cands[i]);
                return acc;
            },
            std::plus<>());
    };
    // The search runs on a fixed sample of the candidates (passes over all of them cost the
    // soup's build 20 ms), then steps down until the whole total fits.
    const std::size_t every = std::max<std::size_t>(1, cands.size() / 32768);
    std::vector<Candidate> sample;
    for (std::size_t i = 0; i < cands.size(); i += every)
        sample.push_back(cands[i]);
    auto sample_total = [&](double beta) {
        std::size_t acc = 0;
        for (const Candidate& c : sample)
            acc += splits(beta, c);
        return acc * every;
    };
    float smallest = cands[0].area;
    for (const Candidate& c : cands)
        smallest = std::min(smallest, c.area);
    double lo = 0, hi = double(kPresplitMaxPieces) / double(smallest);
    if (sample_total(hi) > allowed) {
        for (int it = 0; it < 24; ++it) {
            const double mid = 0.5 * (lo + hi);
            (sample_total(mid) <= allowed ? lo : hi) = mid;
        }
    } else {
        lo = hi;
    }
    while (lo > 0 && total(lo) > allowed)
        lo *= 0.99;
    const double beta = lo;
    // Split in parallel, each candidate into its slots of `scratch` (as many as it may have
    // pieces); the first piece replaces the reference, the others go after the n references,
    // in candidate order (fewer where a piece could not be split usefully).
    std::vector<std::uint32_t> with_splits;
    std::vector<std::size_t> slot;
    std::size_t slots = 0;
    for (std::uint32_t c = 0; c < cands.size(); ++c)
        if (const std::uint32_t k = splits(beta, cands[c]); k > 0) {
            with_splits.push_back(c);
            slot.push_back(slots);
            slots += k + 1;
        }
    LargeVector<PrimRef> scratch(slots);
    std::vector<std::uint32_t> pieces(with_splits.size());
    tbb::parallel_for(std::size_t(0), with_splits.size(), [&](std::size_t k) {
        const Candidate& c = cands[with_splits[k]];
        pieces[k] = split_ref(mesh, refs[c.ref], splits(beta, c) + 1, scratch.data() + slot[k]);
    });
    std::size_t extra = 0;
    for (std::uint32_t p : pieces)
        extra += p - 1;
    refs.resize(n + extra);
    std::size_t at = n;
    for (std::size_t k = 0; k < with_splits.size(); ++k) {
        const PrimRef* part = scratch.data() + slot[k];
        refs[cands[with_splits[k]].ref] = part[0];
        for (std::uint32_t j = 1; j < pieces[k]; ++j)
            refs[at++] = part[j];
    }
    return extra;
}

Bvh2 build_sah_bvh2(LargeVector<PrimRef>& refs, const BvhBuildConfig& config,
                    const TriangleMesh* mesh) {
    return Builder(refs, config, mesh).run();
}

} // namespace tritrace::detail
