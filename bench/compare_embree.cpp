// SPDX-License-Identifier: MIT
// tritrace against Intel Embree 3 on the same scenes and rays, side by side in one run: build
// time, bytes per triangle and Mrays/s for primary, diffuse and shadow rays at 1 and 2
// threads. Hits are compared before anything is timed; disagreement fails the run. `--leaks`
// instead counts, for both libraries, the rays through the vertices and edge midpoints of closed
// spheres that find no triangle (the foundation's watertightness test).
#include <tritrace/accel/bvh.h>
#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/render/ray_sets.h>

#if defined(TT_HAVE_TEST_SUPPORT)
#include "../tests/support/generators.h"
#endif

#include <embree3/rtcore.h>
#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

using namespace tritrace;

namespace {

struct Options {
    std::vector<std::string> scenes;
    std::vector<unsigned> threads{1, 2};
    int repeat = 5;
    int width = 1024;
    std::string json_out;
    BvhBuildConfig build;
    bool build_only = false; // time the builds only (more rounds), no ray sets
    bool tritrace_only = false;
    /// Also time Embree's single rays in its robust mode (RTC_SCENE_FLAG_ROBUST: Pluecker
    /// tests that do not leak through shared edges, like tritrace's watertight default).
    bool embree_robust = false;
    /// "avx2": tritrace's AVX2 path against Embree's AVX2 code (`isa=avx2`), as on a CPU
    /// without AVX-512; empty: each library's best for this CPU.
    std::string isa;
    bool leaks = false; // the watertightness count instead of the benchmark
};

std::string g_embree_isa; // Options::isa, for EmbreeScene

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

/// Median milliseconds of each variant over `repeat` rounds, each round running every variant
/// once in turn (after one warm-up round).
std::vector<double> time_interleaved_ms(int repeat, const std::vector<std::function<void()>>& fs) {
    std::vector<std::vector<double>> t(fs.size());
    for (const auto& f : fs)
        f();
    for (int r = 0; r < repeat; ++r)
        for (std::size_t i = 0; i < fs.size(); ++i) {
            Timer timer;
            fs[i]();
            t[i].push_back(timer.elapsed_ms());
        }
    std::vector<double> out;
    for (auto& v : t)
        out.push_back(median(v));
    return out;
}

std::atomic<std::size_t> g_embree_bytes{0};
bool embree_memory_monitor(void*, ssize_t bytes, bool) {
    g_embree_bytes += static_cast<std::size_t>(bytes);
    return true;
}

struct EmbreeScene {
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    double build_ms = 0;
    std::size_t bytes = 0;

    EmbreeScene(const TriangleMesh& mesh, unsigned threads, bool robust = false) {
        std::string cfg = "threads=" + std::to_string(threads);
        if (!g_embree_isa.empty())
            cfg += ",isa=" + g_embree_isa;
        device = rtcNewDevice(cfg.c_str());
        rtcSetDeviceMemoryMonitorFunction(device, embree_memory_monitor, nullptr);
        g_embree_bytes = 0;
        scene = rtcNewScene(device);
        rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
        if (robust)
            rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
        RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
        auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                              RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                              mesh.vertex_count()));
        std::memcpy(v, mesh.vertices.data(), mesh.vertex_count() * sizeof(Vec3));
        auto* idx = static_cast<std::uint32_t*>(
            rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                    3 * sizeof(std::uint32_t), mesh.triangle_count()));
        std::memcpy(idx, mesh.triangles.data(), mesh.triangle_count() * 3 * sizeof(std::uint32_t));
        rtcCommitGeometry(geom);
        rtcAttachGeometry(scene, geom);
        rtcReleaseGeometry(geom);
        const std::size_t before = g_embree_bytes;
        Timer timer;
        rtcCommitScene(scene);
        build_ms = timer.elapsed_ms();
        bytes = g_embree_bytes - before;
    }
    ~EmbreeScene() {
        rtcReleaseScene(scene);
        rtcReleaseDevice(device);
    }
};

