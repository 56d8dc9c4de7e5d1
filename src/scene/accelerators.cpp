// SPDX-License-Identifier: MIT
// Adapters from the accelerator templates to Scene's runtime interface.
#include "accelerators.h"

#include <tritrace/accel/brute_force.h>
#include <tritrace/accel/bvh.h>
#include <tritrace/accel/traverse.h>

namespace tritrace::detail {
namespace {

template <template <typename> class Kernel>
class BruteForceAccel final : public Accelerator {
public:
    explicit BruteForceAccel(const TriangleMesh& mesh)
        : brute_(mesh) {}
    Hit intersect(const Ray& ray, Query q) const noexcept override {
        return q == Query::Closest ? brute_.template intersect<Query::Closest>(ray)
                                   : brute_.template intersect<Query::AnyHit>(ray);
    }
    std::size_t memory_bytes() const noexcept override {
        return brute_.triangle_count() * sizeof(typename Kernel<float>::Record);
    }

private:
    BruteForce<Kernel, float> brute_;
};

/// The BVH with its built-in SIMD watertight test.
class BvhAccel final : public Accelerator {
public:
    explicit BvhAccel(Bvh bvh)
        : bvh_(std::move(bvh)) {}
    Hit intersect(const Ray& ray, Query q) const noexcept override {
        return bvh_.intersect(ray, q);
    }
    void intersect(std::span<const Ray> rays, std::span<Hit> hits, Query q) const override {
        bvh_.intersect(rays, hits, q);
    }
    std::size_t memory_bytes() const noexcept override { return bvh_.memory_bytes(); }
    const Bvh* bvh() const noexcept override { return &bvh_; }

private:
    Bvh bvh_;
};

/// The same BVH walked by the generic traversal with another kernel's per-triangle records
/// (for measuring kernels in one tree; not SIMD).
template <template <typename> class Kernel>
class BvhKernelAccel final : public Accelerator {
public:
    BvhKernelAccel(const TriangleMesh& mesh, const BvhBuildConfig& config)
        : bvh_(Bvh::build(mesh, config)) {
        records_.reserve(mesh.triangle_count());
        for (std::size_t i = 0; i < mesh.triangle_count(); ++i) {
            const auto c = mesh.corners(i);
            records_.push_back(Kernel<float>::prepare(c[0], c[1], c[2]));
        }
    }
    Hit intersect(const Ray& ray, Query q) const noexcept override {
        const auto rd = Kernel<float>::prepare(ray);
        auto test = [&](std::uint32_t prim, float t_max, Crossing<float>& c) {
            return Kernel<float>::intersect(records_[prim], ray, rd, t_max, c);
        };
        return q == Query::Closest ? traverse<Query::Closest>(bvh_, ray, test)
                                   : traverse<Query::AnyHit>(bvh_, ray, test);
    }
    std::size_t memory_bytes() const noexcept override {
        return bvh_.nodes().size_bytes() + bvh_.packets().size() * 4 * sizeof(std::uint32_t) +
               records_.size() * sizeof(typename Kernel<float>::Record);
    }
    const Bvh* bvh() const noexcept override { return &bvh_; }

private:
    Bvh bvh_;
    std::vector<typename Kernel<float>::Record> records_;
};

std::unique_ptr<Accelerator> make_brute_force(const TriangleMesh& mesh, KernelKind kernel) {
    switch (kernel) {
    case KernelKind::Moller:
        return std::make_unique<BruteForceAccel<MollerKernel>>(mesh);
    case KernelKind::Seed:
        return std::make_unique<BruteForceAccel<SeedKernel>>(mesh);
    case KernelKind::Watertight:
        break;
    }
    return std::make_unique<BruteForceAccel<WatertightKernel>>(mesh);
}

} // namespace

std::unique_ptr<Accelerator> make_accelerator(const TriangleMesh& mesh,
                                              const SceneOptions& options) {
    if (options.accel == AccelKind::BruteForce)
        return make_brute_force(mesh, options.kernel);
    BvhBuildConfig config;
    config.quality = options.bvh_quality;
    switch (options.kernel) {
    case KernelKind::Moller:
        return std::make_unique<BvhKernelAccel<MollerKernel>>(mesh, config);
    case KernelKind::Seed:
        return std::make_unique<BvhKernelAccel<SeedKernel>>(mesh, config);
    case KernelKind::Watertight:
        break;
    }
    if (options.bvh_cache.empty())
        return std::make_unique<BvhAccel>(Bvh::build(mesh, config));
    auto cached = Bvh::load(options.bvh_cache, mesh);
    if (cached) {
        auto accel = std::make_unique<BvhAccel>(std::move(*cached));
        accel->cache_status = "loaded";
        return accel;
    }
    auto accel = std::make_unique<BvhAccel>(Bvh::build(mesh, config));
    // A missing cache is the normal first run; anything else is worth reporting.
    const bool missing = cached.error().message.rfind("cannot open", 0) == 0;
    const auto saved = static_cast<const BvhAccel&>(*accel).bvh()->save(options.bvh_cache);
    if (!saved)
        accel->cache_status = "built; not saved: " + saved.error().to_string();
    else if (missing)
        accel->cache_status = "built and saved";
    else
        accel->cache_status = "built and saved; not loaded: " + cached.error().to_string();
    return accel;
}

} // namespace tritrace::detail
