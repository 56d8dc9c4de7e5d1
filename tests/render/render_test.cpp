// SPDX-License-Identifier: MIT
// The renderer against closed-form answers (furnace, a lit plane), a committed reference
// image, its own convergence rate and its determinism; BSDF and light sampling consistency.
#include "../support/generators.h"

#include <tritrace/core/parallel.h>
#include <tritrace/io/scene_io.h>
#include <tritrace/render/bsdf.h>
#include <tritrace/render/renderer.h>

#include <gtest/gtest.h>

#include <cmath>

namespace tritrace {
namespace {

const std::string kSrc = TT_SOURCE_DIR;

SceneDesc single_mesh(TriangleMesh mesh, MaterialDesc mat) {
    SceneDesc d;
    MeshDesc m;
    m.mesh = std::move(mesh);
    m.materials.assign(m.mesh.triangle_count(), 0);
    d.meshes.push_back(std::move(m));
    d.materials.push_back(std::move(mat));
    return d;
}

double mean(const Image& img) {
    double s = 0;
    for (const Vec3& p : img.pixels)
        s += (double(p.x) + p.y + p.z) / 3;
    return s / double(img.pixels.size());
}

Camera looking_at_origin(int w, int h, float dist = 4) {
    CameraDesc c;
    c.eye = {0.3f, 0.2f, dist};
    c.target = {0, 0, 0};
    c.width = w;
    c.height = h;
    c.fov_y_degrees = 40;
    return Camera(c);
}

/// A closed sphere in a uniform white environment: whatever it does with the light it does
/// not absorb, the image must be exactly as bright as the environment.
double furnace(const MaterialDesc& m, int spp, int depth = 64) {
    SceneDesc d = single_mesh(test::make_icosphere(3), m);
    d.environment = EnvironmentDesc{{1, 1, 1}, "", 1, 0};
    auto rs = RenderScene::build(d);
    EXPECT_TRUE(rs);
    RenderSettings st;
    st.spp = spp;
    st.max_depth = depth;
    return mean(render(*rs, looking_at_origin(48, 48, 3), st).color);
}

TEST(Furnace, WhiteLambertSphereConservesEnergy) {
    MaterialDesc white;
    white.base_color = {1, 1, 1};
    EXPECT_NEAR(furnace(white, 64), 1.0, 0.01);
}

TEST(Furnace, PerfectMirrorAndClearGlassConserveEnergy) {
    MaterialDesc mirror;
    mirror.base_color = {1, 1, 1};
    mirror.metallic = 1;
    mirror.roughness = 0;
    EXPECT_NEAR(furnace(mirror, 16), 1.0, 0.01);
    MaterialDesc glass;
    glass.base_color = {1, 1, 1};
    glass.transmission = 1;
    glass.roughness = 0;
    glass.ior = 1.5f;
    EXPECT_NEAR(furnace(glass, 64), 1.0, 0.01);
}

TEST(Furnace, GreyLambertAndRoughGlassLoseNoMoreThanTheyShould) {
    // A convex sphere of albedo a sees only the environment: exactly a.
    MaterialDesc grey;
    grey.base_color = {0.5f, 0.5f, 0.5f};
    SceneDesc d = single_mesh(test::make_icosphere(3), grey);
    d.environment = EnvironmentDesc{{1, 1, 1}, "", 1, 0};
    auto rs = RenderScene::build(d);
    ASSERT_TRUE(rs);
    RenderSettings st;
    st.spp = 64;
    st.filter = PixelFilter::Box;
    const Image img = render(*rs, looking_at_origin(32, 32, 3), st).color;
    // Pixels wholly on the sphere (the centre) are 0.5, background ones 1.
    double centre = 0;
    for (int y = 13; y < 19; ++y)
        for (int x = 13; x < 19; ++x)
            centre += img.at(x, y).x / 36.0;
    EXPECT_NEAR(centre, 0.5, 0.01);
    EXPECT_NEAR(img.at(0, 0).x, 1.0f, 1e-6f);
    // Single-scattering GGX loses some energy at high roughness, never gains any.
    MaterialDesc rough;
    rough.base_color = {1, 1, 1};
    rough.transmission = 1;
    rough.roughness = 0.5f;
    const double r = furnace(rough, 64);
    EXPECT_LT(r, 1.005);
    EXPECT_GT(r, 0.8);
}

TEST(DirectLight, LambertPlaneUnderASunMatchesTheClosedForm) {
    // Radiance of a Lambert plane of albedo a lit by irradiance E at incidence theta:
    // a * E * cos(theta) / pi, from every viewing direction.
    TriangleMesh plane;
    plane.vertices = {{-50, 0, -50}, {50, 0, -50}, {50, 0, 50}, {-50, 0, 50}};
    plane.triangles = {{0, 2, 1}, {0, 3, 2}};
    MaterialDesc m;
    m.base_color = {0.6f, 0.6f, 0.6f};
    SceneDesc d = single_mesh(plane, m);
    LightDesc sun;
    sun.type = LightDesc::Type::Directional;
    sun.direction = {0.5f, -1, 0.2f};
    sun.intensity = 3;
    d.lights.push_back(sun);
    auto rs = RenderScene::build(d);
    ASSERT_TRUE(rs);
    CameraDesc c;
    c.eye = {0, 3, 3};
    c.target = {0, 0, 0};
    c.width = c.height = 16;
    RenderSettings st;
    st.spp = 4;
    st.integrator = Integrator::Preview;
    const Image img = render(*rs, Camera(c), st).color;
    const float cos_t = 1 / length(sun.direction);
    const float want = 0.6f * 3 * cos_t / kPi;
    for (const Vec3& p : img.pixels)
        ASSERT_NEAR(p.x, want, 1e-4f);
    // The same with a point light: E = I cos / d^2 at the point straight below it.
    d.lights[0].type = LightDesc::Type::Point;
    d.lights[0].position = {0, 2, 0};
    d.lights[0].intensity = 8;
    auto rs2 = RenderScene::build(d);
    c.eye = {0, 2.5f, 0.001f};
    c.width = c.height = 3;
    c.fov_y_degrees = 0.5f;
    const Image img2 = render(*rs2, Camera(c), st).color;
    EXPECT_NEAR(img2.at(1, 1).x, 0.6f * 8 / 4 / kPi, 1e-3f);
}

// --- the Cornell box against its committed reference --------------------------------------

struct Cornell {
    std::optional<RenderScene> scene;
    std::optional<Camera> camera;
};

Cornell cornell(int size) {
    auto desc = load_scene_desc(kSrc + "/examples/cornell/cornell.json");
    EXPECT_TRUE(desc) << desc.error().to_string();
    Cornell c;
    auto rs = RenderScene::build(*desc);
    EXPECT_TRUE(rs);
    c.scene.emplace(std::move(*rs));
    CameraDesc cd;
    cd.eye = {2.75f, 2.75f, 13.2f};
    cd.target = {2.75f, 2.75f, 0};
    cd.fov_y_degrees = 30;
    cd.width = cd.height = size;
    c.camera.emplace(cd);
    return c;
}

/// Root-mean-square relative error over 4x4-pixel blocks (block means tame the per-pixel
/// noise so the comparison measures bias, with a little noise).
double block_rmse(const Image& a, const Image& ref) {
    double s = 0;
    int n = 0;
    for (int by = 0; by < a.height; by += 4)
        for (int bx = 0; bx < a.width; bx += 4) {
            double ma = 0, mr = 0;
            for (int y = by; y < by + 4; ++y)
                for (int x = bx; x < bx + 4; ++x) {
                    ma += luminance(a.at(x, y));
                    mr += luminance(ref.at(x, y));
                }
            const double e = (ma - mr) / std::max(mr, 0.05 * 16);
            s += e * e;
            ++n;
        }
    return std::sqrt(s / n);
}

/// Mean absolute error of the luminance, leaving out the visible light (whose edge pixels
/// switch between 17 and 0.5 from sample to sample and would decide the whole mean).
double pixel_mae(const Image& a, const Image& ref) {
    double s = 0;
    int n = 0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i) {
        if (luminance(ref.pixels[i]) > 1.5f)
            continue;
        s += std::fabs(double(luminance(a.pixels[i])) - luminance(ref.pixels[i]));
        ++n;
    }
    return s / n;
}

TEST(CornellBox, MatchesTheReferenceAndConvergesAtTheMonteCarloRate) {
    const auto ref = read_image(kSrc + "/tests/golden/cornell_64_4096spp.pfm");
    ASSERT_TRUE(ref) << "regenerate with tools/update_goldens.py";
    Cornell c = cornell(64);
    RenderSettings st;
    st.seed = 12345; // a different stream from the reference's
    st.spp = 16;
    const Image low = render(*c.scene, *c.camera, st).color;
    st.spp = 256;
    const Image high = render(*c.scene, *c.camera, st).color;
    EXPECT_LT(block_rmse(high, *ref), 0.03);
    // 16x the samples: error / 4 (the reference's own noise, at 4096 spp, is a quarter of the
    // 256-spp error, which pulls the ratio a little below 4).
    const double e16 = pixel_mae(low, *ref), e256 = pixel_mae(high, *ref);
    EXPECT_GT(e16 / e256, 3.0) << e16 << " " << e256;
    EXPECT_LT(e16 / e256, 5.0) << e16 << " " << e256;
}

TEST(Determinism, TheImageIsTheSameForAnyThreadCountAndChangesWithTheSeed) {
    Cornell c = cornell(40);
    RenderSettings st;
    st.spp = 6;
    st.aov_albedo = st.aov_normal = true;
    RenderResult one, many;
    with_thread_limit(1, [&] { one = render(*c.scene, *c.camera, st); });
    with_thread_limit(0, [&] { many = render(*c.scene, *c.camera, st); });
    ASSERT_EQ(one.color.pixels.size(), many.color.pixels.size());
    for (std::size_t i = 0; i < one.color.pixels.size(); ++i) {
        ASSERT_EQ(one.color.pixels[i], many.color.pixels[i]) << "pixel " << i;
        ASSERT_EQ(one.albedo.pixels[i], many.albedo.pixels[i]);
    }
    st.seed = 7;
    const RenderResult other = render(*c.scene, *c.camera, st);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < one.color.pixels.size(); ++i)
        differ += !(other.color.pixels[i] == one.color.pixels[i]);
    EXPECT_GT(differ, one.color.pixels.size() / 2);
}

