// SPDX-License-Identifier: MIT
// Wavefront OBJ parser: a single pass over the text with std::from_chars, no allocation per line.
#include "mesh_desc_util.h"
#include "parse_util.h"

#include <tritrace/core/file.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/io/scene_io.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <unordered_map>
#include <vector>

namespace tritrace {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

/// Parses OBJ positions and faces; with `scene`, also vt/vn/vertex colours, usemtl and mtllib
/// (MTL files are read relative to the OBJ's folder), into per-corner attributes.
class ObjParser {
public:
    ObjParser(std::string_view text, const std::string& path, SceneDesc* scene = nullptr,
              const LoadLimits& limits = {})
        : text_(detail::skip_utf8_bom(text))
        , path_(path)
        , scene_(scene)
        , limits_(limits) {}

    Expected<TriangleMesh> run() {
        if (text_.empty())
            return Error{path_, 0, 0, "file is empty"};
        if (const void* nul = std::memchr(text_.data(), '\0', text_.size())) {
            const std::size_t at = static_cast<const char*>(nul) - text_.data();
            return Error{path_, line_of(at), 0, "binary data (NUL byte) in a text OBJ file"};
        }
        // Faces usually outnumber vertices about 2:1; a rough guess from the size saves regrowth.
        mesh_.vertices.reserve(text_.size() / 64);
        mesh_.triangles.reserve(text_.size() / 32);
        std::size_t pos = 0, line = 0;
        while (pos < text_.size()) {
            ++line;
            const char* nl =
                static_cast<const char*>(std::memchr(text_.data() + pos, '\n', text_.size() - pos));
            std::size_t end = nl ? static_cast<std::size_t>(nl - text_.data()) : text_.size();
            std::string_view s = text_.substr(pos, end - pos);
            const std::size_t first_line = line;
            if (continues(s)) {
                // A backslash at the end of a line joins the next one (the OBJ specification's
                // line continuation); rare, so the joined line is copied.
                joined_.clear();
                while (continues(s) && end < text_.size()) {
                    joined_.append(s.substr(0, s.find_last_of('\\')));
                    joined_.push_back(' ');
                    pos = end + 1;
                    ++line;
                    nl = static_cast<const char*>(
                        std::memchr(text_.data() + pos, '\n', text_.size() - pos));
                    end = nl ? static_cast<std::size_t>(nl - text_.data()) : text_.size();
                    s = text_.substr(pos, end - pos);
                }
                joined_.append(continues(s) ? s.substr(0, s.find_last_of('\\')) : s);
                s = joined_;
            }
            if (auto err = parse_line(s, first_line))
                return *err;
            pos = end + 1;
        }
        if (mesh_.triangles.empty())
            return Error{path_, 0, 0, "no faces: the file holds no triangles"};
        mesh_.vertices.shrink_to_fit();
        mesh_.triangles.shrink_to_fit();
        return std::move(mesh_);
    }

private:
    /// Whether a line ends in a backslash (before any trailing spaces or carriage return). Not
    /// comments: one ending in a Windows path must not swallow the next line. (Run on every
    /// line: the last character decides for nearly all of them.)
    static bool continues(std::string_view s) {
        std::size_t n = s.size();
        while (n > 0 && detail::is_space(s[n - 1]))
            --n;
        if (n == 0 || s[n - 1] != '\\')
            return false;
        const std::size_t first = s.find_first_not_of(" \t\r\v\f");
        return s[first] != '#';
    }

    std::optional<Error> parse_line(std::string_view s, std::size_t line) {
        detail::Cursor c{s, 0};
        c.skip_space();
        if (c.done() || c.peek() == '#')
            return std::nullopt;
        const std::string_view kw = c.word();
        if (kw == "v")
            return parse_vertex(c, line);
        if (kw == "f")
            return parse_face(c, line);
        if (!scene_)
            return std::nullopt; // vt, vn, o, g, s, usemtl, mtllib, l, p, ...: not used here
        if (kw == "vt")
            return parse_uv(c, line);
        if (kw == "vn")
            return parse_normal(c, line);
        if (kw == "usemtl")
            return use_material(c, line);
        if (kw == "mtllib")
            return load_mtllib(c, line);
        return std::nullopt;
    }

