// SPDX-License-Identifier: MIT
// RenderScene: flattening, texture decoding, surface reconstruction and light sampling.
#include <tritrace/io/scene_io.h>
#include <tritrace/render/render_scene.h>

#include <algorithm>
#include <cmath>

namespace tritrace {

namespace {

bool finite3(const Vec3& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

Vec3 rgb(const Rgba& c) {
    return {c[0], c[1], c[2]};
}

/// Brings a material from any file into the ranges the shading code assumes (JSON scenes refuse
/// values outside them; MTL and glTF files from elsewhere may hold anything): colours and
/// emission at least 0, factors in [0, 1], the IOR in [1, 4], NaN as the lower bound. Returns the
/// names of the fields it changed.
std::string clamp_material(MaterialDesc& m) {
    std::string changed;
    auto note = [&](const char* field) {
        changed += changed.empty() ? field : std::string(", ") + field;
    };
    auto colour = [&](Vec3& c, const char* field) {
        bool any = false;
        for (float* x : {&c.x, &c.y, &c.z})
            if (!(*x >= 0)) {
                *x = 0;
                any = true;
            }
        if (any)
            note(field);
    };
    auto range = [&](float& v, float lo, float hi, const char* field) {
        if (!(v >= lo && v <= hi)) {
            v = v > hi ? hi : lo;
            note(field);
        }
    };
    colour(m.base_color, "base colour");
    if (m.specular)
        colour(*m.specular, "specular");
    colour(m.emission, "emission");
    range(m.metallic, 0, 1, "metallic");
    range(m.roughness, 0, 1, "roughness");
    range(m.transmission, 0, 1, "transmission");
    range(m.opacity, 0, 1, "opacity");
    range(m.ior, 1, 4, "ior");
    return changed;
}

} // namespace

RenderScene::RenderScene() = default;
RenderScene::RenderScene(RenderScene&&) noexcept = default;
RenderScene& RenderScene::operator=(RenderScene&&) noexcept = default;
RenderScene::~RenderScene() = default;

Expected<RenderScene> RenderScene::build(const SceneDesc& desc, const SceneOptions& accel) {
    RenderScene rs;
    rs.warnings_ = desc.warnings;
    rs.camera_ = desc.camera;
    MeshDesc flat = flatten(desc);
    if (flat.mesh.triangles.empty())
        return Error{"", 0, 0, "the scene has no triangles"};
    // Textures: a broken one is a warning, and the materials using it fall back to colours.
    std::vector<int> remap(desc.textures.size(), -1);
    for (std::size_t i = 0; i < desc.textures.size(); ++i) {
        auto t = Texture::load(desc.textures[i]);
        if (!t) {
            rs.warnings_.push_back("texture " + t.error().to_string() + "; using plain colour");
            continue;
        }
        remap[i] = int(rs.textures_.size());
        rs.textures_.push_back(std::move(*t));
    }
    rs.materials_ = desc.materials;
    for (MaterialDesc& m : rs.materials_)
        if (const std::string fields = clamp_material(m); !fields.empty())
            rs.warnings_.push_back("material '" + m.name + "': " + fields +
                                   " outside the valid range; clamped");
    for (MaterialDesc& m : rs.materials_)
        for (int* t : {&m.base_color_texture, &m.metallic_roughness_texture, &m.emission_texture,
                       &m.normal_texture})
            if (*t >= 0)
                *t = std::size_t(*t) < remap.size() ? remap[std::size_t(*t)] : -1;
    const auto fallback = std::uint32_t(rs.materials_.size());
    rs.materials_.push_back(MaterialDesc::named("default"));
    rs.tri_material_ = std::move(flat.materials);
    for (std::uint32_t& m : rs.tri_material_)
        if (m == kDefaultMaterial || m >= fallback)
            m = fallback;
    rs.normals_ = std::move(flat.normals);
    rs.uvs_ = std::move(flat.uvs);
    rs.colors_ = std::move(flat.colors);
    rs.tangents_ = std::move(flat.tangents);
    try {
        rs.scene_ = std::make_unique<Scene>(std::move(flat.mesh), accel);
    } catch (const std::exception& e) {
        return Error{"", 0, 0, e.what()};
    }
    const Aabb b = rs.scene_->mesh().bounds();
    rs.scene_radius_ = std::max(1e-6f, 0.5f * length(b.extent()));
    rs.build_lights(desc);
    return rs;
}

void RenderScene::build_lights(const SceneDesc& desc) {
    const TriangleMesh& mesh = scene_->mesh();
    std::vector<float> power;
    prim_light_.assign(mesh.triangle_count(), -1);
    for (std::uint32_t t = 0; t < mesh.triangle_count(); ++t) {
        const MaterialDesc& m = materials_[tri_material_[t]];
        Vec3 e = m.emission;
        if (m.emission_texture >= 0)
            e = e * textures_[std::size_t(m.emission_texture)].average_rgb();
        if (!(max_component(e) > 0))
            continue;
        const auto c = mesh.corners(t);
        if (is_degenerate(c[0], c[1], c[2]))
            continue;
        const float area = 0.5f * length(cross(c[1] - c[0], c[2] - c[0]));
        if (!(area > 0))
            continue;
        prim_light_[t] = std::int32_t(power.size());
        tri_lights_.push_back({t, area});
        power.push_back(luminance(e) * area * kPi * (m.emit_back ? 2.0f : 1.0f));
    }
    std::vector<LightDesc> lights = desc.lights;
    for (std::size_t i = 0; i < lights.size(); ++i) { // (JSON scenes refuse these already)
        LightDesc& l = lights[i];
        const bool negative =
            !(l.intensity >= 0) || !(l.color.x >= 0) || !(l.color.y >= 0) || !(l.color.z >= 0);
        if (negative) {
            l.intensity = l.intensity >= 0 ? l.intensity : 0;
            l.color = {std::max(0.0f, l.color.x), std::max(0.0f, l.color.y),
                       std::max(0.0f, l.color.z)};
            warnings_.push_back("light " + std::to_string(i) +
                                ": negative or NaN colour or intensity; clamped to 0");
        }
    }
    std::optional<EnvironmentDesc> env = desc.environment;
    if (tri_lights_.empty() && lights.empty() &&
        (!env || (env->map.empty() && !(max_component(env->color) > 0)))) {
        default_lighting_ = true;
        env = EnvironmentDesc{{0.16f, 0.19f, 0.25f}, "", 1, 0};
        LightDesc sun; // from the upper left, in front of the default camera
        sun.type = LightDesc::Type::Directional;
        sun.direction = {0.6f, -0.7f, -0.4f};
        sun.color = {1.0f, 0.93f, 0.82f};
        sun.intensity = 2.2f;
        lights.push_back(sun);
    }
    const float r2 = kPi * scene_radius_ * scene_radius_;
    for (const LightDesc& l : lights) {
        PunctualLight p{l, 1, 0};
        p.desc.direction = length(l.direction) > 0 ? normalize(l.direction) : Vec3{0, -1, 0};
        const float lum = luminance(l.color) * std::max(0.0f, l.intensity);
        if (l.type == LightDesc::Type::Spot) {
            p.cos_outer = std::cos(std::clamp(l.outer_cone_degrees, 0.01f, 90.0f) * kPi / 180);
            p.cos_inner =
                std::cos(std::clamp(l.inner_cone_degrees, 0.0f, l.outer_cone_degrees) * kPi / 180);
            if (p.cos_inner <= p.cos_outer)
                p.cos_inner = std::min(1.0f, p.cos_outer + 1e-4f);
            power.push_back(lum * 2 * kPi * (1 - 0.5f * (p.cos_inner + p.cos_outer)));
        } else if (l.type == LightDesc::Type::Point) {
            power.push_back(lum * 4 * kPi);
        } else {
            power.push_back(lum * r2);
        }
        punctual_.push_back(p);
    }
    if (env) {
        env_.enabled = true;
        env_.color = env->color;
        env_.strength = env->strength;
        env_.rotation = env->rotation_degrees * kPi / 180;
        float avg = luminance(env->color) * env->strength;
        if (!env->map.empty()) {
            auto img = read_float_image(env->map);
            if (!img) {
                warnings_.push_back("environment map " + img.error().to_string() +
                                    "; using its colour alone");
            } else {
                env_.map = std::move(*img);
                const int w = env_.map.width, h = env_.map.height;
                std::vector<float> rows(static_cast<std::size_t>(h));
                env_.cols.resize(std::size_t(h));
                double total = 0;
                for (int y = 0; y < h; ++y) {
                    const float s = std::sin(kPi * (float(y) + 0.5f) / float(h));
                    std::vector<float> row(static_cast<std::size_t>(w));
                    for (int x = 0; x < w; ++x) {
                        const float l = luminance(env_.map.at(x, y));
                        row[std::size_t(x)] =
                            (std::isfinite(l) ? std::max(l, 0.0f) : 0.0f) * s + 1e-8f;
                        total += double(row[std::size_t(x)]);
                    }
                    env_.cols[std::size_t(y)].build(row);
                    rows[std::size_t(y)] = float(env_.cols[std::size_t(y)].total());
                }
                env_.rows.build(rows);
                avg *= float(total / (double(w) * h) * 2 / kPi); // mean over the sphere
            }
        }
        env_light_index_ = power.size();
        // Weighted like a directional light of the same irradiance (pi L on a surface facing
        // an open sky), so a sun and a sky share the samples by what they contribute.
        power.push_back(std::max(avg, 0.0f) * kPi * r2);
    }
    if (!power.empty())
        light_dist_.build(power);
}

SurfacePoint RenderScene::surface(const Ray& ray, const Hit& hit) const noexcept {
    SurfacePoint sp;
    const TriangleMesh& mesh = scene_->mesh();
    const auto c = mesh.corners(hit.prim);
    const float b1 = hit.u, b2 = hit.v, b0 = 1 - b1 - b2;
    sp.prim = hit.prim;
    sp.material = tri_material_[hit.prim];
    sp.p = c[0] * b0 + c[1] * b1 + c[2] * b2;
    Vec3 ng = cross(c[1] - c[0], c[2] - c[0]);
    const float len = length(ng);
    ng = len > 0 ? ng / len : Vec3{0, 0, 1};
    const float dl = length(ray.dir);
    sp.wo = dl > 0 ? -ray.dir / dl : Vec3{0, 0, 1};
    sp.front = dot(ng, sp.wo) >= 0;
    const std::size_t k0 = 3 * std::size_t(hit.prim);
    Vec3 ns = ng;
    if (!normals_.empty()) {
        const Vec3 n = normals_[k0] * b0 + normals_[k0 + 1] * b1 + normals_[k0 + 2] * b2;
        const float nl = length(n);
        if (finite3(n) && nl > 0)
            ns = n / nl;
    }
    if (!uvs_.empty()) {
        const Vec2 &t0 = uvs_[k0], &t1 = uvs_[k0 + 1], &t2 = uvs_[k0 + 2];
        sp.uv = {t0[0] * b0 + t1[0] * b1 + t2[0] * b2, t0[1] * b0 + t1[1] * b1 + t2[1] * b2};
    }
    if (!colors_.empty())
        sp.color = colors_[k0] * b0 + colors_[k0 + 1] * b1 + colors_[k0 + 2] * b2;
    sp.ng = ng;
    sp.ns = ns;
    const MaterialDesc& m = materials_[sp.material];
    if (m.normal_texture >= 0 && !uvs_.empty())
        apply_normal_map(sp, m, k0);
    // Face the incoming ray: geometric normal first, the shading normal onto its side.
    if (!sp.front) {
        sp.ng = -sp.ng;
        sp.ns = -sp.ns;
    }
    if (dot(sp.ns, sp.ng) <= 0)
        sp.ns = sp.ng;
    return sp;
}

void RenderScene::apply_normal_map(SurfacePoint& sp, const MaterialDesc& m,
                                   std::size_t k0) const noexcept {
    const TriangleMesh& mesh = scene_->mesh();
    const auto c = mesh.corners(sp.prim);
    Vec3 t, b;
    float sign = 1;
    if (!tangents_.empty() && std::isfinite(tangents_[k0][0])) {
        const auto& a = tangents_[k0];
        t = {a[0], a[1], a[2]};
        sign = a[3] < 0 ? -1.0f : 1.0f;
        b = cross(sp.ns, t) * sign;
    } else {
        const Vec2 &t0 = uvs_[k0], &t1 = uvs_[k0 + 1], &t2 = uvs_[k0 + 2];
        const float du1 = t1[0] - t0[0], dv1 = t1[1] - t0[1], du2 = t2[0] - t0[0],
                    dv2 = t2[1] - t0[1];
        const float det = du1 * dv2 - du2 * dv1;
        if (!(std::fabs(det) > 1e-12f))
            return;
        const Vec3 e1 = c[1] - c[0], e2 = c[2] - c[0];
        t = (e1 * dv2 - e2 * dv1) / det;
        b = (e2 * du1 - e1 * du2) / det;
    }
    t = t - sp.ns * dot(sp.ns, t);
    const float tl = length(t);
    if (!(tl > 0) || !finite3(t))
        return;
    t = t / tl;
    Vec3 bb = cross(sp.ns, t);
    if (dot(bb, b) < 0)
        bb = -bb;
    const Rgba tex = textures_[std::size_t(m.normal_texture)].sample(sp.uv[0], sp.uv[1]);
    const Vec3 local{(2 * tex[0] - 1) * m.normal_scale, (2 * tex[1] - 1) * m.normal_scale,
                     2 * tex[2] - 1};
    const Vec3 n = t * local.x + bb * local.y + sp.ns * local.z;
    const float nl = length(n);
    if (nl > 0 && finite3(n))
        sp.ns = n / nl;
}

Vec3 RenderScene::base_color(const SurfacePoint& sp) const noexcept {
    const MaterialDesc& m = materials_[sp.material];
    Vec3 c = m.base_color * sp.color;
    if (m.base_color_texture >= 0)
        c = c * rgb(textures_[std::size_t(m.base_color_texture)].sample(sp.uv[0], sp.uv[1]));
    return c;
}

void RenderScene::metallic_roughness(const SurfacePoint& sp, float& metallic,
                                     float& roughness) const noexcept {
    const MaterialDesc& m = materials_[sp.material];
    metallic = m.metallic;
    roughness = m.roughness;
    if (m.metallic_roughness_texture >= 0) {
        const Rgba t =
            textures_[std::size_t(m.metallic_roughness_texture)].sample(sp.uv[0], sp.uv[1]);
        roughness *= t[1];
        metallic *= t[2];
    }
}

float RenderScene::opacity(const SurfacePoint& sp) const noexcept {
    const MaterialDesc& m = materials_[sp.material];
    float a = m.opacity;
    if (m.base_color_texture >= 0 && m.opacity < 1)
        a *= textures_[std::size_t(m.base_color_texture)].sample(sp.uv[0], sp.uv[1])[3];
    return a;
}

Vec3 RenderScene::emitted(const SurfacePoint& sp) const noexcept {
    const MaterialDesc& m = materials_[sp.material];
    if (!sp.front && !m.emit_back)
        return {0, 0, 0};
    Vec3 e = m.emission;
    if (m.emission_texture >= 0 && max_component(e) > 0)
        e = e * rgb(textures_[std::size_t(m.emission_texture)].sample(sp.uv[0], sp.uv[1]));
    return e;
}

namespace {
/// Lat-long parameterisation: v = theta / pi from +y, u = phi / (2 pi) from +x towards +z.
void dir_to_uv(const Vec3& d, float rotation, float& u, float& v) {
    const float theta = std::acos(std::clamp(d.y, -1.0f, 1.0f));
    float phi = std::atan2(d.z, d.x) - rotation;
    phi -= 2 * kPi * std::floor(phi / (2 * kPi));
    u = phi / (2 * kPi);
    v = theta / kPi;
}
Vec3 uv_to_dir(float u, float v, float rotation) {
    const float theta = v * kPi, phi = u * 2 * kPi + rotation;
    const float s = std::sin(theta);
    return {s * std::cos(phi), std::cos(theta), s * std::sin(phi)};
}
} // namespace

Vec3 RenderScene::env_lookup(const Vec3& dir) const noexcept {
    if (env_.map.pixels.empty())
        return env_.color * env_.strength;
    float u, v;
    dir_to_uv(dir, env_.rotation, u, v);
    const int x = std::clamp(int(u * float(env_.map.width)), 0, env_.map.width - 1);
    const int y = std::clamp(int(v * float(env_.map.height)), 0, env_.map.height - 1);
    const Vec3 c = env_.map.at(x, y);
    return finite3(c) ? c * env_.color * env_.strength : Vec3{0, 0, 0};
}

Vec3 RenderScene::environment(const Vec3& dir) const noexcept {
    return env_.enabled ? env_lookup(dir) : Vec3{0, 0, 0};
}

float RenderScene::environment_pdf(const Vec3& wi) const noexcept {
    if (!env_.enabled || light_dist_.size() == 0)
        return 0;
    const float sel = light_dist_.probability(env_light_index_);
    if (env_.map.pixels.empty())
        return sel / (4 * kPi);
    float u, v;
    dir_to_uv(wi, env_.rotation, u, v);
    const int w = env_.map.width, h = env_.map.height;
    const int x = std::clamp(int(u * float(w)), 0, w - 1),
              y = std::clamp(int(v * float(h)), 0, h - 1);
    const float pdf_uv = env_.rows.probability(std::size_t(y)) *
                         env_.cols[std::size_t(y)].probability(std::size_t(x)) * float(w) *
                         float(h);
    const float s = std::sin(v * kPi);
    return s > 0 ? sel * pdf_uv / (2 * kPi * kPi * s) : 0.0f;
}

float RenderScene::light_pdf(const Vec3& from, const Vec3& wi, float dist,
                             std::uint32_t prim) const noexcept {
    (void)from;
    if (prim >= prim_light_.size() || prim_light_[prim] < 0)
        return 0;
    const auto li = std::size_t(prim_light_[prim]);
    const auto c = scene_->mesh().corners(prim);
    const Vec3 n = normalize(cross(c[1] - c[0], c[2] - c[0]));
    const float cos_l = std::fabs(dot(n, wi));
    if (!(cos_l > 0))
        return 0;
    return light_dist_.probability(li) * dist * dist / (cos_l * tri_lights_[li].area);
}

bool RenderScene::sample_light(const SurfacePoint& sp, float u0, float u1, float u2,
                               LightSample& out) const noexcept {
    if (light_dist_.size() == 0)
        return false;
    float prob, u0r;
    const std::size_t i = light_dist_.sample(u0, prob, u0r);
    if (!(prob > 0))
        return false;
    if (i < tri_lights_.size()) {
        const TriLight& tl = tri_lights_[i];
        const auto c = scene_->mesh().corners(tl.prim);
        float b1, b2;
        sample_triangle(u1, u2, b1, b2);
        const Vec3 q = c[0] * (1 - b1 - b2) + c[1] * b1 + c[2] * b2;
        const Vec3 d = q - sp.p;
        const float dist = length(d);
        if (!(dist > 0))
            return false;
        out.wi = d / dist;
        out.dist = dist;
        const Vec3 n = cross(c[1] - c[0], c[2] - c[0]);
        const float cos_signed = -dot(n, out.wi) / (2 * tl.area); // > 0: sp sees the front
        const float cos_l = std::fabs(cos_signed);
        if (!(cos_l > 0))
            return false;
        const MaterialDesc& m = materials_[tri_material_[tl.prim]];
        if (m.emission_texture < 0) {
            out.li = cos_signed > 0 || m.emit_back ? m.emission : Vec3{0, 0, 0};
        } else { // textured: the full surface point, for its uv
            const Ray r{sp.p, 0, out.wi, dist};
            out.li = emitted(surface(r, Hit{dist, b1, b2, tl.prim}));
        }
        out.pdf = prob * dist * dist / (cos_l * tl.area);
        out.delta = false;
        return max_component(out.li) > 0;
    }
    if (i < tri_lights_.size() + punctual_.size()) {
        const PunctualLight& pl = punctual_[i - tri_lights_.size()];
        const LightDesc& l = pl.desc;
        out.delta = true;
        out.pdf = prob;
        if (l.type == LightDesc::Type::Directional) {
            out.wi = -l.direction;
            out.dist = std::numeric_limits<float>::infinity();
            out.li = l.color * l.intensity;
            return true;
        }
        const Vec3 d = l.position - sp.p;
        const float dist = length(d);
        if (!(dist > 0))
            return false;
        out.wi = d / dist;
        out.dist = dist;
        float falloff = 1;
        if (l.type == LightDesc::Type::Spot) {
            const float cos_a = dot(-out.wi, l.direction);
            const float x =
                std::clamp((cos_a - pl.cos_outer) / (pl.cos_inner - pl.cos_outer), 0.0f, 1.0f);
            falloff = x * x * (3 - 2 * x);
        }
        out.li = l.color * (l.intensity * falloff / (dist * dist));
        return falloff > 0;
    }
    // The environment.
    out.delta = false;
    out.dist = std::numeric_limits<float>::infinity();
    if (env_.map.pixels.empty()) {
        out.wi = sample_uniform_sphere(u1, u2);
        out.pdf = prob / (4 * kPi);
    } else {
        float py, px, ry, rx;
        const std::size_t y = env_.rows.sample(u1, py, ry);
        const std::size_t x = env_.cols[y].sample(u2, px, rx);
        const float u = (float(x) + rx) / float(env_.map.width);
        const float v = (float(y) + ry) / float(env_.map.height);
        out.wi = uv_to_dir(u, v, env_.rotation);
        const float s = std::sin(v * kPi);
        if (!(s > 0))
            return false;
        out.pdf =
            prob * py * px * float(env_.map.width) * float(env_.map.height) / (2 * kPi * kPi * s);
    }
    out.li = env_lookup(out.wi);
    return out.pdf > 0 && max_component(out.li) > 0;
}

} // namespace tritrace
