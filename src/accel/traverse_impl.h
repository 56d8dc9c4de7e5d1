// SPDX-License-Identifier: MIT
// Private: the traversal loop shared by every instruction set. Include it inside an anonymous
// namespace, then define `Ops` (the node and packet tests) for that instruction set and call
// trace_range<Ops>: every
// function here then has internal linkage, so code compiled for AVX can never be linked into
// the portable path (the ODR trap of per-file target flags). It calls no std:: or tritrace
// inline functions for the same reason.
//
// Ops must provide:
//   static bool prepare(const float ray[8], RayPre&);  setup_ray() or code giving the same bits
//   struct RayRegs; static RayRegs setup(const RayPre&);
//   template <bool Robust>
//   static unsigned node(const Bvh8Node&, const RayRegs&, const RayPre&, float t_max, float
//   dist[8]);
//       bit i set when child i's box overlaps [t_min, t_max] (conservatively); dist[i] its entry
//   static unsigned packet(const TriPacket4&, const RayRegs&, const RayPre&, float t_max,
//                          float t[4], float u[4], float v[4]);
//       bit l set when lane l is hit with t in [t_min, t_max]; t, u, v per lane, computed with
//       exactly the operations of WatertightKernel<float> (docs/architecture.md).
// and may provide
//   static std::uint32_t push_all_but_nearest(StackEntry* stack, int& sp, const Bvh8Node&,
//                                          const float dist[8], unsigned mask);
//       for closest-hit walks, the children in `mask` (at least 3): pushes all but the nearest
//       far to near and returns the nearest one's ref (default: push_far_to_near, then a pop).
//       The order among equal distances may differ: a closest hit does not depend on the order
//       of the walk (boxes are culled with <=, ties between hits go to the lower id).

struct RayPre {
    float org[3];
    float dir[3];
    float inv[3]; ///< 1/dir, nonzero |dir| clamped to >= 1e-30 (sign kept); +-inf for +-0
    float inv_near[3], inv_far[3]; ///< inv * kSlackDown, inv * kSlackUp (see below)
    int near_off[3];               ///< per axis: 0 when the ray enters the slab at lo, 8 when at hi
    int kx, ky, kz;
    float sx, sy, sz;
    float t_min, t_max;
    std::ptrdiff_t off[3]; ///< byte offsets of axes kx, ky, kz in a TriPacket4 corner
};

/// Slack for the box test: the entry and exit distances are computed with at most three
/// roundings each (lo - org, its product with inv, and inv itself), so widening the interval by
/// 2^-20 of their magnitudes keeps every box that a hit lies in. Two ways, chosen per ray:
///  * t_min >= 0 (nearly every ray): multiply by inv_near = inv * kSlackDown for entries and by
///    inv_far = inv * kSlackUp for exits. That shrinks every positive entry and grows every
///    positive exit by more than the rounding, at no cost per node; negative distances move the
///    wrong way, but they only matter below t_min = 0, where the clamp to t_min decides anyway.
///  * t_min < 0: "robust" nodes widen each computed entry/exit by multiplying with both factors
///    and taking the min (entry) or max (exit), right for either sign; +-inf (the empty slots'
///    distances) stay infinite instead of turning into NaN.
constexpr float kSlackDown = 1.0f - 1.0f / (1 << 20);
constexpr float kSlackUp = 1.0f + 1.0f / (1 << 20);

/// The semantics of SSE/AVX min and max (the second operand when either is NaN).
inline float min_f(float a, float b) {
    return a < b ? a : b;
}
inline float max_f(float a, float b) {
    return a > b ? a : b;
}

inline float abs_f(float x) {
    return x < 0 ? -x : x;
}
inline bool finite_f(float x) {
    return x - x == 0.0f;
}