    std::optional<Error> parse_uv(detail::Cursor& c, std::size_t line) {
        Vec2 uv{0, 0};
        for (int k = 0; k < 3; ++k) {
            c.skip_space();
            if (c.done() || c.peek() == '#') {
                if (k == 0)
                    return err(line, c, "texture coordinate needs at least 1 value");
                break;
            }
            float x;
            if (auto e = c.parse_float(x))
                return err(line, c, *e);
            if (k < 2)
                uv[k] = x;
        }
        uvs_.push_back(uv);
        return std::nullopt;
    }

    std::optional<Error> parse_normal(detail::Cursor& c, std::size_t line) {
        Vec3 n;
        for (int k = 0; k < 3; ++k) {
            c.skip_space();
            if (c.done())
                return err(line, c, "normal needs 3 coordinates, found " + std::to_string(k));
            float x;
            if (auto e = c.parse_float(x))
                return err(line, c, *e);
            n[k] = x;
        }
        normals_.push_back(n);
        return std::nullopt;
    }

    std::optional<Error> use_material(detail::Cursor& c, std::size_t line) {
        c.skip_space();
        std::string name(c.s.substr(c.pos));
        while (!name.empty() && detail::is_space(name.back()))
            name.pop_back();
        if (name.empty())
            return err(line, c, "usemtl needs a material name");
        auto it = material_ids_.find(name);
        if (it == material_ids_.end()) {
            // Often the MTL comes later or is missing: a default material under that name.
            if (!warned_.count(name))
                scene_->warnings.push_back(path_ + ":" + std::to_string(line) + ": material '" +
                                           name + "' is not defined (yet); using a default");
            warned_.insert({name, 1});
            MaterialDesc m;
            m.name = name;
            it = material_ids_.emplace(name, std::uint32_t(scene_->materials.size())).first;
            scene_->materials.push_back(std::move(m));
        }
        current_material_ = it->second;
        return std::nullopt;
    }

    std::optional<Error> load_mtllib(detail::Cursor& c, std::size_t line) {
        // The statement lists file names separated by spaces, but exporters also write one name
        // with spaces in it ("mtllib My Model.mtl"): the whole rest of the line is taken as one
        // name when such a file exists, and split otherwise.
        const std::filesystem::path dir = std::filesystem::path(path_).parent_path();
        std::string_view rest = c.s.substr(std::min(c.pos, c.s.size()));
        while (!rest.empty() && detail::is_space(rest.front()))
            rest.remove_prefix(1);
        while (!rest.empty() && detail::is_space(rest.back()))
            rest.remove_suffix(1);
        std::vector<std::string_view> files;
        std::error_code ec;
        if (rest.find_first_of(" \t") != std::string_view::npos &&
            std::filesystem::is_regular_file(dir / std::string(rest), ec)) {
            files.push_back(rest);
        } else {
            for (std::string_view f = c.word(); !f.empty() && f.front() != '#'; f = c.word())
                files.push_back(f);
        }
        for (const std::string_view file : files) {
            const std::filesystem::path mtl = dir / std::string(file);
            auto text = read_file(mtl.string(), limits_.max_file_bytes);
            if (!text) {
                scene_->warnings.push_back(path_ + ":" + std::to_string(line) + ": " +
                                           text.error().to_string() + "; materials use defaults");
                continue;
            }
            auto parsed =
                parse_mtl(std::string_view(text->data(), text->size()), mtl.string(), *scene_);
            if (!parsed)
                return parsed.error();
            for (std::uint32_t id : *parsed) {
                const auto& name = scene_->materials[id].name;
                auto it = material_ids_.find(name);
                if (it == material_ids_.end()) {
                    material_ids_.emplace(name, id);
                } else {
                    // An earlier usemtl made a default material under this name before the
                    // MTL was read: it takes the MTL's definition now.
                    scene_->materials[it->second] = scene_->materials[id];
                }
            }
        }
        return std::nullopt;
    }