TEST(Determinism, TilesRenderedAnywhereAssembleIntoTheSameImage) {
    // What the MPI driver relies on: tiles rendered separately, in any order, make the image
    // render() makes, bit for bit.
    Cornell c = cornell(37); // not a multiple of the tile size
    RenderSettings st;
    st.spp = 5;
    st.aov_albedo = true;
    const RenderResult whole = render(*c.scene, *c.camera, st);
    std::vector<TileData> tiles;
    const std::size_t n = tile_count(*c.camera, st);
    EXPECT_EQ(n, 9u);
    for (std::size_t t = n; t-- > 0;)
        tiles.push_back(render_tile(*c.scene, *c.camera, st, t));
    const RenderResult assembled = assemble_tiles(*c.scene, *c.camera, st, tiles);
    ASSERT_EQ(assembled.color.pixels.size(), whole.color.pixels.size());
    for (std::size_t i = 0; i < whole.color.pixels.size(); ++i) {
        ASSERT_EQ(assembled.color.pixels[i], whole.color.pixels[i])
            << "pixel " << i << ": " << assembled.color.pixels[i].x << " vs "
            << whole.color.pixels[i].x;
        ASSERT_EQ(assembled.albedo.pixels[i], whole.albedo.pixels[i]);
    }
    EXPECT_EQ(assembled.rays, whole.rays);
    EXPECT_TRUE(assembled.complete);
}

