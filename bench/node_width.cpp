// SPDX-License-Identifier: MIT
// node_width: the measurement behind the BVH's 8-wide nodes (issue 3: "wide nodes, 4- or
// 8-wide, chosen by measurement"; docs/benchmarks.md, "Node width").
//
// Each scene's BVH is built twice from the same binary SAH tree: collapsed to at most 4 children
// per node (BvhBuildConfig::max_children), then copied into 112-byte 4-wide nodes, and to at most
// 8 (the library's 224-byte nodes). The same single rays (the benchmark's primary, diffuse and
// shadow sets) then go through one walk, written once as a template, that differs between the
// two only in its box test: four boxes in SSE registers or eight in AVX registers. Everything
// else is shared: the set-up, the stack (children pushed far to near by an insertion sort), the
// watertight test of the library's 4-triangle packets (the same operations, so the hits are
// checked bit for bit against Bvh::intersect before timing). The library's own walk (tuned for 8
// wide nodes) is timed beside them for scale.
//
// Usage: node_width [--repeat N] scene.obj...   (one thread; needs AVX2)
#include <tritrace/accel/bvh.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/render/ray_sets.h>
#include <tritrace/scene/scene.h>

#include <fmt/core.h>
#include <immintrin.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using namespace tritrace;

constexpr float kSlackDown = 1.0f - 1.0f / (1 << 20); // as the library's walks (traverse_impl.h)
constexpr float kSlackUp = 1.0f + 1.0f / (1 << 20);
constexpr std::uint32_t kLeafBit = NodeRef::kLeafBit;

/// Four children: bounds[8 * axis + i] child i's lower bound, bounds[8 * axis + 4 + i] its upper.
struct alignas(16) Bvh4Node {
    float bounds[24];
    NodeRef child[4];
};
static_assert(sizeof(Bvh4Node) == 112);

/// The 8-wide nodes of a tree built with max_children = 4, as 4-wide nodes (same indices).
std::vector<Bvh4Node> to_4_wide(const Bvh& bvh) {
    std::vector<Bvh4Node> out(bvh.nodes().size());
    for (std::size_t n = 0; n < out.size(); ++n) {
        const Bvh8Node& src = bvh.nodes()[n];
        for (int i = 4; i < 8; ++i)
            if (!src.child[i].empty())
                throw std::runtime_error("node_width: a node has more than 4 children");
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 4; ++i) {
                out[n].bounds[8 * k + i] = src.lo(k, i);
                out[n].bounds[8 * k + 4 + i] = src.hi(k, i);
            }
        for (int i = 0; i < 4; ++i)
            out[n].child[i] = src.child[i];
    }
    return out;
}

/// What the walk needs of a ray: setup_ray's values (traverse_impl.h) for t_min >= 0.
struct Setup {
    float org[3], inv_near[3], inv_far[3];
    int sign[3]; // 1 where the direction is negative
    std::ptrdiff_t off[3];
    float sx, sy, sz, t_min, t_max;
};

bool setup(const Ray& r, Setup& s) {
    if (!is_valid(r) || !(r.t_min >= 0))
        return false;
    for (int k = 0; k < 3; ++k) {
        float d = r.dir[k];
        const bool neg = std::signbit(d);
        if (d != 0 && std::fabs(d) < 1e-30f)
            d = neg ? -1e-30f : 1e-30f;
        const float inv = 1.0f / d;
        s.org[k] = r.org[k];
        s.inv_near[k] = inv * kSlackDown;
        s.inv_far[k] = inv * kSlackUp;
        s.sign[k] = neg ? 1 : 0;
    }
    const float ax = std::fabs(r.dir.x), ay = std::fabs(r.dir.y), az = std::fabs(r.dir.z);
    const int kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
    int kx = kz == 2 ? 0 : kz + 1, ky = kx == 2 ? 0 : kx + 1;
    if (r.dir[kz] < 0)
        std::swap(kx, ky);
    s.sx = r.dir[kx] / r.dir[kz];
    s.sy = r.dir[ky] / r.dir[kz];
    s.sz = 1.0f / r.dir[kz];
    s.off[0] = kx * 16;
    s.off[1] = ky * 16;
    s.off[2] = kz * 16;
    s.t_min = r.t_min;
    s.t_max = r.t_max;
    return true;
}

