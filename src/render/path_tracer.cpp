// SPDX-License-Identifier: MIT
// The path tracer: tiles in parallel; inside a tile, every path of a pass advances one bounce
// at a time, so each bounce's rays (and shadow rays) go to the BVH as one batch.
#include <tritrace/accel/bvh.h>
#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/render/bsdf.h>
#include <tritrace/render/headlight.h>
#include <tritrace/render/renderer.h>

#include <atomic>
#include <cmath>
#include <mutex>

namespace tritrace {

std::optional<Integrator> parse_integrator(std::string_view s) noexcept {
    if (s == "path")
        return Integrator::Path;
    if (s == "preview")
        return Integrator::Preview;
    if (s == "headlight")
        return Integrator::Headlight;
    return std::nullopt;
}
std::optional<PixelFilter> parse_filter(std::string_view s) noexcept {
    if (s == "box")
        return PixelFilter::Box;
    if (s == "gaussian")
        return PixelFilter::Gaussian;
    return std::nullopt;
}
std::optional<ToneMap> parse_tonemap(std::string_view s) noexcept {
    if (s == "aces")
        return ToneMap::Aces;
    if (s == "filmic")
        return ToneMap::Filmic;
    if (s == "linear" || s == "none")
        return ToneMap::Linear;
    return std::nullopt;
}

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

std::uint64_t splitmix(std::uint64_t x) noexcept {
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

/// The random stream of sample `s` of pixel `pixel`: independent of tiles and threads.
Pcg32 pixel_stream(std::uint64_t seed, std::uint64_t pixel, std::uint64_t s) noexcept {
    return Pcg32(splitmix(splitmix(seed ^ 0x5851f42d4c957f2dull) ^ pixel), splitmix(s + 1));
}

bool finite3(const Vec3& v) noexcept {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

/// Samples per progressive pass: 1, 1, 2, 4, 8, then 16 at a time.
int pass_size(int pass) noexcept {
    return pass < 1 ? 1 : (pass < 5 ? 1 << (pass - 1) : 16);
}

/// Per-pixel sums over a window of the image (all of it, or one tile).
struct Accum {
    int w = 0, h = 0;                          ///< window size
    int ox = 0, oy = 0;                        ///< window origin in the image
    int image_w = 0;                           ///< image width (pixel ids for the random streams)
    std::vector<double> color, albedo, normal; // 3 per pixel
    std::vector<std::uint32_t> count;

    void allocate(bool albedo_aov, bool normal_aov) {
        color.assign(std::size_t(w) * std::size_t(h) * 3, 0.0);
        count.assign(std::size_t(w) * std::size_t(h), 0);
        if (albedo_aov)
            albedo.assign(color.size(), 0.0);
        if (normal_aov)
            normal.assign(color.size(), 0.0);
    }
};

struct Path {
    Ray ray;
    Vec3 throughput{1, 1, 1};
    Vec3 radiance{0, 0, 0};
    float prev_pdf = 1;
    bool prev_delta = true;
    int depth = 0;
    int skips = 0; ///< cut-out pass-throughs so far
    Pcg32 rng{0, 0};
};

struct ShadowRay {
    Ray ray;
    Vec3 contribution;
    std::uint32_t path;
};

/// The per-thread working arrays of a tile, kept between tiles and renders so that a tile
/// allocates nothing once they have grown.
struct TileBuffers {
    std::vector<Path> paths;
    std::vector<std::uint32_t> active, next;
    std::vector<Ray> rays;
    std::vector<Hit> hits;
    std::vector<ShadowRay> shadows;
    std::vector<Vec3> albedo, normal;
};

class TileTracer {
public:
    TileTracer(const RenderScene& rs, const Camera& cam, const RenderSettings& st, TileBuffers& b)
        : rs_(rs)
        , cam_(cam)
        , st_(st)
        , paths_(b.paths)
        , active_(b.active)
        , next_(b.next)
        , rays_(b.rays)
        , hits_(b.hits)
        , shadows_(b.shadows)
        , albedo_(b.albedo)
        , normal_(b.normal) {}

    /// Renders samples [s0, s1) of the pixels in [x0, x1) x [y0, y1) into `acc`.
    std::uint64_t run(int x0, int y0, int x1, int y1, int s0, int s1, Accum& acc) {
        const int spp = s1 - s0;
        const std::size_t n = std::size_t(x1 - x0) * std::size_t(y1 - y0) * std::size_t(spp);
        paths_.resize(n);
        active_.clear();
        std::size_t k = 0;
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x)
                for (int s = s0; s < s1; ++s, ++k) {
                    Path& p = paths_[k];
                    p = Path();
                    p.rng = pixel_stream(
                        st_.seed, std::uint64_t(y) * std::uint64_t(acc.image_w) + std::uint64_t(x),
                        std::uint64_t(s));
                    float sx, sy;
                    filter_sample(p.rng, sx, sy);
                    Ray r = cam_.generate_ray(x, y, sx, sy);
                    r.dir = normalize(r.dir);
                    r.t_min = 0;
                    r.t_max = kInf;
                    p.ray = r;
                    active_.push_back(std::uint32_t(k));
                }
        albedo_.assign(n, Vec3{0, 0, 0});
        normal_.assign(n, Vec3{0, 0, 0});
        std::uint64_t rays = 0;
        while (!active_.empty()) {
            rays += trace_bounce();
        }
        // Accumulate in sample order, pixel by pixel.
        k = 0;
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                const std::size_t px =
                    std::size_t(y - acc.oy) * std::size_t(acc.w) + std::size_t(x - acc.ox);
                for (int s = 0; s < spp; ++s, ++k) {
                    Vec3 c = paths_[k].radiance;
                    if (!finite3(c))
                        c = {0, 0, 0}; // a numerical failure: drop the sample, not the pixel
                    if (st_.clamp > 0 && max_component(c) > st_.clamp)
                        c = c * (st_.clamp / max_component(c));
                    for (int ch = 0; ch < 3; ++ch) {
                        acc.color[3 * px + std::size_t(ch)] += double(c[std::size_t(ch)]);
                        if (!acc.albedo.empty())
                            acc.albedo[3 * px + std::size_t(ch)] +=
                                double(albedo_[k][std::size_t(ch)]);
                        if (!acc.normal.empty())
                            acc.normal[3 * px + std::size_t(ch)] +=
                                double(normal_[k][std::size_t(ch)]);
                    }
                }
                acc.count[px] += std::uint32_t(spp);
            }
        return rays;
    }

private:
    void filter_sample(Pcg32& rng, float& sx, float& sy) const {
        if (st_.filter == PixelFilter::Box) {
            sx = rng.next_float();
            sy = rng.next_float();
            return;
        }
        // Gaussian, sigma = radius / 3, truncated at the radius: filter importance sampling.
        const float sigma = std::max(st_.filter_radius, 0.01f) / 3;
        for (;;) {
            const float u1 = std::max(rng.next_float(), 1e-7f), u2 = rng.next_float();
            const float r = sigma * std::sqrt(-2 * std::log(u1));
            const float dx = r * std::cos(2 * kPi * u2), dy = r * std::sin(2 * kPi * u2);
            if (dx * dx + dy * dy <= st_.filter_radius * st_.filter_radius) {
                sx = 0.5f + dx;
                sy = 0.5f + dy;
                return;
            }
        }
    }

    std::uint64_t trace_bounce() {
        const std::size_t n = active_.size();
        rays_.resize(n);
        hits_.resize(n);
        for (std::size_t i = 0; i < n; ++i)
            rays_[i] = paths_[active_[i]].ray;
        rs_.geometry().intersect_serial(rays_, hits_);
        shadows_.clear();
        next_.clear();
        for (std::size_t i = 0; i < n; ++i)
            shade(active_[i], hits_[i]);
        std::uint64_t traced = n + shadows_.size();
        if (!shadows_.empty()) {
            rays_.resize(shadows_.size());
            hits_.resize(shadows_.size());
            for (std::size_t i = 0; i < shadows_.size(); ++i)
                rays_[i] = shadows_[i].ray;
            rs_.geometry().intersect_serial(rays_, hits_, Query::AnyHit);
            for (std::size_t i = 0; i < shadows_.size(); ++i)
                if (!hits_[i].found())
                    paths_[shadows_[i].path].radiance += shadows_[i].contribution;
        }
        active_.swap(next_);
        return traced;
    }

    void shade(std::uint32_t id, const Hit& hit) {
        Path& p = paths_[id];
        const bool primary = p.depth == 0 && p.skips == 0;
        if (!hit.found()) {
            if (rs_.has_environment()) {
                const Vec3 le = rs_.environment(p.ray.dir);
                const float w = p.prev_delta
                                    ? 1.0f
                                    : power_heuristic(p.prev_pdf, rs_.environment_pdf(p.ray.dir));
                p.radiance += p.throughput * le * w;
            }
            return;
        }
        const SurfacePoint sp = rs_.surface(p.ray, hit);
        const MaterialDesc& m = rs_.material(sp.material);
        if (m.opacity < 1 && p.skips < 64) {
            const float a = rs_.opacity(sp);
            if (p.rng.next_float() >= a) { // through the cut-out, same direction
                p.ray.org = offset_ray_origin(sp.p, -sp.ng);
                ++p.skips;
                next_.push_back(id);
                return;
            }
        }
        const Vec3 le = rs_.emitted(sp);
        if (max_component(le) > 0) {
            const float w = p.prev_delta
                                ? 1.0f
                                : power_heuristic(p.prev_pdf, rs_.light_pdf(p.ray.org, p.ray.dir,
                                                                            hit.t, hit.prim));
            p.radiance += p.throughput * le * w;
        }
        const Vec3 base = rs_.base_color(sp);
        if (primary) {
            albedo_[id] = base;
            normal_[id] = sp.ns; // facing the camera, as denoisers expect
        }
        if (p.depth >= st_.max_depth)
            return;
        float metallic, roughness;
        rs_.metallic_roughness(sp, metallic, roughness);
        const bool glass = m.transmission > 0 && p.rng.next_float() < m.transmission;
        const Bsdf bsdf(sp.ns, sp.ng, glass, sp.front, base, metallic, roughness, m.specular,
                        m.ior);
        // Next-event estimation.
        if (!bsdf.is_delta()) {
            const float u0 = p.rng.next_float(), u1 = p.rng.next_float(), u2 = p.rng.next_float();
            LightSample ls;
            if (rs_.sample_light(sp, u0, u1, u2, ls)) {
                float pdf_b;
                const Vec3 f = bsdf.eval(sp.wo, ls.wi, pdf_b);
                const float cosine = std::fabs(dot(ls.wi, sp.ns));
                if (max_component(f) > 0 && cosine > 0) {
                    const float w = ls.delta ? 1.0f : power_heuristic(ls.pdf, pdf_b);
                    const Vec3 c = p.throughput * f * ls.li * (cosine * w / ls.pdf);
                    if (finite3(c) && max_component(c) > 0) {
                        const Vec3 side = dot(ls.wi, sp.ng) > 0 ? sp.ng : -sp.ng;
                        const float tmax = std::isfinite(ls.dist) ? ls.dist * (1 - 1e-4f) : kInf;
                        shadows_.push_back(
                            {Ray{offset_ray_origin(sp.p, side), 0, ls.wi, tmax}, c, id});
                    }
                }
            }
        }
        // Continue the path.
        BsdfSample bs;
        const float u0 = p.rng.next_float(), u1 = p.rng.next_float(), u2 = p.rng.next_float();
        if (!bsdf.sample(sp.wo, u0, u1, u2, bs))
            return;
        if (st_.integrator == Integrator::Preview && !bs.delta)
            return; // preview: direct light only, but through mirrors and glass
        p.throughput = p.throughput * bs.weight;
        if (!finite3(p.throughput) || !(max_component(p.throughput) > 0))
            return;
        p.prev_pdf = bs.pdf;
        p.prev_delta = bs.delta;
        ++p.depth;
        if (p.depth >= 3) { // Russian roulette
            const float q = std::min(0.95f, max_component(p.throughput));
            if (p.rng.next_float() >= q)
                return;
            p.throughput = p.throughput / q;
        }
        const Vec3 side = dot(bs.wi, sp.ng) > 0 ? sp.ng : -sp.ng;
        p.ray = Ray{offset_ray_origin(sp.p, side), 0, bs.wi, kInf};
        next_.push_back(id);
    }

    const RenderScene& rs_;
    const Camera& cam_;
    const RenderSettings& st_;
    std::vector<Path>& paths_;
    std::vector<std::uint32_t>&active_, &next_;
    std::vector<Ray>& rays_;
    std::vector<Hit>& hits_;
    std::vector<ShadowRay>& shadows_;
    std::vector<Vec3>&albedo_, &normal_;
};

/// Depth (distance along the centre ray) and heat (BVH nodes + triangle packets visited).
void render_depth_heat(const RenderScene& rs, const Camera& cam, RenderResult& out, bool depth,
                       bool heat) {
    const int w = cam.width(), h = cam.height();
    if (depth)
        out.depth = Image(w, h);
    if (heat)
        out.heat = Image(w, h);
    const Bvh* bvh = rs.geometry().bvh();
    parallel_for(std::size_t(h), 1, [&](std::size_t y0, std::size_t y1) {
        for (std::size_t y = y0; y < y1; ++y)
            for (int x = 0; x < w; ++x) {
                Ray r = cam.generate_ray(x, int(y));
                r.dir = normalize(r.dir);
                r.t_max = kInf;
                Hit hit;
                if (heat && bvh) {
                    Bvh::WorkCounts wc;
                    hit = bvh->intersect_counted(r, Query::Closest, wc);
                    const float v = float(wc.nodes + wc.packets);
                    out.heat.at(x, int(y)) = {v, float(wc.nodes), float(wc.packets)};
                } else {
                    hit = rs.geometry().intersect(r);
                }
                if (depth)
                    out.depth.at(x, int(y)) = Vec3{1, 1, 1} * (hit.found() ? hit.t : 0.0f);
            }
    });
}

/// Each pixel the mean of its own samples (after a cancelled pass some pixels have more than
/// others: each is still unbiased), the AOVs, and the centre-ray depth and heat.
void resolve(const RenderScene& rs, const Camera& cam, const RenderSettings& st, const Accum& acc,
             RenderResult& out) {
    const int w = cam.width(), h = cam.height();
    auto mean = [&](const std::vector<double>& sum, Image& img) {
        img = Image(w, h);
        out.pixels_rendered = 0;
        for (std::size_t i = 0; i < acc.count.size(); ++i) {
            const double c = acc.count[i];
            out.pixels_rendered += c > 0;
            if (c > 0)
                img.pixels[i] = {float(sum[3 * i] / c), float(sum[3 * i + 1] / c),
                                 float(sum[3 * i + 2] / c)};
        }
    };
    mean(acc.color, out.color);
    if (st.aov_albedo)
        mean(acc.albedo, out.albedo);
    if (st.aov_normal) {
        mean(acc.normal, out.normal);
        for (Vec3& n : out.normal.pixels)
            if (length(n) > 0)
                n = normalize(n);
    }
    if (st.aov_depth || st.aov_heat)
        render_depth_heat(rs, cam, out, st.aov_depth, st.aov_heat);
}

struct TileRect {
    int x0, y0, x1, y1;
};

TileRect tile_rect(const Camera& cam, const RenderSettings& st, std::size_t t) {
    const int ts = std::max(4, st.tile_size), w = cam.width(), h = cam.height();
    const int tiles_x = (w + ts - 1) / ts;
    const int tx = int(t % std::size_t(tiles_x)), ty = int(t / std::size_t(tiles_x));
    return {tx * ts, ty * ts, std::min(w, tx * ts + ts), std::min(h, ty * ts + ts)};
}

} // namespace