TEST(Render, AovsTimeBudgetAndCancellation) {
    Cornell c = cornell(32);
    RenderSettings st;
    st.spp = 2;
    st.aov_albedo = st.aov_normal = st.aov_depth = st.aov_heat = true;
    const RenderResult r = render(*c.scene, *c.camera, st);
    EXPECT_EQ(r.samples, 2);
    EXPECT_TRUE(r.complete);
    // The back wall is white (0.73) in the centre; its shading normal faces the camera (+z).
    EXPECT_NEAR(r.albedo.at(16, 8).x, 0.73f, 1e-4f);
    EXPECT_NEAR(r.normal.at(16, 8).z, 1.0f, 1e-3f);
    EXPECT_NEAR(r.depth.at(16, 8).x, 13.2f, 0.3f);
    EXPECT_GT(r.heat.at(16, 8).x, 0.0f);
    // A time budget stops early but with whole passes.
    st.spp = 1 << 20;
    st.time_budget_s = 0.2;
    const RenderResult timed = render(*c.scene, *c.camera, st);
    EXPECT_GT(timed.samples, 0);
    EXPECT_LT(timed.samples, 1 << 20);
    EXPECT_LT(timed.seconds, 5.0);
    // Cancelled at once: nothing rendered, reported as such.
    st.time_budget_s = 0;
    st.cancelled = [] { return true; };
    const RenderResult none = render(*c.scene, *c.camera, st);
    EXPECT_FALSE(none.complete);
    EXPECT_EQ(none.samples, 0);
    EXPECT_EQ(none.pixels_rendered, 0u);
}