/// The library's 4-lane watertight test (X86PacketOps::packet), operation for operation.
unsigned packet_test(const TriPacket4& p, const Setup& s, float t_max, float t[4], float u[4],
                     float v[4]) {
    const char* base = reinterpret_cast<const char*>(p.p);
    auto at = [base](std::ptrdiff_t o) {
        return _mm_load_ps(reinterpret_cast<const float*>(base + o));
    };
    constexpr std::ptrdiff_t kCorner = sizeof p.p[0];
    const __m128 okx = _mm_set1_ps(s.org[s.off[0] / 16]), oky = _mm_set1_ps(s.org[s.off[1] / 16]),
                 okz = _mm_set1_ps(s.org[s.off[2] / 16]);
    const __m128 sx = _mm_set1_ps(s.sx), sy = _mm_set1_ps(s.sy), sz = _mm_set1_ps(s.sz);
    __m128 a[3][3]; // corner, permuted axis
    for (int c = 0; c < 3; ++c) {
        a[c][0] = _mm_sub_ps(at(c * kCorner + s.off[0]), okx);
        a[c][1] = _mm_sub_ps(at(c * kCorner + s.off[1]), oky);
        a[c][2] = _mm_sub_ps(at(c * kCorner + s.off[2]), okz);
    }
    const __m128 ax = _mm_sub_ps(a[0][0], _mm_mul_ps(sx, a[0][2]));
    const __m128 ay = _mm_sub_ps(a[0][1], _mm_mul_ps(sy, a[0][2]));
    const __m128 bx = _mm_sub_ps(a[1][0], _mm_mul_ps(sx, a[1][2]));
    const __m128 by = _mm_sub_ps(a[1][1], _mm_mul_ps(sy, a[1][2]));
    const __m128 cx = _mm_sub_ps(a[2][0], _mm_mul_ps(sx, a[2][2]));
    const __m128 cy = _mm_sub_ps(a[2][1], _mm_mul_ps(sy, a[2][2]));
    __m128 U = _mm_sub_ps(_mm_mul_ps(cx, by), _mm_mul_ps(cy, bx));
    __m128 V = _mm_sub_ps(_mm_mul_ps(ax, cy), _mm_mul_ps(ay, cx));
    __m128 W = _mm_sub_ps(_mm_mul_ps(bx, ay), _mm_mul_ps(by, ax));
    const __m128 zero = _mm_setzero_ps();
    const int zm = _mm_movemask_ps(
        _mm_or_ps(_mm_or_ps(_mm_cmpeq_ps(U, zero), _mm_cmpeq_ps(V, zero)), _mm_cmpeq_ps(W, zero)));
    __m128 outside;
    if (zm) { // an edge function exactly 0 in float: those lanes again in double
        alignas(16) float f[9][4];
        const __m128 regs[9] = {ax, ay, bx, by, cx, cy, U, V, W};
        for (int i = 0; i < 9; ++i)
            _mm_store_ps(f[i], regs[i]);
        for (int l = 0; l < 4; ++l)
            if (zm & (1 << l)) {
                const double dax = f[0][l], day = f[1][l], dbx = f[2][l], dby = f[3][l],
                             dcx = f[4][l], dcy = f[5][l];
                f[6][l] = static_cast<float>(dcx * dby - dcy * dbx);
                f[7][l] = static_cast<float>(dax * dcy - day * dcx);
                f[8][l] = static_cast<float>(dbx * day - dby * dax);
            }
        U = _mm_load_ps(f[6]);
        V = _mm_load_ps(f[7]);
        W = _mm_load_ps(f[8]);
        const __m128 neg = _mm_or_ps(_mm_or_ps(_mm_cmplt_ps(U, zero), _mm_cmplt_ps(V, zero)),
                                     _mm_cmplt_ps(W, zero));
        const __m128 pos = _mm_or_ps(_mm_or_ps(_mm_cmpgt_ps(U, zero), _mm_cmpgt_ps(V, zero)),
                                     _mm_cmpgt_ps(W, zero));
        outside = _mm_and_ps(neg, pos);
    } else {
        outside = _mm_or_ps(_mm_xor_ps(U, V), _mm_xor_ps(U, W));
    }
    if (_mm_movemask_ps(outside) == 0xF)
        return 0;
    const __m128 det = _mm_add_ps(_mm_add_ps(U, V), W);
    const __m128 T = _mm_add_ps(
        _mm_add_ps(_mm_mul_ps(U, _mm_mul_ps(sz, a[0][2])), _mm_mul_ps(V, _mm_mul_ps(sz, a[1][2]))),
        _mm_mul_ps(W, _mm_mul_ps(sz, a[2][2])));
    const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), det);
    const __m128 tt = _mm_mul_ps(T, inv);
    const __m128 abs_det = _mm_andnot_ps(_mm_set1_ps(-0.0f), det);
    __m128 ok =
        _mm_andnot_ps(outside, _mm_and_ps(_mm_cmpgt_ps(abs_det, zero),
                                          _mm_cmplt_ps(abs_det, _mm_set1_ps(__builtin_inff()))));
    ok = _mm_and_ps(ok, _mm_and_ps(_mm_cmpge_ps(tt, _mm_set1_ps(s.t_min)),
                                   _mm_cmple_ps(tt, _mm_set1_ps(t_max))));
    const unsigned mask = static_cast<unsigned>(_mm_movemask_ps(ok));
    if (mask) {
        _mm_storeu_ps(t, tt);
        _mm_storeu_ps(u, _mm_mul_ps(V, inv));
        _mm_storeu_ps(v, _mm_mul_ps(W, inv));
    }
    return mask;
}