std::size_t tile_count(const Camera& cam, const RenderSettings& st) {
    const int ts = std::max(4, st.tile_size);
    return std::size_t((cam.width() + ts - 1) / ts) * std::size_t((cam.height() + ts - 1) / ts);
}

TileData render_tile(const RenderScene& rs, const Camera& cam, const RenderSettings& st,
                     std::size_t tile) {
    const TileRect r = tile_rect(cam, st, tile);
    Accum acc;
    acc.w = r.x1 - r.x0;
    acc.h = r.y1 - r.y0;
    acc.ox = r.x0;
    acc.oy = r.y0;
    acc.image_w = cam.width();
    acc.allocate(st.aov_albedo, st.aov_normal);
    thread_local TileBuffers buffers;
    TileTracer tracer(rs, cam, st, buffers);
    TileData out;
    out.tile = std::uint32_t(tile);
    // The same pass schedule as render(), so every pixel sums the same samples in the same
    // order and the assembled image is bit-identical to a single-process one.
    const int spp = std::max(1, st.spp);
    for (int pass = 0, done = 0; done < spp; ++pass) {
        const int s1 = std::min(spp, done + pass_size(pass));
        out.rays += tracer.run(r.x0, r.y0, r.x1, r.y1, done, s1, acc);
        done = s1;
    }
    out.color = std::move(acc.color);
    out.albedo = std::move(acc.albedo);
    out.normal = std::move(acc.normal);
    out.count = std::move(acc.count);
    return out;
}