/// The watertight test's permutation and shear, as WatertightRay<float>::make computes them
/// (kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2), kx and ky the next axes, swapped when
/// dir[kz] < 0), in integer arithmetic without a branch: GCC compiled the conditionals into two
/// jumps, on the dominant axis and on its sign, which a diffuse bounce's random direction
/// mispredicts about half the time each.
inline void set_shear(RayPre& p) {
    const float ax = abs_f(p.dir[0]), ay = abs_f(p.dir[1]), az = abs_f(p.dir[2]);
    const int x_gt_y = ax > ay, x_gt_z = ax > az, y_gt_z = ay > az;
    const int kz = 2 - 2 * (x_gt_y & x_gt_z) - ((x_gt_y ^ 1) & y_gt_z);
    int kx = (kz + 1) & -(kz != 2);
    int ky = (kx + 1) & -(kx != 2);
    const int swap = (kx ^ ky) & -static_cast<int>(p.dir[kz] < 0);
    kx ^= swap;
    ky ^= swap;
    p.kz = kz;
    p.kx = kx;
    p.ky = ky;
    p.sx = p.dir[p.kx] / p.dir[p.kz];
    p.sy = p.dir[p.ky] / p.dir[p.kz];
    p.sz = 1.0f / p.dir[p.kz];
    p.off[0] = p.kx * std::ptrdiff_t(sizeof(float[4]));
    p.off[1] = p.ky * std::ptrdiff_t(sizeof(float[4]));
    p.off[2] = p.kz * std::ptrdiff_t(sizeof(float[4]));
}

/// False for rays that must miss (see is_valid()) and for short directions (kShortDirection).
inline bool setup_ray(const float r[8], RayPre& p) {
    p.org[0] = r[0];
    p.org[1] = r[1];
    p.org[2] = r[2];
    p.t_min = r[3];
    p.dir[0] = r[4];
    p.dir[1] = r[5];
    p.dir[2] = r[6];
    p.t_max = r[7];
    for (int k = 0; k < 3; ++k)
        if (!finite_f(p.org[k]) || !finite_f(p.dir[k]))
            return false;
    if (abs_f(p.dir[0]) < kShortDirection && abs_f(p.dir[1]) < kShortDirection &&
        abs_f(p.dir[2]) < kShortDirection)
        return false;
    if (!(p.t_min <= p.t_max))
        return false;
    for (int k = 0; k < 3; ++k) {
        float d = p.dir[k];
        const bool neg = __builtin_signbit(d);
        if (d != 0 && abs_f(d) < 1e-30f) // (an exact 0 keeps its infinite inverse: below)
            d = neg ? -1e-30f : 1e-30f;
        p.inv[k] = 1.0f / d;
        p.inv_near[k] = p.inv[k] * kSlackDown;
        p.inv_far[k] = p.inv[k] * kSlackUp;
        p.near_off[k] = neg ? 8 : 0;
    }
    set_shear(p);
    return true;
}

/// The double-precision recomputation of the 2D edge functions, for lanes where a float one
/// came out exactly zero (as WatertightKernel<float> does).
inline void edge_functions_double(float ax, float ay, float bx, float by, float cx, float cy,
                                  float& u, float& v, float& w) {
    u = static_cast<float>(double(cx) * double(by) - double(cy) * double(bx));
    v = static_cast<float>(double(ax) * double(cy) - double(ay) * double(cx));
    w = static_cast<float>(double(bx) * double(ay) - double(by) * double(ax));
}

constexpr std::uint32_t kLeafBit = 0x80000000u;
constexpr std::uint32_t kEmptyRef = 0xFFFFFFFFu;
constexpr int kStackSize = 1024; // 7 entries per wide level; the builder caps the depth at 128

struct StackEntry {
    std::uint32_t ref;
    float dist;
};

/// Per-ray work counters, filled when the Count template flag is set.
struct WorkCounts {
    std::uint32_t nodes, packets;
};

