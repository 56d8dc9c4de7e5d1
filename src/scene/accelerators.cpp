// SPDX-License-Identifier: MIT
// Adapters from the accelerator templates to Scene's runtime interface.
#include "accelerators.h"

#include <tritrace/accel/brute_force.h>

namespace tritrace::detail {
namespace {

template <template <typename> class Kernel>
class BruteForceAccel final : public Accelerator {
public:
    explicit BruteForceAccel(const TriangleMesh& mesh) : brute_(mesh) {}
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

std::unique_ptr<Accelerator> make_brute_force(const TriangleMesh& mesh, KernelKind kernel) {
    switch (kernel) {
    case KernelKind::Moller: return std::make_unique<BruteForceAccel<MollerKernel>>(mesh);
    case KernelKind::Seed: return std::make_unique<BruteForceAccel<SeedKernel>>(mesh);
    case KernelKind::Watertight: break;
    }
    return std::make_unique<BruteForceAccel<WatertightKernel>>(mesh);
}

} // namespace

std::unique_ptr<Accelerator> make_accelerator(const TriangleMesh& mesh,
                                              const SceneOptions& options) {
    return make_brute_force(mesh, options.kernel);
}

} // namespace tritrace::detail