RenderResult assemble_tiles(const RenderScene& rs, const Camera& cam, const RenderSettings& st,
                            const std::vector<TileData>& tiles) {
    RenderResult out;
    Accum acc;
    acc.w = acc.image_w = cam.width();
    acc.h = cam.height();
    acc.allocate(st.aov_albedo, st.aov_normal);
    for (const TileData& t : tiles) {
        const TileRect r = tile_rect(cam, st, t.tile);
        const int tw = r.x1 - r.x0;
        for (int y = r.y0; y < r.y1; ++y)
            for (int x = r.x0; x < r.x1; ++x) {
                const std::size_t src =
                    std::size_t(y - r.y0) * std::size_t(tw) + std::size_t(x - r.x0);
                const std::size_t dst = std::size_t(y) * std::size_t(acc.w) + std::size_t(x);
                acc.count[dst] = t.count[src];
                for (int c = 0; c < 3; ++c) {
                    acc.color[3 * dst + std::size_t(c)] = t.color[3 * src + std::size_t(c)];
                    if (!acc.albedo.empty())
                        acc.albedo[3 * dst + std::size_t(c)] = t.albedo[3 * src + std::size_t(c)];
                    if (!acc.normal.empty())
                        acc.normal[3 * dst + std::size_t(c)] = t.normal[3 * src + std::size_t(c)];
                }
            }
        out.rays += t.rays;
    }
    resolve(rs, cam, st, acc, out);
    out.samples = std::max(1, st.spp);
    out.complete = out.pixels_rendered == acc.count.size();
    return out;
}

