// SPDX-License-Identifier: MIT
// Wavefront OBJ parser: a single pass over the text with std::from_chars, no allocation per line.
#include "parse_util.h"

#include <tritrace/io/mesh_io.h>

#include <cstring>
#include <vector>

namespace tritrace {

namespace {

class ObjParser {
public:
    ObjParser(std::string_view text, const std::string& path)
        : text_(text)
        , path_(path) {}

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
            const std::size_t end = nl ? static_cast<std::size_t>(nl - text_.data()) : text_.size();
            if (auto err = parse_line(text_.substr(pos, end - pos), line))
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
        return std::nullopt; // vt, vn, o, g, s, usemtl, mtllib, l, p, ...: not used here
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
        for (int extra = 0;; ++extra) {
            c.skip_space();
            if (c.done() || c.peek() == '#')
                break;
            float x;
            if (extra >= 4)
                return err(line, c, "too many values in vertex");
            if (auto e = c.parse_float(x))
                return err(line, c, *e);
        }
        mesh_.vertices.push_back(p);
        return std::nullopt;
    }

    std::optional<Error> parse_face(detail::Cursor& c, std::size_t line) {
        corners_.clear();
        const auto count = static_cast<long long>(mesh_.vertices.size());
        for (;;) {
            c.skip_space();
            if (c.done() || c.peek() == '#')
                break;
            long long idx;
            if (auto e = c.parse_int(idx))
                return err(line, c, std::string("bad face corner: ") + *e);
            // Skip "/vt", "//vn", "/vt/vn": only the position index matters here.
            for (int slash = 0; slash < 2 && !c.done() && c.peek() == '/'; ++slash) {
                c.advance();
                if (!c.done() &&
                    (c.peek() == '-' || c.peek() == '+' || (c.peek() >= '0' && c.peek() <= '9'))) {
                    long long ignored;
                    if (auto e = c.parse_int(ignored))
                        return err(line, c, std::string("bad face corner: ") + *e);
                }
            }
            if (!c.done() && !detail::is_space(c.peek()) && c.peek() != '#')
                return err(line, c, "unexpected character in face corner");
            if (idx == 0)
                return err(line, c, "face index 0 (OBJ indices start at 1)");
            const long long resolved = idx > 0 ? idx - 1 : count + idx;
            if (resolved < 0 || resolved >= count)
                return err(line, c,
                           "face index " + std::to_string(idx) + " out of range (" +
                               std::to_string(count) + " vertices so far)");
            corners_.push_back(static_cast<std::uint32_t>(resolved));
        }
        if (corners_.size() < 3)
            return err(line, c,
                       "face needs at least 3 vertices, found " + std::to_string(corners_.size()));
        for (std::size_t i = 1; i + 1 < corners_.size(); ++i)
            mesh_.triangles.push_back({corners_[0], corners_[i], corners_[i + 1]});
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

    std::string_view text_;
    const std::string& path_;
    TriangleMesh mesh_;
    std::vector<std::uint32_t> corners_;
};

} // namespace

Expected<TriangleMesh> parse_obj(std::string_view text, const std::string& path) {
    return ObjParser(text, path).run();
}

} // namespace tritrace