/// The box tests: bit i set when child i's box overlaps [t_min, t_max], dist[i] its entry.
struct Boxes4 {
    using Node = Bvh4Node;
    static constexpr int kWidth = 4;
    static unsigned test(const Node& n, const Setup& s, float t_max, float dist[4]) {
        __m128 t_near = _mm_set1_ps(s.t_min), t_far = _mm_set1_ps(t_max);
        for (int k = 0; k < 3; ++k) {
            const float* lo = n.bounds + 8 * k + 4 * s.sign[k]; // the near planes
            const float* hi = n.bounds + 8 * k + 4 - 4 * s.sign[k];
            const __m128 o = _mm_set1_ps(s.org[k]);
            t_near = _mm_max_ps(
                _mm_mul_ps(_mm_sub_ps(_mm_load_ps(lo), o), _mm_set1_ps(s.inv_near[k])), t_near);
            t_far = _mm_min_ps(
                _mm_mul_ps(_mm_sub_ps(_mm_load_ps(hi), o), _mm_set1_ps(s.inv_far[k])), t_far);
        }
        _mm_storeu_ps(dist, t_near);
        return static_cast<unsigned>(_mm_movemask_ps(_mm_cmple_ps(t_near, t_far)));
    }
};

struct Boxes8 {
    using Node = Bvh8Node;
    static constexpr int kWidth = 8;
    static unsigned test(const Node& n, const Setup& s, float t_max, float dist[8]) {
        __m256 t_near = _mm256_set1_ps(s.t_min), t_far = _mm256_set1_ps(t_max);
        for (int k = 0; k < 3; ++k) {
            const float* lo = n.bounds + 16 * k + 8 * s.sign[k];
            const float* hi = n.bounds + 16 * k + 8 - 8 * s.sign[k];
            const __m256 o = _mm256_set1_ps(s.org[k]);
            t_near = _mm256_max_ps(
                _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(lo), o), _mm256_set1_ps(s.inv_near[k])),
                t_near);
            t_far = _mm256_min_ps(
                _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(hi), o), _mm256_set1_ps(s.inv_far[k])),
                t_far);
        }
        _mm256_storeu_ps(dist, t_near);
        return static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(t_near, t_far, _CMP_LE_OQ)));
    }
};