RenderResult render(const RenderScene& rs, const Camera& cam, const RenderSettings& st) {
    RenderResult out;
    Timer timer;
    const int w = cam.width(), h = cam.height();
    if (st.integrator == Integrator::Headlight) {
        HeadlightOptions ho;
        ho.cancelled = st.cancelled;
        if (st.progress)
            ho.progress = [&](float f) {
                RenderProgress pr;
                pr.fraction = f;
                pr.rays = std::uint64_t(double(f) * w * h);
                pr.seconds = timer.elapsed_ms() / 1e3;
                st.progress(pr);
            };
        out.complete = render_headlight(rs.geometry(), cam, out.color, ho);
        out.samples = out.complete ? 1 : 0;
        out.pixels_rendered = out.complete ? std::size_t(w) * std::size_t(h) : 0;
        out.rays = std::uint64_t(w) * std::uint64_t(h);
        out.seconds = timer.elapsed_ms() / 1e3;
        return out;
    }
    Accum acc;
    acc.w = acc.image_w = w;
    acc.h = h;
    acc.allocate(st.aov_albedo, st.aov_normal);
    const int ts = std::max(4, st.tile_size);
    const int tiles_x = (w + ts - 1) / ts, tiles_y = (h + ts - 1) / ts;
    const std::size_t tiles = std::size_t(tiles_x) * std::size_t(tiles_y);
    const int spp_target = std::max(1, st.spp);
    std::atomic<std::uint64_t> rays{0};
    std::atomic<bool> stop{false};
    std::atomic<std::size_t> tiles_done{0};
    std::mutex progress_mutex;
    int done = 0;
    for (int pass = 0; done < spp_target && !stop; ++pass) {
        const int s0 = done, s1 = std::min(spp_target, done + pass_size(pass));
        tiles_done = 0;
        parallel_for(tiles, 1, [&](std::size_t b, std::size_t e) {
            thread_local TileBuffers buffers;
            TileTracer tracer(rs, cam, st, buffers);
            for (std::size_t t = b; t < e; ++t) {
                if (stop.load(std::memory_order_relaxed) || (st.cancelled && st.cancelled())) {
                    stop = true;
                    return;
                }
                const int tx = int(t % std::size_t(tiles_x)), ty = int(t / std::size_t(tiles_x));
                const int x0 = tx * ts, y0 = ty * ts;
                rays += tracer.run(x0, y0, std::min(w, x0 + ts), std::min(h, y0 + ts), s0, s1, acc);
                const std::size_t td = ++tiles_done;
                if (st.progress) {
                    std::lock_guard lock(progress_mutex);
                    RenderProgress pr;
                    pr.samples_done = done;
                    pr.rays = rays.load();
                    pr.seconds = timer.elapsed_ms() / 1e3;
                    const double within = double(td) / double(tiles);
                    pr.fraction =
                        st.time_budget_s > 0
                            ? std::min(1.0, std::max(pr.seconds / st.time_budget_s,
                                                     (s0 + within * (s1 - s0)) / spp_target))
                            : (s0 + within * (s1 - s0)) / spp_target;
                    st.progress(pr);
                }
            }
        });
        if (stop)
            break;
        done = s1;
        if (st.time_budget_s > 0 && timer.elapsed_ms() / 1e3 >= st.time_budget_s)
            break;
    }
    out.samples = done;
    out.complete = done >= spp_target || (st.time_budget_s > 0 && !stop);
    resolve(rs, cam, st, acc, out);
    out.rays = rays.load();
    out.seconds = timer.elapsed_ms() / 1e3;
    return out;
}

