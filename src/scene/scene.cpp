// SPDX-License-Identifier: MIT
// Scene: picks and builds the accelerator, and runs batch queries in parallel.
#include "accelerators.h"

#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/scene/scene.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tritrace {

Scene::Scene(TriangleMesh mesh, const SceneOptions& options)
    : mesh_(std::move(mesh))
    , options_(options) {
    mesh_.validate();
    if (!mesh_.triangles.empty()) {
        const Aabb b = mesh_.bounds();
        for (int k = 0; k < 3; ++k)
            extent_ = std::max({extent_, std::fabs(b.lo[k]), std::fabs(b.hi[k])});
    }
    Timer timer;
    accel_ = detail::make_accelerator(mesh_, options_);
    build_ms_ = timer.elapsed_ms();
}

Scene::~Scene() = default;
Scene::Scene(Scene&&) noexcept = default;
Scene& Scene::operator=(Scene&&) noexcept = default;

namespace {
// Rays per task: big enough to amortise scheduling, small enough to balance incoherent work.
constexpr std::size_t kBatchGrain = 256;
} // namespace

void Scene::intersect(std::span<const Ray> rays, std::span<Hit> hits, Query q) const {
    if (rays.size() != hits.size())
        throw std::invalid_argument("Scene::intersect: rays and hits differ in size");
    parallel_for(rays.size(), kBatchGrain, [&](std::size_t b, std::size_t e) {
        accel_->intersect(rays.subspan(b, e - b), hits.subspan(b, e - b), q);
    });
}

void Scene::occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const {
    if (rays.size() != occluded.size())
        throw std::invalid_argument("Scene::occluded: rays and occluded differ in size");
    parallel_for(rays.size(), kBatchGrain, [&](std::size_t b, std::size_t e) {
        Hit hits[kBatchGrain]; // chunks are at most kBatchGrain rays
        for (std::size_t c = b; c < e; c += kBatchGrain) {
            const std::size_t n = std::min(e - c, kBatchGrain);
            accel_->intersect(rays.subspan(c, n), std::span<Hit>(hits, n), Query::AnyHit);
            for (std::size_t i = 0; i < n; ++i)
                occluded[c + i] = hits[i].found() ? 1 : 0;
        }
    });
}

} // namespace tritrace
