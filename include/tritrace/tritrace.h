// SPDX-License-Identifier: MIT
// tritrace: the umbrella header.
//
// Usage in ten lines:
//   auto mesh = tritrace::load_mesh("scene.obj");        // Expected<TriangleMesh>; error() names
//   file:line tritrace::Scene scene(std::move(*mesh));             // BVH built in parallel
//   (SceneOptions picks others) tritrace::Ray ray{{0, 0, 5}, 0.0f, {0, 0, -1}};      // org, t_min,
//   dir (not normalised), t_max = inf tritrace::Hit hit = scene.intersect(ray);            //
//   closest: hit.found(), t, u, v, prim bool shadowed = scene.occluded(ray);                 // any
//   hit in [t_min, t_max] scene.intersect(std::span(rays), std::span(hits));   // batch,
//   multi-threaded, same answers tritrace::BruteForce<tritrace::WatertightKernel, double>
//   oracle(scene.mesh());  // the truth tritrace::Camera
//   cam(tritrace::Camera::frame(scene.mesh().bounds(), 640, 480)); tritrace::Image img;
//   tritrace::render_headlight(scene, cam, img); tritrace::write_image("out.png", img); // atomic;
//   Expected<void>
#pragma once

#include <tritrace/accel/brute_force.h>
#include <tritrace/accel/bvh.h>
#include <tritrace/accel/traverse.h>
#include <tritrace/core/error.h>
#include <tritrace/core/parallel.h>
#include <tritrace/geometry/kernels.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/io/ray_file.h>
#include <tritrace/io/scene_io.h>
#include <tritrace/render/camera.h>
#include <tritrace/render/headlight.h>
#include <tritrace/render/image.h>
#include <tritrace/render/ray_sets.h>
#include <tritrace/render/render_options.h>
#include <tritrace/render/renderer.h>
#include <tritrace/scene/scene.h>