RTCRayHit to_embree(const Ray& r) {
    RTCRayHit rh{};
    rh.ray.org_x = r.org.x;
    rh.ray.org_y = r.org.y;
    rh.ray.org_z = r.org.z;
    rh.ray.dir_x = r.dir.x;
    rh.ray.dir_y = r.dir.y;
    rh.ray.dir_z = r.dir.z;
    rh.ray.tnear = r.t_min;
    rh.ray.tfar = r.t_max;
    rh.ray.mask = 0xFFFFFFFFu;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    return rh;
}

constexpr std::size_t kGrain = 1024;

void embree_intersect1(RTCScene s, const std::vector<Ray>& rays, std::vector<float>& t) {
    parallel_for(rays.size(), kGrain, [&](std::size_t b, std::size_t e) {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        for (std::size_t i = b; i < e; ++i) {
            RTCRayHit rh = to_embree(rays[i]);
            rtcIntersect1(s, &ctx, &rh);
            t[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? INFINITY : rh.ray.tfar;
        }
    });
}

void embree_occluded1(RTCScene s, const std::vector<Ray>& rays, std::vector<float>& t) {
    parallel_for(rays.size(), kGrain, [&](std::size_t b, std::size_t e) {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        for (std::size_t i = b; i < e; ++i) {
            RTCRay r = to_embree(rays[i]).ray;
            rtcOccluded1(s, &ctx, &r);
            t[i] = r.tfar < 0 ? 1.0f : 0.0f;
        }
    });
}

void embree_intersect16(RTCScene s, const std::vector<Ray>& rays, std::vector<float>& t,
                        bool coherent) {
    parallel_for((rays.size() + 15) / 16, kGrain / 16, [&](std::size_t b, std::size_t e) {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        ctx.flags =
            coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
        alignas(64) RTCRayHit16 rh;
        alignas(64) int valid[16];
        for (std::size_t p = b; p < e; ++p) {
            for (int l = 0; l < 16; ++l) {
                const std::size_t i = p * 16 + l;
                valid[l] = i < rays.size() ? -1 : 0;
                const Ray& r = rays[std::min(i, rays.size() - 1)];
                rh.ray.org_x[l] = r.org.x;
                rh.ray.org_y[l] = r.org.y;
                rh.ray.org_z[l] = r.org.z;
                rh.ray.dir_x[l] = r.dir.x;
                rh.ray.dir_y[l] = r.dir.y;
                rh.ray.dir_z[l] = r.dir.z;
                rh.ray.tnear[l] = r.t_min;
                rh.ray.tfar[l] = r.t_max;
                rh.ray.time[l] = 0;
                rh.ray.mask[l] = 0xFFFFFFFFu;
                rh.ray.id[l] = 0;
                rh.ray.flags[l] = 0;
                rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
            }
            rtcIntersect16(valid, s, &ctx, &rh);
            for (int l = 0; l < 16; ++l) {
                const std::size_t i = p * 16 + l;
                if (i < rays.size())
                    t[i] = rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID ? INFINITY : rh.ray.tfar[l];
            }
        }
    });
}

void embree_occluded1m(RTCScene s, const std::vector<Ray>& rays, std::vector<float>& t) {
    parallel_for(rays.size(), kGrain, [&](std::size_t b, std::size_t e) {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
        std::vector<RTCRay> buf(e - b);
        for (std::size_t i = b; i < e; ++i)
            buf[i - b] = to_embree(rays[i]).ray;
        rtcOccluded1M(s, &ctx, buf.data(), static_cast<unsigned>(buf.size()), sizeof(RTCRay));
        for (std::size_t i = b; i < e; ++i)
            t[i] = buf[i - b].tfar < 0 ? 1.0f : 0.0f;
    });
}

/// tritrace's single-ray API, one call per ray, split over threads like Embree's.
void tt_single(const Bvh& bvh, const std::vector<Ray>& rays, std::vector<Hit>& hits, Query q) {
    parallel_for(rays.size(), kGrain, [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i)
            hits[i] = bvh.intersect(rays[i], q);
    });
}

