// SPDX-License-Identifier: MIT
// Wavefront MTL: the classic Phong-style parameters mapped onto MaterialDesc.
#include "parse_util.h"

#include <tritrace/io/scene_io.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>

namespace tritrace {

namespace {

struct MtlState {
    MaterialDesc m;
    std::optional<Vec3> ks, tf;
    std::optional<float> ns, d;
    bool pr = false; ///< roughness given directly (Pr), not derived from Ns
    int illum = 2;
};

/// Phong exponent to GGX: alpha = sqrt(2 / (Ns + 2)) (the usual Beckmann-Phong match), and
/// perceptual roughness = sqrt(alpha).
float roughness_from_ns(float ns) {
    const float alpha = std::sqrt(2.0f / (std::max(ns, 0.0f) + 2.0f));
    return std::sqrt(alpha);
}

MaterialDesc finish(MtlState& st) {
    MaterialDesc m = st.m;
    const bool has_ks = st.ks && (st.ks->x > 0 || st.ks->y > 0 || st.ks->z > 0);
    if (!st.pr)
        m.roughness = st.ns ? roughness_from_ns(*st.ns) : 1.0f;
    if (st.d)
        m.opacity = std::clamp(*st.d, 0.0f, 1.0f);
    switch (st.illum) {
    case 0:
    case 1: // colour / diffuse only
        break;
    case 5: // a Fresnel mirror: a conductor tinted by Ks
        m.metallic = 1;
        if (has_ks)
            m.base_color = *st.ks;
        break;
    case 4:
    case 6:
    case 7:
    case 9: // glass: the transparency is the refraction, not a cut-out
        m.transmission = 1;
        m.opacity = 1;
        m.base_color = st.tf.value_or(Vec3{1, 1, 1}); // glass is tinted by Tf, not Kd
        if (has_ks)
            m.specular = *st.ks;
        break;
    default: // 2, 3, 8: diffuse + specular highlight
        if (has_ks)
            m.specular = *st.ks;
        break;
    }
    return m;
}

/// The file name of a texture statement: the options before it (-bm 1, -s 1 1 1, -clamp on,
/// ...; Wavefront's list, with their argument counts) skipped, and the rest of the line,
/// spaces included, taken as the name.
std::string texture_file_name(const std::string& args) {
    static const std::pair<const char*, int> kOptions[] = {
        {"-blendu", 1},  {"-blendv", 1}, {"-boost", 1},  {"-mm", 2},    {"-o", 3},
        {"-s", 3},       {"-t", 3},      {"-texres", 1}, {"-clamp", 1}, {"-bm", 1},
        {"-imfchan", 1}, {"-type", 1},   {"-cc", 1}};
    std::size_t pos = 0;
    auto skip_space = [&] {
        while (pos < args.size() && detail::is_space(args[pos]))
            ++pos;
    };
    auto word = [&] {
        skip_space();
        const std::size_t b = pos;
        while (pos < args.size() && !detail::is_space(args[pos]))
            ++pos;
        return args.substr(b, pos - b);
    };
    for (;;) {
        skip_space();
        const std::size_t before = pos;
        const std::string w = word();
        int count = -1;
        for (const auto& [name, n] : kOptions)
            if (w == name)
                count = n;
        if (count < 0) {
            pos = before;
            break;
        }
        // -o, -s and -t take one to three numbers: stop at the first word that is not one.
        for (int k = 0; k < count; ++k) {
            skip_space();
            const std::size_t at = pos;
            const std::string arg = word();
            float f;
            const bool numeric =
                std::from_chars(arg.data(), arg.data() + arg.size(), f).ec == std::errc();
            if (k > 0 && count == 3 && !numeric) {
                pos = at;
                break;
            }
        }
    }
    skip_space();
    std::string name = args.substr(pos);
    while (!name.empty() && detail::is_space(name.back()))
        name.pop_back();
    return name;
}

} // namespace

Expected<std::vector<std::uint32_t>> parse_mtl(std::string_view text, const std::string& path,
                                               SceneDesc& scene) {
    text = detail::skip_utf8_bom(text);
    std::vector<std::uint32_t> added;
    std::optional<MtlState> cur;
    const std::filesystem::path dir = std::filesystem::path(path).parent_path();
    auto flush = [&] {
        if (cur) {
            added.push_back(std::uint32_t(scene.materials.size()));
            scene.materials.push_back(finish(*cur));
        }
    };
    std::size_t pos = 0, line = 0;
    while (pos < text.size()) {
        ++line;
        std::size_t end = text.find('\n', pos);
        if (end == std::string_view::npos)
            end = text.size();
        detail::Cursor c{text.substr(pos, end - pos), 0};
        pos = end + 1;
        c.skip_space();
        if (c.done() || c.peek() == '#')
            continue;
        const std::string_view kw = c.word();
        auto fail = [&](const std::string& msg) { return Error{path, line, c.pos + 1, msg}; };
        auto rest = [&] {
            c.skip_space();
            std::string r(c.s.substr(c.pos));
            while (!r.empty() && detail::is_space(r.back()))
                r.pop_back();
            return r;
        };
        auto numbers = [&](int want, float* out) -> std::optional<Error> {
            for (int k = 0; k < want; ++k) {
                c.skip_space();
                if (c.done() || c.peek() == '#') {
                    if (k == 1 && want == 3) { // "Kd 0.5" means grey
                        out[1] = out[2] = out[0];
                        return std::nullopt;
                    }
                    return fail(std::string(kw) + " needs " + std::to_string(want) +
                                " numbers, found " + std::to_string(k));
                }
                if (auto e = c.parse_float(out[k]))
                    return fail(*e);
            }
            return std::nullopt;
        };
        if (kw == "newmtl") {
            flush();
            cur.emplace();
            cur->m.name = rest();
            if (cur->m.name.empty())
                return fail("newmtl needs a name");
            continue;
        }
        if (!cur) {
            if (kw == "Kd" || kw == "Ks" || kw == "Ke" || kw == "Ns" || kw == "d")
                return fail(std::string(kw) + " before any newmtl");
            continue;
        }
        float v[3] = {0, 0, 0};
        if (kw == "Kd" || kw == "Ks" || kw == "Ke" || kw == "Tf") {
            if (c.word() == "spectral" || c.s.find("xyz") != std::string_view::npos)
                continue; // spectral/CIE forms are rare; keep the defaults
            c.pos = 0;
            c.word();
            if (auto e = numbers(3, v))
                return *e;
            const Vec3 col{v[0], v[1], v[2]};
            if (kw == "Kd")
                cur->m.base_color = col;
            else if (kw == "Ks")
                cur->ks = col;
            else if (kw == "Ke")
                cur->m.emission = col;
            else
                cur->tf = col;
        } else if (kw == "Ns" || kw == "Ni" || kw == "d" || kw == "Tr" || kw == "Pr" ||
                   kw == "Pm" || kw == "illum") {
            if (auto e = numbers(1, v))
                return *e;
            if (kw == "Ns")
                cur->ns = v[0];
            else if (kw == "Ni")
                cur->m.ior = v[0] >= 1.0f ? v[0] : 1.5f;
            else if (kw == "d")
                cur->d = v[0];
            else if (kw == "Tr")
                cur->d = 1.0f - v[0];
            else if (kw == "Pr")
                cur->m.roughness = std::clamp(v[0], 0.0f, 1.0f), cur->pr = true;
            else if (kw == "Pm")
                cur->m.metallic = std::clamp(v[0], 0.0f, 1.0f);
            else if (v[0] >= 0 && v[0] <= 10 && v[0] == std::floor(v[0]))
                cur->illum = int(v[0]);
            else // converting a huge value to int would be undefined
                return fail("illum must be an integer from 0 to 10");
        } else if (kw == "map_Kd" || kw == "map_Ke" || kw == "norm" || kw == "map_Bump" ||
                   kw == "bump") {
            std::string file = texture_file_name(rest());
            if (file.empty())
                return fail(std::string(kw) + " needs a file name");
            std::replace(file.begin(), file.end(), '\\', '/'); // exporters on Windows
            TextureDesc t;
            t.path = (dir / file).string();
            t.srgb = kw == "map_Kd" || kw == "map_Ke";
            const int id = int(scene.textures.size());
            scene.textures.push_back(std::move(t));
            if (kw == "map_Kd")
                cur->m.base_color_texture = id;
            else if (kw == "map_Ke")
                cur->m.emission_texture = id, cur->m.emission = cur->m.emission == Vec3{0, 0, 0}
                                                                    ? Vec3{1, 1, 1}
                                                                    : cur->m.emission;
            else
                cur->m.normal_texture = id;
        }
        // Others (Ka, map_Ka, map_Ks, refl, ...) do not change how we render: skipped.
    }
    flush();
    return added;
}

} // namespace tritrace