struct Counts {
    std::uint64_t nodes = 0, packets = 0;
};

/// One ray through the tree, nearest child first; the library's rules for hits (closest, ties
/// to the lower id; any-hit: the first). With Count, the node and packet visits.
template <class Boxes, bool AnyHit, bool Count>
Hit walk(const typename Boxes::Node* nodes, const TriPacket4* packets, NodeRef root, const Ray& ray,
         Counts* counts) {
    Hit hit;
    Setup s;
    if (root.empty() || !setup(ray, s))
        return hit;
    struct Entry {
        std::uint32_t ref;
        float dist;
    };
    Entry stack[1024];
    int sp = 0;
    float best_t = s.t_max;
    std::uint32_t ref = root.bits;
    for (;;) {
        if (ref & kLeafBit) {
            const NodeRef leaf{ref};
            for (std::uint32_t k = 0; k < leaf.packet_count(); ++k) {
                const TriPacket4& pk = packets[leaf.first_packet() + k];
                if constexpr (Count)
                    ++counts->packets;
                float t[4], u[4], v[4];
                unsigned m = packet_test(pk, s, best_t, t, u, v);
                while (m) {
                    const int l = __builtin_ctz(m);
                    m &= m - 1;
                    if (t[l] < best_t || (t[l] == best_t && pk.prim[l] < hit.prim)) {
                        best_t = t[l];
                        hit = {t[l], u[l], v[l], pk.prim[l]};
                        if constexpr (AnyHit)
                            return hit;
                    }
                }
            }
        } else {
            const auto& node = nodes[ref];
            if constexpr (Count)
                ++counts->nodes;
            float dist[Boxes::kWidth];
            unsigned m = Boxes::test(node, s, best_t, dist);
            const int base = sp;
            while (m) { // far to near, so that the nearest is popped first
                const int i = __builtin_ctz(m);
                m &= m - 1;
                const Entry e{node.child[i].bits, dist[i]};
                int j = sp++;
                while (j > base && stack[j - 1].dist < e.dist) {
                    stack[j] = stack[j - 1];
                    --j;
                }
                stack[j] = e;
            }
        }
        for (;;) {
            if (sp == 0)
                return hit;
            const Entry& e = stack[--sp];
            if (AnyHit || e.dist <= best_t) {
                ref = e.ref;
                break;
            }
        }
    }
}

struct Tree {
    std::vector<Bvh4Node> nodes4;
    const Bvh* bvh;
};

