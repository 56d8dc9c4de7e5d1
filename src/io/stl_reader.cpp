// SPDX-License-Identifier: MIT
// STL, binary and ASCII. Corners are welded by exact position so that shared edges share
// vertices (STL stores each triangle's corners separately).
#include "mesh_desc_util.h"
#include "parse_util.h"

#include <tritrace/io/scene_io.h>

#include <cstring>
#include <filesystem>
#include <unordered_map>

namespace tritrace {

namespace {

struct Welder {
    TriangleMesh mesh;
    struct Hash {
        std::size_t operator()(const Vec3& p) const noexcept {
            std::uint32_t b[3];
            std::memcpy(b, &p, sizeof b);
            return (std::size_t(b[0]) * 73856093u) ^ (std::size_t(b[1]) * 19349663u) ^
                   (std::size_t(b[2]) * 83492791u);
        }
    };
    std::unordered_map<Vec3, std::uint32_t, Hash> ids;

    std::uint32_t add(Vec3 p) {
        if (p.x == 0)
            p.x = 0; // -0 and +0 are one position
        if (p.y == 0)
            p.y = 0;
        if (p.z == 0)
            p.z = 0;
        auto [it, inserted] = ids.try_emplace(p, std::uint32_t(mesh.vertices.size()));
        if (inserted)
            mesh.vertices.push_back(p);
        return it->second;
    }
    void triangle(const Vec3 (&c)[3]) {
        mesh.triangles.push_back({add(c[0]), add(c[1]), add(c[2])});
    }
};

Expected<SceneDesc> finish(Welder& w, const std::string& path) {
    if (w.mesh.triangles.empty())
        return Error{path, 0, 0, "no faces: the file holds no triangles"};
    SceneDesc scene;
    scene.meshes.push_back(detail::named_mesh(std::move(w.mesh), path));
    return scene;
}

Expected<SceneDesc> parse_binary(std::string_view b, const std::string& path) {
    std::uint32_t count;
    std::memcpy(&count, b.data() + 80, 4);
    Welder w;
    w.mesh.triangles.reserve(count);
    for (std::uint32_t i = 0; i < count; ++i) {
        const char* rec = b.data() + 84 + 50 * std::size_t(i);
        float f[12];
        std::memcpy(f, rec, sizeof f); // normal, then three corners (little-endian floats)
        Vec3 c[3];
        for (int k = 0; k < 3; ++k) {
            c[k] = {f[3 + 3 * k], f[4 + 3 * k], f[5 + 3 * k]};
            if (!is_finite(c[k]))
                return Error{path, 0, 0,
                             "non-finite vertex in triangle " + std::to_string(i) + " (at byte " +
                                 std::to_string(84 + 50 * std::size_t(i)) + ")"};
        }
        w.triangle(c);
    }
    return finish(w, path);
}

Expected<SceneDesc> parse_ascii(std::string_view text, const std::string& path) {
    Welder w;
    Vec3 c[3];
    int corner = 0;
    std::size_t pos = 0, line = 0;
    bool in_facet = false;
    while (pos < text.size()) {
        ++line;
        std::size_t end = text.find('\n', pos);
        if (end == std::string_view::npos)
            end = text.size();
        detail::Cursor cur{text.substr(pos, end - pos), 0};
        pos = end + 1;
        const std::string_view kw = cur.word();
        auto fail = [&](const std::string& msg) { return Error{path, line, cur.pos + 1, msg}; };
        if (kw.empty() || kw == "solid" || kw == "outer" || kw == "endloop" || kw == "endsolid")
            continue;
        if (kw == "facet") {
            if (in_facet)
                return fail("facet inside a facet (missing endfacet)");
            in_facet = true;
            corner = 0;
        } else if (kw == "vertex") {
            if (!in_facet)
                return fail("vertex outside a facet");
            if (corner == 3)
                return fail("facet with more than 3 vertices");
            for (int k = 0; k < 3; ++k) {
                cur.skip_space();
                if (cur.done())
                    return fail("vertex needs 3 coordinates, found " + std::to_string(k));
                float x;
                if (auto e = cur.parse_float(x))
                    return fail(*e);
                c[corner][k] = x;
            }
            ++corner;
        } else if (kw == "endfacet") {
            if (!in_facet || corner != 3)
                return fail("facet needs 3 vertices, found " + std::to_string(corner));
            w.triangle(c);
            in_facet = false;
        } else {
            return fail("unexpected '" + std::string(kw) + "' in ASCII STL");
        }
    }
    if (in_facet)
        return Error{path, line, 0, "file ends inside a facet"};
    return finish(w, path);
}

} // namespace

Expected<SceneDesc> parse_stl(std::string_view bytes, const std::string& path) {
    if (bytes.empty())
        return Error{path, 0, 0, "file is empty"};
    // Binary files may also begin with "solid": the size formula decides.
    if (bytes.size() >= 84) {
        std::uint32_t count;
        std::memcpy(&count, bytes.data() + 80, 4);
        if (bytes.size() == 84 + 50 * std::uint64_t(count))
            return parse_binary(bytes, path);
    }
    if (const std::string_view text = detail::skip_utf8_bom(bytes);
        text.substr(0, 5) == "solid" && std::memchr(text.data(), '\0', text.size()) == nullptr)
        return parse_ascii(text, path);
    if (bytes.size() < 84)
        return Error{path, 0, 0,
                     "too short for a binary STL (" + std::to_string(bytes.size()) +
                         " bytes) and not ASCII"};
    std::uint32_t count;
    std::memcpy(&count, bytes.data() + 80, 4);
    return Error{path, 0, 0,
                 "binary STL header says " + std::to_string(count) + " triangles (" +
                     std::to_string(84 + 50 * std::uint64_t(count)) + " bytes), file has " +
                     std::to_string(bytes.size()) + " bytes"};
}

} // namespace tritrace
