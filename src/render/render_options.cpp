// SPDX-License-Identifier: MIT
// RenderOptions: parsing, the scene file's settings, and the camera and renderer settings.
#include <tritrace/render/render_options.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <stdexcept>

namespace tritrace {

namespace {

const char* const kIntegrators[] = {"path", "preview", "headlight"};
const char* const kFilters[] = {"gaussian", "box"};
const char* const kToneMaps[] = {"aces", "filmic", "linear"};
const char* const kAovs[] = {"albedo", "normal", "depth", "heat"};

template <std::size_t N>
std::optional<std::string> one_of(const std::string& key, const std::string& v,
                                  const char* const (&names)[N], std::string& out) {
    for (const char* n : names)
        if (v == n) {
            out = v;
            return std::nullopt;
        }
    std::string list;
    for (const char* n : names)
        list += std::string(list.empty() ? "" : ", ") + n;
    return key + ": expected one of " + list + ", not '" + v + "'";
}

template <typename T>
std::optional<std::string> number(const std::string& key, const std::string& v, double lo,
                                  double hi, T& out) {
    double d = 0;
    const auto r = std::from_chars(v.data(), v.data() + v.size(), d);
    if (r.ec != std::errc() || r.ptr != v.data() + v.size() || !(d >= lo && d <= hi) ||
        (std::is_integral_v<T> && d != std::floor(d))) {
        auto bound = [](double b) { // 1 and 65536 for integers, not 1.0 and 65536.0
            return std::is_integral_v<T> ? nlohmann::json(static_cast<long long>(b)).dump()
                                         : nlohmann::json(b).dump();
        };
        return key + ": expected " + (std::is_integral_v<T> ? "an integer" : "a number") + " in [" +
               bound(lo) + ", " + bound(hi) + "], not '" + v + "'";
    }
    out = static_cast<T>(d);
    return std::nullopt;
}

std::optional<std::string> vec3(const std::string& key, const std::string& v,
                                std::optional<Vec3>& out) {
    Vec3 r;
    std::size_t pos = 0;
    for (int k = 0; k < 3; ++k) {
        const std::size_t end = k < 2 ? v.find(',', pos) : v.size();
        if (end == std::string::npos)
            return key + ": expected x,y,z";
        float f = 0;
        if (auto e = number(key, v.substr(pos, end - pos), -3.4e38, 3.4e38, f))
            return key + ": expected x,y,z of finite numbers";
        r[k] = f;
        pos = end + 1;
    }
    out = r;
    return std::nullopt;
}

} // namespace

std::optional<std::string> RenderOptions::set(const std::string& key, const std::string& v) {
    if (key == "width")
        return number(key, v, 1, 65536, width);
    if (key == "height")
        return number(key, v, 1, 65536, height);
    if (key == "fov") {
        float f = 0;
        if (auto e = number(key, v, 0.01, 179.9, f))
            return e;
        fov = f;
        return std::nullopt;
    }
    if (key == "eye")
        return vec3(key, v, eye);
    if (key == "target")
        return vec3(key, v, target);
    if (key == "up")
        return vec3(key, v, up);
    if (key == "integrator")
        return one_of(key, v, kIntegrators, integrator);
    if (key == "spp") {
        int s = 0;
        if (auto e = number(key, v, 1, 1 << 20, s))
            return e;
        spp = s;
        return std::nullopt;
    }
    if (key == "time")
        return number(key, v, 0, 1e7, time);
    if (key == "max_depth")
        return number(key, v, 1, 1024, max_depth);
    if (key == "filter")
        return one_of(key, v, kFilters, filter);
    if (key == "filter_radius")
        return number(key, v, 0.1, 8, filter_radius);
    if (key == "tonemap")
        return one_of(key, v, kToneMaps, tonemap);
    if (key == "exposure")
        return number(key, v, -32, 32, exposure);
    if (key == "seed")
        return number(key, v, 0, 1.8e19, seed);
    if (key == "clamp")
        return number(key, v, 0, 3.4e38, clamp);
    if (key == "aov") {
        aov.clear();
        std::size_t pos = 0;
        while (pos <= v.size() && !v.empty()) {
            const std::size_t end = std::min(v.find(',', pos), v.size());
            std::string name;
            if (auto e = one_of(key, v.substr(pos, end - pos), kAovs, name))
                return e;
            aov.push_back(name);
            pos = end + 1;
        }
        return std::nullopt;
    }
    return key + ": unknown setting";
}

std::optional<Error> apply_scene_settings(const std::string& json_text, const std::string& path,
                                          RenderOptions& opt,
                                          const std::function<bool(const std::string&)>& keep) {
    if (json_text.empty())
        return std::nullopt;
    const auto j = nlohmann::json::parse(json_text);
    for (auto it = j.begin(); it != j.end(); ++it) {
        if (keep && keep(it.key()))
            continue;
        std::string text;
        const auto& v = it.value();
        if (v.is_string()) {
            text = v.get<std::string>();
        } else if (v.is_number() || v.is_boolean()) {
            text = v.dump();
        } else if (v.is_array()) {
            for (const auto& e : v) {
                if (!text.empty())
                    text.push_back(',');
                text.append(e.is_string() ? e.get<std::string>() : e.dump());
            }
        } else {
            return Error{path, 0, 0, "render." + it.key() + ": unexpected " + v.type_name()};
        }
        if (auto e = opt.set(it.key(), text))
            return Error{path, 0, 0, "render." + *e};
    }
    return std::nullopt;
}

Camera make_camera(const Aabb& bounds, const std::optional<CameraSpec>& spec,
                   const RenderOptions& opt) {
    constexpr std::uint64_t kMaxPixels = std::uint64_t(1) << 28;
    if (std::uint64_t(opt.width) * std::uint64_t(opt.height) > kMaxPixels)
        throw std::invalid_argument("image of " + std::to_string(opt.width) + "x" +
                                    std::to_string(opt.height) +
                                    " pixels is too large (at most 2^28 pixels)");
    float fov = 45;
    if (spec && spec->fov_y_degrees)
        fov = std::clamp(*spec->fov_y_degrees, 0.01f, 179.9f);
    if (opt.fov)
        fov = *opt.fov;
    CameraDesc cd = Camera::frame(bounds, opt.width, opt.height, fov);
    if (spec) {
        if (spec->eye)
            cd.eye = *spec->eye;
        if (spec->target)
            cd.target = *spec->target;
        if (spec->up)
            cd.up = *spec->up;
    }
    if (opt.eye)
        cd.eye = *opt.eye;
    if (opt.target)
        cd.target = *opt.target;
    if (opt.up)
        cd.up = *opt.up;
    return Camera(cd);
}

Camera make_camera(const RenderScene& scene, const RenderOptions& opt) {
    return make_camera(scene.geometry().mesh().bounds(), scene.camera_spec(), opt);
}

RenderSettings make_settings(const RenderOptions& opt) {
    RenderSettings st;
    st.integrator = parse_integrator(opt.integrator).value_or(Integrator::Path);
    st.spp = opt.spp.value_or(st.integrator == Integrator::Preview ? 16 : 64);
    st.time_budget_s = opt.time;
    st.max_depth = opt.max_depth;
    st.filter = parse_filter(opt.filter).value_or(PixelFilter::Gaussian);
    st.filter_radius = opt.filter_radius;
    st.seed = opt.seed;
    st.clamp = opt.clamp;
    for (const std::string& v : opt.aov) {
        st.aov_albedo |= v == "albedo";
        st.aov_normal |= v == "normal";
        st.aov_depth |= v == "depth";
        st.aov_heat |= v == "heat";
    }
    return st;
}

} // namespace tritrace