    std::optional<Error> parse_vertex(detail::Cursor& c, std::size_t line) {
        Vec3 p;
        for (int k = 0; k < 3; ++k) {
            c.skip_space();
            if (c.done())
                return err(line, c, "vertex needs 3 coordinates, found " + std::to_string(k));
            float x;
            if (auto e = c.parse_float(x))
                return err(line, c, *e);
            p[k] = x;
        }
        // Optional w, or r g b colours: must still be numbers.
        float extra_values[4];
        int extra = 0;
        for (;; ++extra) {
            c.skip_space();
            if (c.done() || c.peek() == '#')
                break;
            float x;
            if (extra >= 4)
                return err(line, c, "too many values in vertex");
            if (auto e = c.parse_float(x))
                return err(line, c, *e);
            extra_values[extra] = x;
        }
        if (scene_) {
            if (extra == 3 && vertex_colors_.empty())
                vertex_colors_.assign(mesh_.vertices.size(), Vec3{1, 1, 1});
            if (!vertex_colors_.empty())
                vertex_colors_.push_back(
                    extra == 3 ? Vec3{extra_values[0], extra_values[1], extra_values[2]}
                               : Vec3{1, 1, 1});
        }
        mesh_.vertices.push_back(p);
        return std::nullopt;
    }

    /// Resolves a 1-based (or negative, relative) OBJ index against `count` items so far.
    std::optional<Error> resolve(long long idx, long long count, const char* what, std::size_t line,
                                 const detail::Cursor& c, std::uint32_t& out) const {
        if (idx == 0)
            return err(line, c, std::string(what) + " index 0 (OBJ indices start at 1)");
        const long long resolved = idx > 0 ? idx - 1 : count + idx;
        if (resolved < 0 || resolved >= count)
            return err(line, c,
                       std::string(what) + " index " + std::to_string(idx) + " out of range (" +
                           std::to_string(count) + " " + what + "s so far)");
        out = static_cast<std::uint32_t>(resolved);
        return std::nullopt;
    }

    std::optional<Error> parse_face(detail::Cursor& c, std::size_t line) {
        corners_.clear();
        corner_uv_.clear();
        corner_n_.clear();
        const auto count = static_cast<long long>(mesh_.vertices.size());
        for (;;) {
            c.skip_space();
            if (c.done() || c.peek() == '#')
                break;
            long long idx;
            if (auto e = c.parse_int(idx))
                return err(line, c, std::string("bad face corner: ") + *e);
            // "/vt", "//vn", "/vt/vn": used with attributes, checked for syntax always.
            long long extra[2] = {0, 0};
            for (int slash = 0; slash < 2 && !c.done() && c.peek() == '/'; ++slash) {
                c.advance();
                if (!c.done() &&
                    (c.peek() == '-' || c.peek() == '+' || (c.peek() >= '0' && c.peek() <= '9'))) {
                    if (auto e = c.parse_int(extra[slash]))
                        return err(line, c, std::string("bad face corner: ") + *e);
                }
            }
            if (!c.done() && !detail::is_space(c.peek()) && c.peek() != '#')
                return err(line, c, "unexpected character in face corner");
            std::uint32_t v;
            if (idx == 0)
                return err(line, c, "face index 0 (OBJ indices start at 1)");
            const long long resolved = idx > 0 ? idx - 1 : count + idx;
            if (resolved < 0 || resolved >= count)
                return err(line, c,
                           "face index " + std::to_string(idx) + " out of range (" +
                               std::to_string(count) + " vertices so far)");
            v = static_cast<std::uint32_t>(resolved);
            corners_.push_back(v);
            if (scene_) {
                std::uint32_t t = kNone, n = kNone;
                if (extra[0] != 0)
                    if (auto e = resolve(extra[0], (long long)uvs_.size(), "texture coordinate",
                                         line, c, t))
                        return e;
                if (extra[1] != 0)
                    if (auto e =
                            resolve(extra[1], (long long)normals_.size(), "normal", line, c, n))
                        return e;
                corner_uv_.push_back(t);
                corner_n_.push_back(n);
            }
        }
        if (corners_.size() < 3)
            return err(line, c,
                       "face needs at least 3 vertices, found " + std::to_string(corners_.size()));
        for (std::size_t i = 1; i + 1 < corners_.size(); ++i) {
            mesh_.triangles.push_back({corners_[0], corners_[i], corners_[i + 1]});
            if (scene_) {
                for (std::size_t k : {std::size_t(0), i, i + 1}) {
                    tri_uv_.push_back(corner_uv_[k]);
                    tri_n_.push_back(corner_n_[k]);
                }
                tri_material_.push_back(current_material_);
            }
        }
        return std::nullopt;
    }