TEST(Render, ClampLimitsEverySampleAndChangesNothingBelowIt) {
    Cornell c = cornell(24);
    RenderSettings st;
    st.spp = 4;
    const Image free = render(*c.scene, *c.camera, st).color;
    st.clamp = 1e6f; // far above any sample: no effect
    const Image high = render(*c.scene, *c.camera, st).color;
    for (std::size_t i = 0; i < free.pixels.size(); ++i)
        ASSERT_EQ(free.pixels[i], high.pixels[i]);
    st.clamp = 0.5f;
    const Image low = render(*c.scene, *c.camera, st).color;
    for (const Vec3& p : low.pixels)
        ASSERT_LE(max_component(p), 0.5f + 1e-6f); // a mean of clamped samples
}

TEST(Render, ToneMapsAreMonotoneAndBounded) {
    Image ramp(64, 1);
    for (int x = 0; x < 64; ++x)
        ramp.at(x, 0) = Vec3{1, 1, 1} * (float(x) * 0.25f);
    for (ToneMap op : {ToneMap::Aces, ToneMap::Filmic, ToneMap::Linear}) {
        const Image t = tone_map(ramp, op, 0);
        for (int x = 1; x < 64; ++x) {
            EXPECT_GE(t.at(x, 0).x, t.at(x - 1, 0).x);
            EXPECT_LE(t.at(x, 0).x, 1.0f);
        }
        EXPECT_NEAR(t.at(0, 0).x, 0.0f, 1e-6f);
    }
    EXPECT_NEAR(tone_map(ramp, ToneMap::Linear, 1).at(1, 0).x, 0.5f, 1e-6f); // +1 EV doubles
}

// --- BSDF and light sampling consistency --------------------------------------------------

struct BsdfCase {
    const char* name;
    bool glass;
    Vec3 base;
    float metallic, roughness;
    std::optional<Vec3> specular;
};

class BsdfSampling : public ::testing::TestWithParam<BsdfCase> {};

TEST_P(BsdfSampling, WeightsMatchEvalAndTheDensityIntegratesToAtMostOne) {
    const BsdfCase& c = GetParam();
    const Vec3 n = normalize(Vec3{0.2f, 1, -0.1f});
    Pcg32 rng(3);
    for (float cos_o : {0.9f, 0.5f, 0.15f}) {
        const Frame f(n);
        const Vec3 wo = f.to_world({std::sqrt(1 - cos_o * cos_o), 0, cos_o});
        const Bsdf b(n, n, c.glass, true, c.base, c.metallic, c.roughness, c.specular, 1.5f);
        double pdf_mass = 0;
        const int N = 40000;
        int ok = 0;
        for (int i = 0; i < N; ++i) {
            BsdfSample s;
            if (!b.sample(wo, rng.next_float(), rng.next_float(), rng.next_float(), s))
                continue;
            ++ok;
            float pdf;
            const Vec3 fv = b.eval(wo, s.wi, pdf);
            ASSERT_NEAR(pdf, s.pdf, 1e-3f * std::max(1.0f, pdf)) << c.name;
            const Vec3 w = fv * (std::fabs(dot(s.wi, n)) / pdf);
            ASSERT_NEAR(w.x, s.weight.x, 1e-3f * std::max(1.0f, w.x)) << c.name;
            // Energy: the weight of a passive BSDF never exceeds 1 per channel... on average.
            pdf_mass += 1;
        }
        // The pdf's integral over the sphere by an equal-area quadrature (z and phi uniform):
        // at most 1 (some samples fail). Narrow lobes need a finer grid than this; the weight
        // check above covers them.
        if (c.roughness < 0.3f)
            continue;
        double integral = 0;
        const int nz = 400, nphi = 800;
        for (int iz = 0; iz < nz; ++iz)
            for (int ip = 0; ip < nphi; ++ip) {
                const float z = -1 + 2 * (float(iz) + 0.5f) / nz;
                const float phi = 2 * kPi * (float(ip) + 0.5f) / nphi;
                const float r = std::sqrt(std::max(0.0f, 1 - z * z));
                float pdf;
                b.eval(wo, f.to_world({r * std::cos(phi), r * std::sin(phi), z}), pdf);
                integral += double(pdf) * 4 * kPi / (double(nz) * nphi);
            }
        EXPECT_LE(integral, 1.01) << c.name << " cos_o " << cos_o;
        // The fraction of successful samples estimates the same integral.
        EXPECT_NEAR(integral, double(ok) / N, 0.02) << c.name << " cos_o " << cos_o;
        (void)pdf_mass;
    }
}

