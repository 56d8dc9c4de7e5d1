// SPDX-License-Identifier: MIT
// The library side of bench/ab.sh: built into a shared object once per revision of tritrace,
// against that revision's headers and libraries, so that ab_driver can load two revisions into
// one process and time them in turn. The C interface below is all the driver sees; it is the
// only part that must stay stable across revisions.
#include <tritrace/accel/bvh.h>
#include <tritrace/core/hash.h>
#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/render/ray_sets.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <vector>

using namespace tritrace;

namespace {

struct Bench {
    TriangleMesh mesh;
    std::unique_ptr<Bvh> bvh;
    std::vector<Ray> sets[3]; // primary, diffuse, shadow
    std::vector<Hit> hits;
    double build_ms = 0;
};

/// Builds `b.mesh`'s BVH (default settings) into `b.bvh`; returns the milliseconds taken.
double build(Bench& b) {
    b.bvh.reset();
    const Timer timer;
    b.bvh = std::make_unique<Bvh>(Bvh::build(b.mesh, {}));
    return timer.elapsed_ms();
}

/// The same ray sets as bench/compare_embree: a width x width camera framing the bounds, one
/// cosine-weighted bounce per primary hit, a shadow ray per primary hit.
Bench* load(const char* path, int width) {
    auto b = std::make_unique<Bench>();
    Expected<TriangleMesh> loaded = load_mesh(path);
    if (!loaded)
        throw std::runtime_error(loaded.error().to_string());
    b->mesh = std::move(*loaded);
    b->build_ms = build(*b);
    const Scene scene(b->mesh);
    const Camera camera(Camera::frame(b->mesh.bounds(), width, width));
    b->sets[0] = make_primary_rays(camera);
    b->sets[1] = make_secondary_rays(scene, b->sets[0], RaySetKind::Diffuse);
    // TT_AB_LIGHT=sx,sy,sz scales the default light's offset from the scene's centre axis by
    // axis (-1,1,-1: the light mirrored to the other side), for orders of work that may depend
    // on where the shadow rays point.
    std::optional<Vec3> light;
    if (const char* e = std::getenv("TT_AB_LIGHT")) {
        float sx = 1, sy = 1, sz = 1;
        std::sscanf(e, "%f,%f,%f", &sx, &sy, &sz);
        const Aabb bb = b->mesh.bounds();
        const Vec3 c = bb.center(), d = default_light(bb) - c;
        light = c + Vec3{sx * d.x, sy * d.y, sz * d.z};
    }
    b->sets[2] = make_secondary_rays(scene, b->sets[0], RaySetKind::Shadow, 1, light);
    return b.release();
}

} // namespace

extern "C" {

/// Loads a scene, builds its BVH and makes the three ray sets; null (and a message on stderr)
/// on failure.
__attribute__((visibility("default"))) void* tt_ab_load(const char* path, int width,
                                                        double* build_ms) {
    try {
        Bench* b = load(path, width);
        *build_ms = b->build_ms;
        return b;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "tt_ab_load: %s: %s\n", path, e.what());
        return nullptr;
    }
}

__attribute__((visibility("default"))) void tt_ab_free(void* bench) {
    delete static_cast<Bench*>(bench);
}

/// Builds the scene's BVH again (default settings) on `threads` threads; returns the seconds
/// the build took. The new BVH replaces the old one.
__attribute__((visibility("default"))) double tt_ab_build(void* bench, unsigned threads) {
    double ms = 0;
    with_thread_limit(threads, [&] { ms = build(*static_cast<Bench*>(bench)); });
    return ms * 1e-3;
}

/// Rays in set `set` (0 primary, 1 diffuse, 2 shadow).
__attribute__((visibility("default"))) std::size_t tt_ab_rays(void* bench, int set) {
    return static_cast<Bench*>(bench)->sets[set].size();
}

/// Traces every `stride`-th ray of set `set` once (shadow rays as any-hit queries, the others
/// closest-hit), one call per ray (batch = 0) or through the batch API in chunks of 1024
/// (batch = 1), on `threads` threads; returns the seconds taken and the digest of the hits.
__attribute__((visibility("default"))) double tt_ab_trace(void* bench, int set, int batch,
                                                          unsigned threads, std::size_t stride,
                                                          std::uint64_t* hit_digest) {
    Bench& b = *static_cast<Bench*>(bench);
    const Query q = set == 2 ? Query::AnyHit : Query::Closest;
    std::vector<Ray> picked;
    std::span<const Ray> rays(b.sets[set]);
    if (stride > 1) {
        for (std::size_t i = 0; i < rays.size(); i += stride)
            picked.push_back(rays[i]);
        rays = picked;
    }
    b.hits.assign(rays.size(), Hit{});
    std::span<Hit> hits(b.hits);
    double seconds = 0;
    with_thread_limit(threads, [&] {
        const Timer timer;
        parallel_for(rays.size(), 1024, [&](std::size_t lo, std::size_t hi) {
            if (batch) {
                b.bvh->intersect(rays.subspan(lo, hi - lo), hits.subspan(lo, hi - lo), q);
            } else {
                for (std::size_t i = lo; i < hi; ++i)
                    hits[i] = b.bvh->intersect(rays[i], q);
            }
        });
        seconds = timer.elapsed_ms() * 1e-3;
    });
    *hit_digest = hash_bytes(hits.data(), hits.size_bytes()); // Hit has no padding
    return seconds;
}

} // extern "C"