    Error err(std::size_t line, const detail::Cursor& c, std::string msg) const {
        return Error{path_, line, c.pos + 1, std::move(msg)};
    }
    std::size_t line_of(std::size_t offset) const {
        std::size_t n = 1;
        for (std::size_t i = 0; i < offset; ++i)
            n += text_[i] == '\n';
        return n;
    }

public:
    /// After run(): the attributes, per corner, into `out` (which already holds the mesh).
    void finish_scene(MeshDesc& out) {
        const std::size_t corners = tri_n_.size();
        bool any_n = false, any_uv = false;
        for (std::size_t i = 0; i < corners; ++i) {
            any_n |= tri_n_[i] != kNone;
            any_uv |= tri_uv_[i] != kNone;
        }
        if (any_n) {
            out.normals.resize(corners);
            for (std::size_t i = 0; i < corners; ++i)
                out.normals[i] = tri_n_[i] != kNone ? normals_[tri_n_[i]] : Vec3{kNaN, kNaN, kNaN};
        }
        if (any_uv) {
            out.uvs.resize(corners);
            for (std::size_t i = 0; i < corners; ++i)
                out.uvs[i] = tri_uv_[i] != kNone ? uvs_[tri_uv_[i]] : Vec2{0, 0};
        }
        out.colors = detail::per_corner(out.mesh, vertex_colors_);
        if (!scene_->materials.empty()) {
            out.materials = std::move(tri_material_);
            // Faces before the first usemtl get a default material of their own.
            bool unassigned = false;
            for (std::uint32_t& m : out.materials)
                unassigned |= m == kNone;
            if (unassigned) {
                const auto id = std::uint32_t(scene_->materials.size());
                scene_->materials.push_back(MaterialDesc::named("default"));
                for (std::uint32_t& m : out.materials)
                    if (m == kNone)
                        m = id;
            }
        }
    }

private:
    static constexpr std::uint32_t kNone = 0xFFFFFFFFu;

    std::string_view text_;
    const std::string& path_;
    SceneDesc* scene_;
    LoadLimits limits_;
    TriangleMesh mesh_;
    std::string joined_; // a logical line joined from continued ones
    std::vector<std::uint32_t> corners_, corner_uv_, corner_n_;
    // With attributes:
    std::vector<Vec2> uvs_;
    std::vector<Vec3> normals_, vertex_colors_;
    std::vector<std::uint32_t> tri_uv_, tri_n_, tri_material_; // per corner / per triangle
    std::unordered_map<std::string, std::uint32_t> material_ids_;
    std::unordered_map<std::string, int> warned_;
    std::uint32_t current_material_ = kNone;
};

} // namespace

Expected<TriangleMesh> parse_obj(std::string_view text, const std::string& path) {
    return ObjParser(text, path).run();
}

Expected<SceneDesc> parse_obj_scene(std::string_view text, const std::string& path,
                                    const LoadLimits& limits) {
    SceneDesc scene;
    ObjParser parser(text, path, &scene, limits);
    auto mesh = parser.run();
    if (!mesh)
        return mesh.error();
    MeshDesc desc = detail::named_mesh(std::move(*mesh), path);
    parser.finish_scene(desc);
    scene.meshes.push_back(std::move(desc));
    return scene;
}

} // namespace tritrace
