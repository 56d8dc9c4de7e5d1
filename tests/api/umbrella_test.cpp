// SPDX-License-Identifier: MIT
// The README's and tritrace.h's usage example, compiled and run as written.
#include <tritrace/tritrace.h>

#include <gtest/gtest.h>

namespace {

TEST(Api, ReadmeExampleWorks) {
    auto mesh = tritrace::load_mesh(TT_SOURCE_DIR "/examples/bunny.obj");
    ASSERT_TRUE(mesh) << mesh.error().to_string();
    tritrace::Scene scene(std::move(*mesh));
    const tritrace::Aabb b = scene.mesh().bounds();
    tritrace::Ray ray{{b.center().x, b.center().y, 50}, 0.0f, {0, 0, -1}};
    tritrace::Hit hit = scene.intersect(ray);
    EXPECT_TRUE(hit.found());
    EXPECT_TRUE(scene.occluded(ray));
    tritrace::BruteForce<tritrace::WatertightKernel, double> oracle(scene.mesh());
    const auto want =
        oracle.intersect(tritrace::Rayd{tritrace::Vec3d(ray.org), 0.0, tritrace::Vec3d(ray.dir)});
    EXPECT_EQ(want.prim, hit.prim);
    EXPECT_NEAR(want.t, hit.t, 1e-4);
    tritrace::Camera cam(tritrace::Camera::frame(b, 32, 24));
    tritrace::Image img;
    EXPECT_TRUE(tritrace::render_headlight(scene, cam, img));
    EXPECT_EQ(img.width, 32);
}

} // namespace