Image tone_map(const Image& linear, ToneMap op, float exposure_ev) {
    Image out = linear;
    const float scale = std::exp2(exposure_ev);
    auto aces = [](float x) { // Narkowicz 2015 fit of the ACES RRT+ODT
        return std::clamp((x * (2.51f * x + 0.03f)) / (x * (2.43f * x + 0.59f) + 0.14f), 0.0f,
                          1.0f);
    };
    auto hable = [](float x) { // Hable's filmic curve, white point 11.2
        auto f = [](float v) {
            constexpr float A = 0.15f, B = 0.50f, C = 0.10f, D = 0.20f, E = 0.02f, F = 0.30f;
            return ((v * (A * v + C * B) + D * E) / (v * (A * v + B) + D * F)) - E / F;
        };
        return std::clamp(f(2 * x) / f(11.2f), 0.0f, 1.0f);
    };
    for (Vec3& p : out.pixels)
        for (std::size_t k = 0; k < 3; ++k) {
            float v = p[k] * scale;
            if (!std::isfinite(v) || v < 0)
                v = 0;
            p[k] = op == ToneMap::Aces     ? aces(v)
                   : op == ToneMap::Filmic ? hable(v)
                                           : std::min(v, 1.0f);
        }
    return out;
}

} // namespace tritrace