INSTANTIATE_TEST_SUITE_P(
    Materials, BsdfSampling,
    ::testing::Values(BsdfCase{"lambert", false, {0.8f, 0.8f, 0.8f}, 0, 1, std::nullopt},
                      BsdfCase{
                          "plastic", false, {0.5f, 0.2f, 0.1f}, 0, 0.4f, Vec3{0.04f, 0.04f, 0.04f}},
                      BsdfCase{"rough_metal", false, {0.9f, 0.6f, 0.3f}, 1, 0.5f, std::nullopt},
                      BsdfCase{"glossy_metal", false, {0.9f, 0.9f, 0.9f}, 1, 0.15f, std::nullopt},
                      BsdfCase{"rough_glass", true, {1, 1, 1}, 0, 0.4f, std::nullopt}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

TEST(Lights, SampledDensitiesMatchTheDensitiesMisUses) {
    // An emissive quad, a point light and an environment map.
    SceneDesc d;
    MeshDesc floor;
    floor.mesh.vertices = {{-5, 0, -5}, {5, 0, -5}, {5, 0, 5}, {-5, 0, 5},
                           {-1, 3, -1}, {1, 3, -1}, {1, 3, 1}, {-1, 3, 1}};
    floor.mesh.triangles = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}};
    floor.materials = {0, 0, 1, 1};
    d.meshes.push_back(floor);
    d.materials.push_back(MaterialDesc::named("floor"));
    MaterialDesc lamp = MaterialDesc::named("lamp");
    lamp.emission = {5, 5, 5};
    d.materials.push_back(lamp);
    LightDesc point;
    point.position = {2, 2, 2};
    d.lights.push_back(point);
    d.environment = EnvironmentDesc{{0.2f, 0.3f, 0.4f}, "", 1, 0};
    auto rs = RenderScene::build(d);
    ASSERT_TRUE(rs);
    EXPECT_EQ(rs->light_count(), 4u); // two triangles, a point light, the sky
    SurfacePoint sp;
    sp.p = {0.3f, 0, -0.2f};
    sp.ng = sp.ns = {0, 1, 0};
    Pcg32 rng(9);
    int area = 0, env = 0;
    for (int i = 0; i < 2000; ++i) {
        LightSample ls;
        if (!rs->sample_light(sp, rng.next_float(), rng.next_float(), rng.next_float(), ls))
            continue;
        if (ls.delta)
            continue;
        if (std::isfinite(ls.dist)) {
            const Hit h = rs->geometry().intersect(Ray{sp.p, 1e-3f, ls.wi, 100});
            ASSERT_TRUE(h.found());
            EXPECT_NEAR(rs->light_pdf(sp.p, ls.wi, h.t, h.prim), ls.pdf, 1e-3f * ls.pdf);
            ++area;
        } else {
            EXPECT_NEAR(rs->environment_pdf(ls.wi), ls.pdf, 1e-4f);
            ++env;
        }
    }
    EXPECT_GT(area, 100);
    EXPECT_GT(env, 100);
}

