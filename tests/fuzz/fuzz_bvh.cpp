// SPDX-License-Identifier: MIT
// libFuzzer target for Bvh::load: any file must be refused with an Error or give a BVH whose
// traversal stays in bounds (under ASan) on every SIMD path, single rays and batches, closest
// and any hit. The mesh is fixed, so mutations of the seed (tests/fuzz/corpus/bvh, a saved BVH
// of this mesh) pass the mesh-hash check; the payload's checksum is set to match each input
// (as a crafted file's would be), so they also reach the node and packet checks.
#include <tritrace/accel/bvh.h>
#include <tritrace/core/file.h>
#include <tritrace/core/hash.h>

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <vector>

namespace {

/// 120 triangles from a fixed linear congruential sequence: a few nodes and leaves.
tritrace::TriangleMesh fuzz_mesh() {
    tritrace::TriangleMesh m;
    std::uint32_t state = 12345;
    auto next = [&state] {
        state = state * 1664525u + 1013904223u;
        return static_cast<float>(state >> 8) / static_cast<float>(1u << 24) * 2.0f - 1.0f;
    };
    for (std::uint32_t i = 0; i < 120; ++i) {
        const tritrace::Vec3 c{next(), next(), next()};
        for (int k = 0; k < 3; ++k)
            m.vertices.push_back(c + tritrace::Vec3{0.3f * next(), 0.3f * next(), 0.3f * next()});
        m.triangles.push_back({3 * i, 3 * i + 1, 3 * i + 2});
    }
    return m;
}

std::vector<tritrace::Ray> fuzz_rays() {
    std::vector<tritrace::Ray> rays;
    for (int i = 0; i < 64; ++i) {
        const float a = 0.1f * static_cast<float>(i);
        tritrace::Ray r;
        r.org = {2.0f * (i % 2 ? 1.0f : -1.0f), 0.3f * static_cast<float>(i % 5) - 0.6f, -2.0f};
        r.dir = tritrace::Vec3{0.0f, 0.0f, 0.0f} - r.org + tritrace::Vec3{0.2f * a, -0.1f * a, 0};
        r.t_min = i % 7 == 0 ? -1.0f : 0.0f;
        rays.push_back(r);
    }
    return rays;
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const tritrace::TriangleMesh mesh = fuzz_mesh();
    static const std::vector<tritrace::Ray> rays = fuzz_rays();
    static const std::string path = "/tmp/tritrace_fuzz_bvh_" + std::to_string(::getpid());
    std::vector<std::uint8_t> file(data, data + size);
    constexpr std::size_t kHeader = 64, kHashAt = 56; // FileHeader in src/accel/bvh_io.cpp
    if (size >= kHeader) {
        const std::uint64_t h = tritrace::hash_bytes(file.data() + kHeader, size - kHeader);
        std::memcpy(file.data() + kHashAt, &h, sizeof h);
    }
    if (!tritrace::write_file_atomically(path, file))
        return 0;
    auto bvh = tritrace::Bvh::load(path, mesh);
    if (!bvh) {
        volatile std::size_t n = bvh.error().to_string().size();
        (void)n;
        return 0;
    }
    std::vector<tritrace::Hit> hits(rays.size());
    for (tritrace::SimdPath p :
         {tritrace::SimdPath::Scalar, tritrace::SimdPath::Avx2, tritrace::SimdPath::Avx512}) {
        if (!tritrace::simd_path_supported(p))
            continue;
        bvh->set_simd_path(p);
        for (tritrace::Query q : {tritrace::Query::Closest, tritrace::Query::AnyHit}) {
            bvh->intersect(rays, hits, q);
            for (const tritrace::Ray& r : rays) {
                volatile bool found = bvh->intersect(r, q).found();
                (void)found;
            }
        }
    }
    return 0;
}
