// SPDX-License-Identifier: MIT
// One single-ray pass of a benchmark ray set through tritrace or Embree, for valgrind's
// simulators (bench/jump_sim.sh): the pass is the function trace_pass, which the script
// collects alone, so the build and the ray generation do not count.
//   Usage: jump_sim SCENE tritrace|embree diffuse|shadow
#include <tritrace/accel/bvh.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/render/camera.h>
#include <tritrace/render/ray_sets.h>
#include <tritrace/scene/scene.h>

#include <embree3/rtcore.h>

#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

using namespace tritrace;

namespace {

/// The pass (not inlined, so valgrind can collect it by name); returns the number of hits.
__attribute__((noinline)) std::size_t trace_pass(const std::vector<Ray>& rays,
                                                 const std::function<bool(const Ray&)>& trace) {
    std::size_t hits = 0;
    for (const Ray& r : rays)
        hits += trace(r) ? 1 : 0;
    return hits;
}

int usage() {
    std::fprintf(stderr, "usage: jump_sim SCENE tritrace|embree diffuse|shadow\n");
    return 2;
}

} // namespace

int main(int argc, char** argv) {
    if (argc != 4)
        return usage();
    const std::string lib = argv[2], set = argv[3];
    if ((lib != "tritrace" && lib != "embree") || (set != "diffuse" && set != "shadow"))
        return usage();
    auto mesh = load_mesh(argv[1]);
    if (!mesh) {
        std::fprintf(stderr, "jump_sim: %s\n", mesh.error().to_string().c_str());
        return 1;
    }
    const bool shadow = set == "shadow";
    const Scene scene(*mesh);
    const Camera camera(Camera::frame(mesh->bounds(), 1024, 1024));
    const std::vector<Ray> rays = make_secondary_rays(
        scene, make_primary_rays(camera), shadow ? RaySetKind::Shadow : RaySetKind::Diffuse);
    std::size_t hits = 0;
    if (lib == "tritrace") {
        const Bvh bvh = Bvh::build(*mesh);
        const Query q = shadow ? Query::AnyHit : Query::Closest;
        hits = trace_pass(rays, [&](const Ray& r) { return bvh.intersect(r, q).found(); });
    } else {
        RTCDevice device = rtcNewDevice("threads=1");
        RTCScene s = rtcNewScene(device);
        rtcSetSceneBuildQuality(s, RTC_BUILD_QUALITY_MEDIUM);
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
        std::memcpy(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                            sizeof(Vec3), mesh->vertex_count()),
                    mesh->vertices.data(), mesh->vertex_count() * sizeof(Vec3));
        std::memcpy(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                            3 * sizeof(std::uint32_t), mesh->triangle_count()),
                    mesh->triangles.data(), mesh->triangle_count() * 3 * sizeof(std::uint32_t));
        rtcCommitGeometry(g);
        rtcAttachGeometry(s, g);
        rtcReleaseGeometry(g);
        rtcCommitScene(s);
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        hits = trace_pass(rays, [&](const Ray& r) {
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
            if (shadow) {
                rtcOccluded1(s, &ctx, &rh.ray);
                return rh.ray.tfar < 0; // -inf when occluded
            }
            rtcIntersect1(s, &ctx, &rh);
            return rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        });
        rtcReleaseScene(s);
        rtcReleaseDevice(device);
    }
    std::printf("rays %zu hits %zu\n", rays.size(), hits);
    return 0;
}