TEST(Lights, EnvironmentMapIsImportanceSampledAndLookedUpConsistently) {
    // A dark lat-long map with one bright patch: samples must crowd into the patch, and the
    // density sample_light reports must be the one environment_pdf gives for that direction.
    Image map(64, 32);
    for (Vec3& p : map.pixels)
        p = {0.05f, 0.05f, 0.05f};
    for (int y = 8; y < 12; ++y)
        for (int x = 40; x < 44; ++x)
            map.at(x, y) = {200, 180, 150};
    const std::string path = std::string(TT_BINARY_DIR) + "/env_test.pfm";
    ASSERT_TRUE(write_image(path, map));
    TriangleMesh tri;
    tri.vertices = {{0, -1, 0}, {1, -1, 0}, {0, -1, 1}};
    tri.triangles = {{0, 1, 2}};
    SceneDesc d = single_mesh(tri, MaterialDesc::named("m"));
    d.environment = EnvironmentDesc{{1, 1, 1}, path, 1, 30};
    auto rs = RenderScene::build(d);
    ASSERT_TRUE(rs);
    ASSERT_TRUE(rs->warnings().empty());
    SurfacePoint sp;
    sp.p = {0, 0, 0};
    sp.ng = sp.ns = {0, 1, 0};
    Pcg32 rng(5);
    int bright = 0, n = 0;
    for (int i = 0; i < 4000; ++i) {
        LightSample ls;
        if (!rs->sample_light(sp, rng.next_float(), rng.next_float(), rng.next_float(), ls))
            continue;
        ++n;
        EXPECT_NEAR(rs->environment_pdf(ls.wi), ls.pdf, 1e-3f * ls.pdf);
        EXPECT_EQ(rs->environment(ls.wi), ls.li);
        bright += ls.li.x > 100;
    }
    EXPECT_GT(n, 3900);
    EXPECT_GT(bright, n * 9 / 10); // the patch holds > 99% of the power
    // Importance sampling is unbiased: the mean of li / pdf estimates the integral of the map
    // over the sphere, which for a lat-long map is the sum of each pixel's value times its
    // solid angle, dphi * (cos theta0 - cos theta1). (The triangle light is also sampled, so
    // only environment samples count, divided by their selection probability's share.)
    double exact = 0;
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 64; ++x)
            exact += luminance(map.at(x, y)) * (2 * kPi / 64) *
                     (std::cos(kPi * y / 32) - std::cos(kPi * (y + 1) / 32));
    double is = 0;
    const int samples = 20000;
    for (int i = 0; i < samples; ++i) {
        LightSample ls;
        if (rs->sample_light(sp, rng.next_float(), rng.next_float(), rng.next_float(), ls) &&
            !std::isfinite(ls.dist))
            is += luminance(ls.li) / ls.pdf / samples;
    }
    EXPECT_NEAR(is / exact, 1.0, 0.02);
}

TEST(Camera, ExtremeButFiniteSetUpsWorkAndUnusableOnesNameTheirFault) {
    auto centre_dir = [](const CameraDesc& d) {
        const Ray r = Camera(d).generate_ray(d.width / 2, d.height / 2, 0, 0);
        EXPECT_TRUE(is_finite(r.dir));
        return normalize(r.dir);
    };
    CameraDesc d;
    d.width = d.height = 8;
    // An eye so far away that the view vector's square overflows, and one so close that it
    // underflows; an up vector of either extreme.
    for (const float z : {1e31f, 3e38f, 1e-30f, 1e-44f}) {
        d.eye = {0, 0, z};
        const Vec3 c = centre_dir(d);
        EXPECT_NEAR(c.z, -1.0f, 1e-6f) << z;
    }
    d.eye = {0, 0, 1};
    for (const float u : {1e-30f, 1e30f}) {
        d.up = {0, u, 0};
        EXPECT_NEAR(centre_dir(d).z, -1.0f, 1e-6f) << u;
    }
    // Framing a scene whose extent squares past the float range still looks at its centre.
    Aabb huge;
    huge.extend({-1e30f, -1e30f, -1e30f});
    huge.extend({1e30f, 1e30f, 1e30f});
    const CameraDesc f = Camera::frame(huge, 8, 8);
    EXPECT_TRUE(is_finite(f.eye));
    const Vec3 to_centre = normalize(f.target - f.eye);
    EXPECT_GT(dot(centre_dir(f), to_centre), 0.999f);
    // What cannot work says what is wrong.
    auto error = [](const CameraDesc& bad) {
        try {
            const Camera c(bad);
        } catch (const std::invalid_argument& e) {
            return std::string(e.what());
        }
        return std::string();
    };
    CameraDesc bad = d;
    bad.up = {0, 0, 0};
    EXPECT_EQ(error(bad), "camera: up is zero");
    bad.up = {0, 0, 5};
    EXPECT_EQ(error(bad), "camera: up is parallel to the view direction");
    bad = d;
    bad.target = bad.eye;
    EXPECT_EQ(error(bad), "camera: eye and target are the same point");
    bad.eye = {-3e38f, 0, 0};
    bad.target = {3e38f, 0, 0};
    EXPECT_EQ(error(bad), "camera: eye and target are too far apart for float");
}

} // namespace
} // namespace tritrace