/// tritrace's batch API over each chunk.
void tt_batch(const Bvh& bvh, const std::vector<Ray>& rays, std::vector<Hit>& hits, Query q) {
    parallel_for(rays.size(), kGrain, [&](std::size_t b, std::size_t e) {
        bvh.intersect(std::span<const Ray>(rays).subspan(b, e - b),
                      std::span<Hit>(hits).subspan(b, e - b), q);
    });
}

/// Fraction of rays where the two disagree beyond float tolerance (hit vs miss, or t).
double disagreement(const std::vector<Hit>& tt, const std::vector<float>& em, bool occlusion) {
    std::size_t bad = 0;
    for (std::size_t i = 0; i < tt.size(); ++i) {
        if (occlusion) {
            bad += (tt[i].found() != (em[i] != 0.0f));
        } else if (tt[i].found() != std::isfinite(em[i])) {
            ++bad;
        } else if (tt[i].found() &&
                   std::fabs(tt[i].t - em[i]) > 1e-3f * std::max(1.0f, std::fabs(em[i]))) {
            ++bad;
        }
    }
    return tt.empty() ? 0.0 : double(bad) / double(tt.size());
}

} // namespace

#if defined(TT_HAVE_TEST_SUPPORT)
/// `--leaks`: rays from points inside closed icospheres through every vertex and edge midpoint
/// (test::for_each_vertex_and_edge_midpoint, as the watertightness tests shoot them), t in
/// [0, inf): each must hit. Prints, per sphere, how many found nothing with tritrace's default
/// BVH, Embree's default scene and Embree's robust scene, for closest-hit and any-hit queries.
/// Spheres: the unit one of 5,120 triangles (the kernel tests') and the robustness tests' four
/// of 1,280 at extreme and mixed scales. With --isa avx2, both on their AVX2 code. Exit 1 if
/// tritrace leaks.
int count_leaks(const Options& opt) {
    struct Sphere {
        const char* name;
        int level;
        float radius;
        Vec3 centre;
        std::vector<Vec3> from; // in units of the radius, from the centre
    };
    const std::vector<Sphere> spheres = {
        {"unit, 5,120 triangles",
         4,
         1.0f,
         {0, 0, 0},
         {{0, 0, 0}, {0.1f, -0.2f, 0.3f}, {-0.5f, 0.4f, 0.1f}}},
        {"radius 1e3 at 1e5", 3, 1e3f, {1e5f, -1e5f, 3e5f}, {{0, 0, 0}, {0.3f, -0.2f, 0.1f}}},
        {"radius 1e-5", 3, 1e-5f, {0, 0, 0}, {{0, 0, 0}, {0.3f, -0.2f, 0.1f}}},
        {"radius 1e-3 at 1e4", 3, 1e-3f, {1e4f, 1e4f, -1e4f}, {{0, 0, 0}, {0.3f, -0.2f, 0.1f}}},
        {"triangles of 1e-8", 3, 5e-8f, {1e-7f, 0, 0}, {{0, 0, 0}, {0.3f, -0.2f, 0.1f}}},
    };
    fmt::print("| sphere | rays | tritrace closest / any | Embree closest / any | Embree robust "
               "closest / any |\n|---|---:|---:|---:|---:|\n");
    std::size_t tt_total = 0;
    for (const Sphere& sp : spheres) {
        const TriangleMesh mesh = test::make_icosphere(sp.level, sp.radius, sp.centre);
        std::vector<Ray> rays;
        for (const Vec3& off : sp.from) {
            const Vec3 from = sp.centre + off * sp.radius;
            test::for_each_vertex_and_edge_midpoint(mesh, [&](const Vec3& target) {
                Ray r;
                r.org = from;
                r.dir = target - from;
                rays.push_back(r);
            });
        }
        Bvh bvh = Bvh::build(mesh);
        if (opt.isa == "avx2")
            bvh.set_simd_path(SimdPath::Avx2);
        std::vector<Hit> hits(rays.size());
        std::size_t counts[6] = {};
        for (int q = 0; q < 2; ++q) {
            tt_single(bvh, rays, hits, q ? Query::AnyHit : Query::Closest);
            for (const Hit& h : hits)
                counts[q] += h.found() ? 0 : 1;
        }
        for (int robust = 0; robust < 2; ++robust) {
            const EmbreeScene em(mesh, 1, robust == 1);
            std::vector<float> t(rays.size());
            embree_intersect1(em.scene, rays, t);
            for (float x : t)
                counts[2 + 2 * robust] += std::isinf(x) ? 1 : 0;
            embree_occluded1(em.scene, rays, t);
            for (float x : t)
                counts[3 + 2 * robust] += x > 0 ? 0 : 1;
        }
        tt_total += counts[0] + counts[1];
        fmt::print("| {} | {} | {} / {} | {} / {} | {} / {} |\n", sp.name, rays.size(), counts[0],
                   counts[1], counts[2], counts[3], counts[4], counts[5]);
    }
    return tt_total == 0 ? 0 : 1;
}
#endif