/// Starts loading what `ref` points to (a node or a leaf's first packet): the box test of the
/// current node or the sort overlaps with the miss.
inline void prefetch_ref(const BvhView& bvh, std::uint32_t ref) {
    // Both addresses, one picked by a mask: a jump on the leaf bit would be mispredicted as
    // often as the kind of child varies, for an address nothing waits on.
    // (Integer arithmetic: the address of the kind `ref` is not may lie outside both arrays.)
    const std::uintptr_t leaf = reinterpret_cast<std::uintptr_t>(bvh.packets) +
                                sizeof(TriPacket4) * std::uintptr_t(ref & ((1u << 27) - 1));
    const std::uintptr_t inner =
        reinterpret_cast<std::uintptr_t>(bvh.nodes) + 8 * std::uintptr_t(ref);
    const std::uintptr_t m = -std::uintptr_t(ref >> 31);
    const char* p = reinterpret_cast<const char*>((leaf & m) | (inner & ~m));
    __builtin_prefetch(p);
    __builtin_prefetch(p + 64);
    __builtin_prefetch(p + 128);
}

/// Pushes the children `first` and those in `rest` (bit i: child i) far to near, so the nearest
/// is popped first: an insertion sort of at most 8 entries, in place on the stack, by decreasing
/// distance.
inline void push_far_to_near(StackEntry* stack, int& sp, const Bvh8Node& node, const float* dist,
                             int first, unsigned rest) {
    const int base = sp;
    stack[sp++] = {node.child[first].bits, dist[first]};
    while (rest) {
        const int i = __builtin_ctz(rest);
        rest &= rest - 1;
        const StackEntry e{node.child[i].bits, dist[i]};
        int j = sp++;
        while (j > base && stack[j - 1].dist < e.dist) {
            stack[j] = stack[j - 1];
            --j;
        }
        stack[j] = e;
    }
}

/// One ray's walk through the tree, advanced one node or leaf per step(). (Interleaving two or
/// four walks on one thread was measured: no faster for incoherent rays, 15% slower for primary
/// rays, as the out-of-order core already overlaps one walk's misses.)
template <class Ops>
struct Walker {
    RayPre pre;
    float best_t, best_u, best_v;
    std::uint32_t best_prim;
    std::uint32_t ref;
    int sp;
    StackEntry stack[kStackSize];

    /// False when the ray must miss (invalid, or an empty tree): then there is nothing to step.
    /// The ray's vector constants go to `regs`, a local of the caller, never into the Walker:
    /// GCC then keeps them in registers across the walk (the walk's stores into `stack` cannot
    /// alias them), and stores none of them per ray (closest hits +1..5% against a copy kept
    /// in the Walker as well).
    bool start(const BvhView& bvh, const float ray[8], typename Ops::RayRegs& regs) {
        best_t = __builtin_inff();
        best_u = best_v = 0;
        best_prim = kInvalidPrim;
        if (bvh.root == kEmptyRef || !Ops::prepare(ray, pre))
            return false;
        regs = Ops::setup(pre);
        best_t = pre.t_max;
        ref = bvh.root;
        sp = 0;
        return true;
    }

    /// Resumes a ray's walk at `from`, with the best hit found so far (a packet handing its
    /// last few rays to single-ray walks). False when the ray must miss.
    bool resume(const float ray[8], std::uint32_t from, float t, float u, float v,
                std::uint32_t prim, typename Ops::RayRegs& regs) {
        if (!Ops::prepare(ray, pre))
            return false;
        regs = Ops::setup(pre);
        best_t = t;
        best_u = u;
        best_v = v;
        best_prim = prim;
        ref = from;
        sp = 0;
        return true;
    }

    void finish(float out_tuv[3], std::uint32_t& out_prim) const {
        out_tuv[0] = best_prim == kInvalidPrim ? __builtin_inff() : best_t;
        out_tuv[1] = best_u;
        out_tuv[2] = best_v;
        out_prim = best_prim;
    }

    /// Pops the next entry that can still hold a closer hit; false when there is none. (Any-hit
    /// walks end at their first hit, so until then every entry can hold one: no test, and they
    /// push no distances.)
    template <bool AnyHit>
    bool pop() {
        while (sp > 0) {
            const StackEntry& e = stack[--sp];
            if (AnyHit || e.dist <= best_t) {
                ref = e.ref;
                return true;
            }
        }
        return false;
    }