template <bool Count>
Hit trace(const Tree& tree, int width, const Ray& r, Query q, Counts* c) {
    const Bvh& b = *tree.bvh;
    if (width == 4)
        return q == Query::AnyHit ? walk<Boxes4, true, Count>(tree.nodes4.data(),
                                                              b.packets().data(), b.root(), r, c)
                                  : walk<Boxes4, false, Count>(tree.nodes4.data(),
                                                               b.packets().data(), b.root(), r, c);
    return q == Query::AnyHit
               ? walk<Boxes8, true, Count>(b.nodes().data(), b.packets().data(), b.root(), r, c)
               : walk<Boxes8, false, Count>(b.nodes().data(), b.packets().data(), b.root(), r, c);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

int run(int argc, char** argv) {
    int repeat = 5;
    std::vector<std::string> scenes;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc)
            repeat = std::max(1, std::atoi(argv[++i]));
        else
            scenes.emplace_back(argv[i]);
    }
    if (scenes.empty()) {
        fmt::print(stderr, "usage: node_width [--repeat N] scene.obj...\n");
        return 2;
    }
    if (!__builtin_cpu_supports("avx2")) {
        fmt::print(stderr, "node_width: needs a CPU with AVX2\n");
        return 2;
    }
    fmt::print("| scene | set | nodes 4 / 8 | packets 4 / 8 | 4-wide Mrays/s | 8-wide Mrays/s | "
               "8 / 4 | library walk |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    for (const std::string& path : scenes) {
        auto mesh = load_mesh(path);
        if (!mesh) {
            fmt::print(stderr, "node_width: {}\n", mesh.error().to_string());
            return 1;
        }
        BvhBuildConfig c4, c8;
        c4.max_children = 4;
        Bvh b4 = Bvh::build(*mesh, c4), b8 = Bvh::build(*mesh, c8);
        const Tree t4{to_4_wide(b4), &b4}, t8{{}, &b8};
        const Scene scene(*mesh);
        const Camera camera(Camera::frame(mesh->bounds(), 1024, 1024));
        const std::vector<Ray> primary = make_primary_rays(camera);
        const std::string name = path.substr(path.find_last_of('/') + 1);
        for (RaySetKind kind : {RaySetKind::Primary, RaySetKind::Diffuse, RaySetKind::Shadow}) {
            const std::vector<Ray> rays =
                kind == RaySetKind::Primary ? primary : make_secondary_rays(scene, primary, kind);
            const Query q = kind == RaySetKind::Shadow ? Query::AnyHit : Query::Closest;
            // The hits first: both widths give the library's, bit for bit (any-hit: whether).
            Counts n4, n8;
            for (std::size_t i = 0; i < rays.size(); ++i) {
                const Hit want = b8.intersect(rays[i], q);
                for (int width : {4, 8}) {
                    const Hit got = trace<true>(width == 4 ? t4 : t8, width, rays[i], q,
                                                width == 4 ? &n4 : &n8);
                    const bool same = q == Query::AnyHit
                                          ? got.found() == want.found()
                                          : std::memcmp(&got, &want, sizeof got) == 0;
                    if (!same) {
                        fmt::print(stderr, "node_width: {} ray {}: the {}-wide walk differs\n",
                                   name, i, width);
                        return 1;
                    }
                }
            }
            std::vector<double> r4, r8, rl;
            std::vector<Hit> sink(rays.size());
            for (int rep = 0; rep < repeat; ++rep) { // the three walks take turns
                for (int width : {4, 8}) {
                    const auto t0 = std::chrono::steady_clock::now();
                    for (std::size_t i = 0; i < rays.size(); ++i)
                        sink[i] = trace<false>(width == 4 ? t4 : t8, width, rays[i], q, nullptr);
                    (width == 4 ? r4 : r8).push_back(rays.size() / seconds_since(t0) / 1e6);
                }
                const auto t0 = std::chrono::steady_clock::now();
                for (std::size_t i = 0; i < rays.size(); ++i)
                    sink[i] = b8.intersect(rays[i], q);
                rl.push_back(rays.size() / seconds_since(t0) / 1e6);
            }
            const double m4 = median(r4), m8 = median(r8);
            const double per = 1.0 / static_cast<double>(rays.size());
            fmt::print("| {} | {} | {:.1f} / {:.1f} | {:.1f} / {:.1f} | {:.2f} | {:.2f} | {:.2f} | "
                       "{:.2f} |\n",
                       name, to_string(kind), n4.nodes * per, n8.nodes * per, n4.packets * per,
                       n8.packets * per, m4, m8, m8 / m4, median(rl));
            std::fflush(stdout);
        }
    }
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception& e) {
        fmt::print(stderr, "node_width: {}\n", e.what());
        return 1;
    }
}