int main(int argc, char** argv) {
    Options opt;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                fmt::print(stderr, "compare_embree: {} needs a value\n", a);
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--repeat")
            opt.repeat = std::stoi(next());
        else if (a == "--width")
            opt.width = std::stoi(next());
        else if (a == "--json")
            opt.json_out = next();
        else if (a == "--build-only")
            opt.build_only = true;
        else if (a == "--tritrace-only")
            opt.tritrace_only = true;
        else if (a == "--embree-robust")
            opt.embree_robust = true;
        else if (a == "--leaks")
            opt.leaks = true;
        else if (a == "--isa") {
            opt.isa = next();
            if (opt.isa != "avx2") {
                fmt::print(stderr, "compare_embree: --isa takes avx2 (got '{}')\n", opt.isa);
                return 2;
            }
            if (!simd_path_supported(SimdPath::Avx2)) {
                fmt::print(stderr, "compare_embree: --isa avx2: this CPU has no AVX2\n");
                return 2;
            }
            g_embree_isa = opt.isa;
        } else if (a == "--leaf")
            opt.build.max_leaf_size = std::stoul(next());
        else if (a == "--traversal-cost")
            opt.build.traversal_cost = std::stof(next());
        else if (a == "--quality") {
            const std::string q = next();
            opt.build.quality = q == "fast"   ? BuildQuality::Fast
                                : q == "high" ? BuildQuality::High
                                              : BuildQuality::Medium;
        } else if (a == "--threads") {
            opt.threads.clear();
            std::string s = next();
            for (std::size_t p = 0; p < s.size();) {
                const std::size_t c = s.find(',', p);
                opt.threads.push_back(static_cast<unsigned>(std::stoul(s.substr(p, c - p))));
                p = c == std::string::npos ? s.size() : c + 1;
            }
        } else if (a == "-h" || a == "--help") {
            fmt::print(
                "usage: compare_embree [--threads 1,2] [--repeat K] [--width W] [--json OUT]\n"
                "                      [--build-only] [--tritrace-only] [--embree-robust]\n"
                "                      [--isa avx2] [--leaf N] [--traversal-cost C]\n"
                "                      [--quality fast|medium|high] SCENE...\n"
                "       compare_embree --leaks   (watertightness of both libraries)\n");
            return 0;
        } else
            opt.scenes.push_back(a);
    }
    if (opt.leaks) {
#if defined(TT_HAVE_TEST_SUPPORT)
        return count_leaks(opt);
#else
        fmt::print(stderr,
                   "compare_embree: --leaks needs the test support library (TT_BUILD_TESTS=ON)\n");
        return 2;
#endif
    }
    if (opt.scenes.empty()) {
        fmt::print(stderr, "compare_embree: no scenes given (--help)\n");
        return 2;
    }
    nlohmann::json all = nlohmann::json::array();
    const unsigned max_threads = *std::max_element(opt.threads.begin(), opt.threads.end());
    bool failed = false;
    for (const std::string& path : opt.scenes) {
        auto mesh = load_mesh(path);
        if (!mesh) {
            fmt::print(stderr, "compare_embree: {}\n", mesh.error().to_string());
            return 1;
        }
        const std::string name = path.substr(path.find_last_of('/') + 1);
        fmt::print(stderr, "== {} ({} triangles)\n", name, mesh->triangle_count());
        nlohmann::json rec{{"scene", name}, {"triangles", mesh->triangle_count()}};

        // Builds, with the largest thread count, taking turns; the median of 3 (7 with
        // --build-only) to tame noise.
        std::vector<double> tt_build, em_build;
        std::unique_ptr<Bvh> bvh;
        std::unique_ptr<EmbreeScene> em;
        for (int k = 0; k < (opt.build_only ? 7 : 3); ++k) {
            with_thread_limit(max_threads, [&] {
                // The previous round's tree is freed first, outside the timing, as Embree's
                // scene is (em.reset() below); freeing it after the build had put the unmapping
                // of its 100+ MiB inside tritrace's time.
                bvh.reset();
                Timer timer;
                bvh = std::make_unique<Bvh>(Bvh::build(*mesh, opt.build));
                tt_build.push_back(timer.elapsed_ms());
                if (opt.isa == "avx2")
                    bvh->set_simd_path(SimdPath::Avx2);
                if (opt.build_only) {
                    const BvhBuildTimes t = bvh->build_times();
                    fmt::print(
                        stderr,
                        "  tritrace {:.1f} ms (prepare {:.1f}, SAH {:.1f}, collapse {:.1f})\n",
                        tt_build.back(), t.prepare_ms, t.sah_ms, t.collapse_ms);
                }
            });
            em.reset();
            em = std::make_unique<EmbreeScene>(*mesh, max_threads);
            em_build.push_back(em->build_ms);
        }
        rec["build_ms"] = {{"tritrace", median(tt_build)}, {"embree", median(em_build)}};
        rec["bytes_per_triangle"] = {
            {"tritrace", double(bvh->memory_bytes()) / double(mesh->triangle_count())},
            {"embree", double(em->bytes) / double(mesh->triangle_count())}};
        rec["simd_path"] = std::string(to_string(bvh->simd_path()));
        rec["embree_isa"] = g_embree_isa.empty() ? std::string("default") : g_embree_isa;
        if (opt.build_only) {
            fmt::print("{}: build ms tritrace {:.1f} embree {:.1f} (ratio {:.2f}); bytes/tri "
                       "tritrace {:.1f} embree {:.1f}\n",
                       name, median(tt_build), median(em_build),
                       median(tt_build) / median(em_build),
                       rec["bytes_per_triangle"]["tritrace"].get<double>(),
                       rec["bytes_per_triangle"]["embree"].get<double>());
            all.push_back(rec);
            continue;
        }

        std::unique_ptr<EmbreeScene> robust;
        if (opt.embree_robust && !opt.tritrace_only)
            robust = std::make_unique<EmbreeScene>(*mesh, max_threads, true);

        // Ray sets from the same camera and light.
        const Scene scene(*mesh);
        const Camera camera(Camera::frame(mesh->bounds(), opt.width, opt.width));
        const std::vector<Ray> primary = make_primary_rays(camera);
        const std::vector<Ray> diffuse = make_secondary_rays(scene, primary, RaySetKind::Diffuse);
        const std::vector<Ray> shadow = make_secondary_rays(scene, primary, RaySetKind::Shadow);
        struct Set {
            const char* name;
            const std::vector<Ray>* rays;
            bool occlusion;
        };
        for (const Set& set : {Set{"primary", &primary, false}, Set{"diffuse", &diffuse, false},
                               Set{"shadow", &shadow, true}}) {
            const std::vector<Ray>& rays = *set.rays;
            const Query q = set.occlusion ? Query::AnyHit : Query::Closest;
            std::vector<Hit> hits(rays.size());
            std::vector<float> et(rays.size());
            // Agreement first.
            tt_batch(*bvh, rays, hits, q);
            if (set.occlusion)
                embree_occluded1(em->scene, rays, et);
            else
                embree_intersect1(em->scene, rays, et);
            const double dis = disagreement(hits, et, set.occlusion);
            nlohmann::json sj{{"rays", rays.size()}, {"disagreement", dis}};
            if (robust) {
                if (set.occlusion)
                    embree_occluded1(robust->scene, rays, et);
                else
                    embree_intersect1(robust->scene, rays, et);
                sj["disagreement_robust"] = disagreement(hits, et, set.occlusion);
            }
            if (dis > 1e-3) {
                fmt::print(stderr, "  {}: tritrace and Embree disagree on {:.4f}% of rays: FAIL\n",
                           set.name, 100 * dis);
                failed = true;
            }
            for (unsigned th : opt.threads) {
                auto mrays = [&](double ms) {
                    return ms > 0 ? double(rays.size()) / (ms * 1e3) : 0.0;
                };
                nlohmann::json tj;
                with_thread_limit(th, [&] {
                    // The variants take turns, one run each per round, so that a drift in
                    // machine speed (this VM's can reach 40% over minutes) hits all alike.
                    const bool coherent = std::string(set.name) == "primary";
                    std::vector<std::function<void()>> variants{
                        [&] { tt_single(*bvh, rays, hits, q); },
                        [&] { tt_batch(*bvh, rays, hits, q); }};
                    if (!opt.tritrace_only) {
                        if (set.occlusion) {
                            variants.push_back([&] { embree_occluded1(em->scene, rays, et); });
                            variants.push_back([&] { embree_occluded1m(em->scene, rays, et); });
                        } else {
                            variants.push_back([&] { embree_intersect1(em->scene, rays, et); });
                            variants.push_back(
                                [&] { embree_intersect16(em->scene, rays, et, coherent); });
                        }
                        if (robust)
                            variants.push_back([&] {
                                if (set.occlusion)
                                    embree_occluded1(robust->scene, rays, et);
                                else
                                    embree_intersect1(robust->scene, rays, et);
                            });
                    }
                    const std::vector<double> ms = time_interleaved_ms(opt.repeat, variants);
                    tj["tritrace_single"] = mrays(ms[0]);
                    tj["tritrace_batch"] = mrays(ms[1]);
                    tj["embree_single"] = ms.size() > 2 ? mrays(ms[2]) : 0.0;
                    tj["embree_best"] = ms.size() > 3 ? mrays(ms[3]) : 0.0;
                    tj["embree_single_robust"] = ms.size() > 4 ? mrays(ms[4]) : 0.0;
                    tj["embree_best_mode"] = opt.tritrace_only ? "skipped"
                                             : set.occlusion   ? "rtcOccluded1M"
                                             : coherent        ? "rtcIntersect16 coherent"
                                                               : "rtcIntersect16";
                });
                fmt::print(stderr,
                           "  {:8s} {}T: tritrace {:7.2f} single {:7.2f} batch | embree {:7.2f} "
                           "single {:7.2f} best {:7.2f} robust single\n",
                           set.name, th, tj["tritrace_single"].get<double>(),
                           tj["tritrace_batch"].get<double>(), tj["embree_single"].get<double>(),
                           tj["embree_best"].get<double>(),
                           tj["embree_single_robust"].get<double>());
                sj["threads_" + std::to_string(th)] = tj;
            }
            rec[set.name] = sj;
        }
        fmt::print(
            stderr,
            "  build ms: tritrace {:.1f} embree {:.1f}; bytes/tri: tritrace {:.1f} embree {:.1f}\n",
            rec["build_ms"]["tritrace"].get<double>(), rec["build_ms"]["embree"].get<double>(),
            rec["bytes_per_triangle"]["tritrace"].get<double>(),
            rec["bytes_per_triangle"]["embree"].get<double>());
        all.push_back(rec);
    }
    const std::string text = all.dump(2);
    if (!opt.json_out.empty()) {
        std::ofstream(opt.json_out) << text << "\n";
    } else {
        fmt::print("{}\n", text);
    }
    return failed ? 1 : 0;
}