    /// Starts loading the next two entries to be popped.
    void prefetch_next_pops(const BvhView& bvh) const {
        for (int k = sp - 1; k >= 0 && k >= sp - 2; --k)
            prefetch_ref(bvh, stack[k].ref);
    }

    /// Processes `ref` with the ray constants `g` that start() or resume() set; returns false
    /// when the walk is over.
    template <bool AnyHit, bool Count, bool Robust>
    bool step(const BvhView& bvh, WorkCounts* counts, const typename Ops::RayRegs& g) {
        if (ref & kLeafBit) {
            const std::uint32_t first = ref & ((1u << 27) - 1);
            const std::uint32_t count = ((ref >> 27) & 0xFu) + 1;
            for (std::uint32_t k = 0; k < count; ++k) {
                const TriPacket4& pk = bvh.packets[first + k];
                if constexpr (Count)
                    ++counts->packets;
                float t[4], u[4], v[4];
                unsigned m = Ops::packet(pk, g, pre, best_t, t, u, v);
                while (m) {
                    const int l = __builtin_ctz(m);
                    m &= m - 1;
                    const std::uint32_t prim = pk.prim[l];
                    if (t[l] < best_t || (t[l] == best_t && prim < best_prim)) {
                        best_t = t[l];
                        best_u = u[l];
                        best_v = v[l];
                        best_prim = prim;
                        if constexpr (AnyHit)
                            return false;
                    }
                }
            }
            return pop<AnyHit>();
        }
        const Bvh8Node& node = node_at(bvh, ref);
        if constexpr (Count)
            ++counts->nodes;
        float dist[8];
        unsigned m = Ops::template node<Robust>(node, g, pre, best_t, dist);
        if (!m)
            return pop<AnyHit>();
        const int first = __builtin_ctz(m);
        m &= m - 1;
        if constexpr (AnyHit) {
            if (!m) { // one child: descend without touching the stack
                ref = node.child[first].bits;
                return true;
            }
            // in child order; the last goes on without the stack
            stack[sp++] = {node.child[first].bits, 0.0f};
            while (m & (m - 1)) {
                const int i = __builtin_ctz(m);
                m &= m - 1;
                stack[sp++] = {node.child[i].bits, 0.0f};
            }
            ref = node.child[__builtin_ctz(m)].bits;
            prefetch_next_pops(bvh);
            return true;
        } else {
            // One or two children (most nodes) take one path: the jump on which of the two it
            // is was the walk's most mispredicted one on incoherent rays (callgrind's branch
            // simulation: 3.5 a sphereflake diffuse ray). With one child, `far` is the near
            // one again, written above the stack's top without counting. (Single rays against
            // a path each, bench/ab.sh: diffuse +0..6%, camera rays -1.5..-3%, whose jumps the
            // predictor learns.)
            if (!(m & (m - 1))) {
                const int second = m ? __builtin_ctz(m) : first;
                // Both children start loading before the near/far jump, so that a mispredicted
                // one does not hold up the near child's load (+0.9% on average, 10 of 12
                // readings above 1; only the far one: the two paths' way).
                prefetch_ref(bvh, node.child[first].bits);
                prefetch_ref(bvh, node.child[second].bits);
                // The distances compared as integers: the same order for those >= 0 (nearly
                // every ray's; a negative one only costs time), and a shorter step before the
                // near/far jump resolves (+0.6..1.3%).
                std::int32_t d_first, d_second;
                __builtin_memcpy(&d_first, &dist[first], 4);
                __builtin_memcpy(&d_second, &dist[second], 4);
                const bool swap = d_second < d_first;
                const int near = swap ? second : first, far = swap ? first : second;
                stack[sp] = {node.child[far].bits, dist[far]};
                sp += m != 0;
                ref = node.child[near].bits;
                return true;
            }
            m |= 1u << first; // three to eight children
            if constexpr (requires { Ops::push_all_but_nearest(stack, sp, node, dist, m); }) {
                ref = Ops::push_all_but_nearest(stack, sp, node, dist, m);
            } else {
                push_far_to_near(stack, sp, node, dist, first, m & (m - 1));
                ref = stack[--sp].ref;
            }
            prefetch_next_pops(bvh);
            return true;
        }
    }
};

