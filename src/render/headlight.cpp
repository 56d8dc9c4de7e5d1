// SPDX-License-Identifier: MIT
// Headlight renderer: primary rays in row batches through Scene's batch query.
#include <tritrace/core/parallel.h>
#include <tritrace/render/headlight.h>

#include <atomic>
#include <cmath>
#include <mutex>

namespace tritrace {

bool render_headlight(const Scene& scene, const Camera& camera, Image& image,
                      const HeadlightOptions& opt) {
    const int w = camera.width(), h = camera.height();
    image = Image(w, h);
    const TriangleMesh& mesh = scene.mesh();
    std::atomic<int> rows_done{0};
    std::atomic<bool> stop{false};
    std::mutex progress_mutex;
    parallel_for(static_cast<std::size_t>(h), 1, [&](std::size_t y0, std::size_t y1) {
        std::vector<Ray> rays(static_cast<std::size_t>(w));
        std::vector<Hit> hits(rays.size());
        for (std::size_t y = y0; y < y1; ++y) {
            if (stop.load(std::memory_order_relaxed) || (opt.cancelled && opt.cancelled())) {
                stop = true;
                return;
            }
            for (int x = 0; x < w; ++x)
                rays[x] = camera.generate_ray(x, static_cast<int>(y));
            scene.intersect(rays, hits); // a row is coherent: the batch path traces it in packets
            for (int x = 0; x < w; ++x) {
                Vec3 c = opt.background;
                if (hits[x].found()) {
                    const auto p = mesh.corners(hits[x].prim);
                    const Vec3 n = cross(p[1] - p[0], p[2] - p[0]);
                    const float denom = length(n) * length(rays[x].dir);
                    const float cosine = denom > 0 ? std::fabs(dot(n, rays[x].dir)) / denom : 0.0f;
                    c = opt.surface * (opt.ambient + (1.0f - opt.ambient) * cosine);
                }
                image.at(x, static_cast<int>(y)) = c;
            }
            const int done = ++rows_done;
            if (opt.progress && (done % 16 == 0 || done == h)) {
                std::lock_guard lock(progress_mutex);
                opt.progress(static_cast<float>(done) / static_cast<float>(h));
            }
        }
    });
    return !stop;
}

} // namespace tritrace