template <class Ops, bool AnyHit, bool Count = false>
void trace_one(const BvhView& bvh, const float ray[8], float out_tuv[3], std::uint32_t& out_prim,
               WorkCounts* counts = nullptr) {
    Walker<Ops> w;
    typename Ops::RayRegs regs;
    if (w.start(bvh, ray, regs)) {
        if (w.pre.t_min >= 0) {
            while (w.template step<AnyHit, Count, false>(bvh, counts, regs)) {
            }
        } else {
            while (w.template step<AnyHit, Count, true>(bvh, counts, regs)) {
            }
        }
    }
    w.finish(out_tuv, out_prim);
}

inline void store_hit(Hit* out, const float tuv[3], std::uint32_t prim) {
    unsigned char b[16];
    __builtin_memcpy(b, tuv, 12);
    __builtin_memcpy(b + 12, &prim, 4);
    __builtin_memcpy(out, b, 16);
}

/// Closest hits of rays[ids[0..n)] by kWalks single-ray walks that take turns, one step (a node
/// or a leaf) each: a walk's next node or leaf is prefetched when its step ends and loads while
/// the other walks take theirs. Each ray's walk is trace_one's, so are its hits. (Where the rays
/// wait on memory, such as diffuse bounces in a 2M-triangle terrain, this ran 1.25-1.4x the
/// rate of walking them one after another; where the tree stays in cache, 0.7-0.9x.)
template <class Ops>
void trace_walks(const BvhView& bvh, const Ray* rays, Hit* hits, const std::uint32_t* ids,
                 std::size_t n) {
    constexpr int kWalks = 8;
    Walker<Ops> w[kWalks];
    typename Ops::RayRegs regs[kWalks];
    std::uint32_t ray_of[kWalks];
    bool robust[kWalks];
    std::size_t next = 0;
    auto finish = [&](int k, std::uint32_t i) { // walk k's result into hits[i]
        float tuv[3];
        std::uint32_t prim;
        w[k].finish(tuv, prim);
        store_hit(&hits[i], tuv, prim);
    };
    // Starts the next ray that does not miss at once in walk k; false when none is left.
    auto begin = [&](int k) {
        while (next < n) {
            const std::uint32_t i = ids[next++];
            float r[8];
            __builtin_memcpy(r, &rays[i], sizeof r);
            if (w[k].start(bvh, r, regs[k])) {
                ray_of[k] = i;
                robust[k] = !(w[k].pre.t_min >= 0);
                prefetch_ref(bvh, w[k].ref);
                return true;
            }
            finish(k, i);
        }
        return false;
    };
    unsigned live = 0;
    for (int k = 0; k < kWalks; ++k)
        if (begin(k))
            live |= 1u << k;
    while (live) {
        for (int k = 0; k < kWalks; ++k) {
            if (!((live >> k) & 1))
                continue;
            if (robust[k] ? w[k].template step<false, false, true>(bvh, nullptr, regs[k])
                          : w[k].template step<false, false, false>(bvh, nullptr, regs[k])) {
                prefetch_ref(bvh, w[k].ref);
                continue;
            }
            finish(k, ray_of[k]);
            if (!begin(k))
                live &= ~(1u << k);
        }
    }
}

template <class Ops>
Hit trace_single(const BvhView& bvh, const Ray& ray, Query q) {
    float r[8];
    __builtin_memcpy(r, &ray, sizeof r);
    float tuv[3];
    std::uint32_t prim;
    if (q == Query::AnyHit)
        trace_one<Ops, true>(bvh, r, tuv, prim);
    else
        trace_one<Ops, false>(bvh, r, tuv, prim);
    Hit hit;
    store_hit(&hit, tuv, prim);
    return hit;
}

template <class Ops>
void trace_range(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count, Query q) {
    for (std::size_t i = 0; i < count; ++i)
        hits[i] = trace_single<Ops>(bvh, rays[i], q);
}
