// SPDX-License-Identifier: MIT
// PLY parser: header, then ascii or binary (either endianness) element data.
#include "mesh_desc_util.h"
#include "parse_util.h"

#include <tritrace/io/mesh_io.h>
#include <tritrace/io/scene_io.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <vector>

namespace tritrace {

namespace {

enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };

std::optional<PlyType> parse_type(std::string_view s) {
    if (s == "char" || s == "int8")
        return PlyType::I8;
    if (s == "uchar" || s == "uint8")
        return PlyType::U8;
    if (s == "short" || s == "int16")
        return PlyType::I16;
    if (s == "ushort" || s == "uint16")
        return PlyType::U16;
    if (s == "int" || s == "int32")
        return PlyType::I32;
    if (s == "uint" || s == "uint32")
        return PlyType::U32;
    if (s == "float" || s == "float32")
        return PlyType::F32;
    if (s == "double" || s == "float64")
        return PlyType::F64;
    return std::nullopt;
}

std::size_t type_size(PlyType t) {
    switch (t) {
    case PlyType::I8:
    case PlyType::U8:
        return 1;
    case PlyType::I16:
    case PlyType::U16:
        return 2;
    case PlyType::I32:
    case PlyType::U32:
    case PlyType::F32:
        return 4;
    case PlyType::F64:
        return 8;
    }
    return 1;
}

bool is_integer(PlyType t) {
    return t != PlyType::F32 && t != PlyType::F64;
}

struct Property {
    std::string name;
    PlyType type = PlyType::F32;
    bool is_list = false;
    PlyType count_type = PlyType::U8;
};

struct Element {
    std::string name;
    std::uint64_t count = 0;
    std::vector<Property> props;
};

enum class Format { Ascii, BinaryLittle, BinaryBig };

class PlyParser {
public:
    PlyParser(std::string_view bytes, const std::string& path)
        : data_(detail::skip_utf8_bom(bytes))
        , path_(path) {}

    Expected<TriangleMesh> run() {
        if (data_.empty())
            return Error{path_, 0, 0, "file is empty"};
        if (auto e = parse_header())
            return *e;
        if (auto e = check_elements())
            return *e;
        for (const Element& el : elements_)
            if (auto e = format_ == Format::Ascii ? read_ascii(el) : read_binary(el))
                return *e;
        if (mesh_.triangles.empty())
            return Error{path_, 0, 0, "no faces: the file holds no triangles"};
        const std::size_t nv = mesh_.vertices.size();
        for (std::size_t i = 0; i < mesh_.triangles.size(); ++i)
            for (std::uint32_t idx : mesh_.triangles[i])
                if (idx >= nv)
                    return Error{path_, 0, 0,
                                 "face index " + std::to_string(idx) + " out of range (" +
                                     std::to_string(nv) + " vertices) in triangle " +
                                     std::to_string(i)};
        return std::move(mesh_);
    }

private:
    // --- header -------------------------------------------------------------------------
    std::optional<Error> parse_header() {
        std::size_t line = 0;
        bool saw_format = false;
        for (;;) {
            if (pos_ >= data_.size())
                return Error{path_, line, 0, "header has no end_header line"};
            const std::size_t nl = data_.find('\n', pos_);
            const std::size_t end = nl == std::string_view::npos ? data_.size() : nl;
            std::string_view s = data_.substr(pos_, end - pos_);
            pos_ = end + (nl == std::string_view::npos ? 0 : 1);
            ++line;
            if (s.find('\0') != std::string_view::npos)
                return Error{path_, line, 0, "binary data in the PLY header"};
            detail::Cursor c{s, 0};
            const std::string_view kw = c.word();
            if (line == 1) {
                if (kw != "ply")
                    return Error{path_, 1, 1, "not a PLY file (first line is not 'ply')"};
                continue;
            }
            if (kw.empty() || kw == "comment" || kw == "obj_info")
                continue;
            if (kw == "format") {
                const std::string_view f = c.word(), ver = c.word();
                if (f == "ascii")
                    format_ = Format::Ascii;
                else if (f == "binary_little_endian")
                    format_ = Format::BinaryLittle;
                else if (f == "binary_big_endian")
                    format_ = Format::BinaryBig;
                else
                    return Error{path_, line, 0, "unknown PLY format '" + std::string(f) + "'"};
                if (ver != "1.0")
                    return Error{path_, line, 0,
                                 "unsupported PLY version '" + std::string(ver) + "'"};
                saw_format = true;
            } else if (kw == "element") {
                Element el;
                el.name = std::string(c.word());
                detail::Cursor cc{c.word(), 0};
                long long n;
                if (el.name.empty() || cc.parse_int(n) || !cc.done() || n < 0)
                    return Error{path_, line, 0, "bad element line"};
                el.count = static_cast<std::uint64_t>(n);
                elements_.push_back(std::move(el));
            } else if (kw == "property") {
                if (elements_.empty())
                    return Error{path_, line, 0, "property before any element"};
                Property p;
                std::string_view t = c.word();
                if (t == "list") {
                    p.is_list = true;
                    const auto ct = parse_type(c.word());
                    if (!ct || !is_integer(*ct))
                        return Error{path_, line, 0, "bad list count type"};
                    p.count_type = *ct;
                    t = c.word();
                }
                const auto ty = parse_type(t);
                if (!ty)
                    return Error{path_, line, 0, "unknown property type '" + std::string(t) + "'"};
                p.type = *ty;
                p.name = std::string(c.word());
                if (p.name.empty())
                    return Error{path_, line, 0, "property has no name"};
                elements_.back().props.push_back(std::move(p));
            } else if (kw == "end_header") {
                header_lines_ = line;
                if (!saw_format)
                    return Error{path_, line, 0, "header has no format line"};
                return std::nullopt;
            } else {
                return Error{path_, line, 0, "unknown header keyword '" + std::string(kw) + "'"};
            }
        }
    }

    std::optional<Error> check_elements() {
        bool have_vertex = false, have_face = false;
        for (Element& el : elements_) {
            if (el.name == "vertex") {
                int found = 0;
                for (const Property& p : el.props)
                    if (!p.is_list && (p.name == "x" || p.name == "y" || p.name == "z"))
                        ++found;
                if (found != 3)
                    return Error{path_, 0, 0, "vertex element lacks x, y and z"};
                have_vertex = true;
            } else if (el.name == "face" || el.name == "tristrips") {
                bool indexed = false;
                for (const Property& p : el.props)
                    if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) {
                        if (!is_integer(p.type))
                            return Error{path_, 0, 0, el.name + " indices must be integers"};
                        indexed = true;
                    }
                if (!indexed)
                    return Error{path_, 0, 0, el.name + " element lacks a vertex_indices list"};
                have_face = true;
            }
            // Refuse counts that cannot fit in what is left, before reserving anything.
            std::size_t min_record = 0;
            for (const Property& p : el.props)
                min_record += format_ == Format::Ascii
                                  ? 2
                                  : (p.is_list ? type_size(p.count_type) : type_size(p.type));
            const std::size_t left = data_.size() - pos_;
            if (min_record > 0 && el.count > left / min_record)
                return Error{path_, 0, 0,
                             "element '" + el.name + "' claims " + std::to_string(el.count) +
                                 " records, more than the file can hold"};
            if (el.name == "vertex" && el.count > 0xFFFFFFFFull)
                return Error{path_, 0, 0, "too many vertices"};
        }
        if (!have_vertex)
            return Error{path_, 0, 0, "no vertex element"};
        if (!have_face)
            return Error{path_, 0, 0, "no face or tristrips element"};
        return std::nullopt;
    }

    /// The triangles of one triangle strip: (v0 v1 v2), (v2 v1 v3), (v2 v3 v4), ... so that
    /// they all wind as the first.
    void strip(const std::vector<std::uint32_t>& v) {
        for (std::size_t i = 2; i < v.size(); ++i)
            mesh_.triangles.push_back(i % 2 == 0 ? std::array{v[i - 2], v[i - 1], v[i]}
                                                 : std::array{v[i - 1], v[i - 2], v[i]});
    }

    // --- record handling shared by both encodings ----------------------------------------
    template <typename ReadScalar, typename ReadInt>
    std::optional<Error> read_records(const Element& el, ReadScalar&& read_scalar,
                                      ReadInt&& read_int) {
        const bool is_vertex = el.name == "vertex", is_face = el.name == "face",
                   is_strip = el.name == "tristrips";
        if (el.props.empty()) // nothing to read, however large the count (found by fuzzing)
            return std::nullopt;
        if (is_vertex)
            mesh_.vertices.reserve(el.count);
        // Colours and normals are kept only when all three channels are there.
        auto has = [&](std::initializer_list<const char*> names) {
            for (const char* n : names)
                if (std::none_of(el.props.begin(), el.props.end(),
                                 [&](const Property& q) { return !q.is_list && q.name == n; }))
                    return false;
            return true;
        };
        // Colours as red/green/blue, or diffuse_red/... as some exporters name them.
        const bool diffuse_named =
            is_vertex && has({"diffuse_red", "diffuse_green", "diffuse_blue"});
        const bool colors = is_vertex && (has({"red", "green", "blue"}) || diffuse_named);
        const bool normals = is_vertex && has({"nx", "ny", "nz"});
        for (std::uint64_t r = 0; r < el.count; ++r) {
            Vec3 p, col{1, 1, 1}, nrm{0, 0, 0};
            for (const Property& prop : el.props) {
                if (prop.is_list) {
                    long long n = 0;
                    if (auto e = read_int(prop.count_type, n))
                        return e;
                    if (n < 0)
                        return fail("negative list length");
                    const bool indices = (is_face || is_strip) && (prop.name == "vertex_indices" ||
                                                                   prop.name == "vertex_index");
                    if (indices) {
                        if (is_face && n < 3)
                            return fail("face needs at least 3 vertices, found " +
                                        std::to_string(n));
                        corners_.clear();
                    }
                    for (long long k = 0; k < n; ++k) {
                        if (indices) {
                            long long idx = 0;
                            if (auto e = read_int(prop.type, idx))
                                return e;
                            if (is_strip && idx == -1) { // a strip ends, the next begins
                                strip(corners_);
                                corners_.clear();
                                continue;
                            }
                            if (idx < 0 || idx > 0xFFFFFFFFll)
                                return fail("face index " + std::to_string(idx) + " out of range");
                            corners_.push_back(static_cast<std::uint32_t>(idx));
                        } else {
                            double ignored = 0;
                            if (auto e = read_scalar(prop.type, ignored))
                                return e;
                        }
                    }
                    if (indices && is_strip)
                        strip(corners_);
                    else if (indices)
                        for (std::size_t i = 1; i + 1 < corners_.size(); ++i)
                            mesh_.triangles.push_back({corners_[0], corners_[i], corners_[i + 1]});
                } else {
                    double x = 0;
                    if (auto e = read_scalar(prop.type, x))
                        return e;
                    if (is_vertex && prop.name.size() == 1 && prop.name[0] >= 'x' &&
                        prop.name[0] <= 'z') {
                        const float f = static_cast<float>(x);
                        if (!std::isfinite(f))
                            return fail("non-finite vertex coordinate");
                        p[prop.name[0] - 'x'] = f;
                    } else if (const std::string_view channel =
                                   diffuse_named && prop.name.rfind("diffuse_", 0) == 0
                                       ? std::string_view(prop.name).substr(8)
                                       : std::string_view(prop.name);
                               colors &&
                               (channel == "red" || channel == "green" || channel == "blue")) {
                        const int k = channel == "red" ? 0 : (channel == "green" ? 1 : 2);
                        // Integer channels are 8-bit (or 16-bit) sRGB; float ones linear 0..1.
                        if (prop.type == PlyType::F32 || prop.type == PlyType::F64)
                            col[k] = static_cast<float>(x);
                        else
                            col[k] = srgb_decode(static_cast<float>(
                                x / (prop.type == PlyType::U16 || prop.type == PlyType::I16
                                         ? 65535.0
                                         : 255.0)));
                    } else if (normals && prop.name.size() == 2 && prop.name[0] == 'n' &&
                               prop.name[1] >= 'x' && prop.name[1] <= 'z') {
                        nrm[prop.name[1] - 'x'] = static_cast<float>(x);
                    }
                }
            }
            if (is_vertex) {
                mesh_.vertices.push_back(p);
                if (colors)
                    vertex_colors_.push_back(col);
                if (normals)
                    vertex_normals_.push_back(nrm);
            }
        }
        return std::nullopt;
    }

    // --- ascii -----------------------------------------------------------------------------
    std::optional<Error> read_ascii(const Element& el) {
        auto scalar = [&](PlyType, double& out) -> std::optional<Error> {
            const std::string_view tok = next_token();
            if (tok.empty())
                return fail("unexpected end of data");
            detail::Cursor c{tok, 0};
            float f;
            if (auto m = c.parse_float(f))
                return fail(*m);
            if (!c.done())
                return fail("bad number '" + std::string(tok) + "'");
            out = f;
            return std::nullopt;
        };
        auto integer = [&](PlyType, long long& out) -> std::optional<Error> {
            const std::string_view tok = next_token();
            if (tok.empty())
                return fail("unexpected end of data");
            detail::Cursor c{tok, 0};
            if (auto m = c.parse_int(out))
                return fail(*m);
            if (!c.done())
                return fail("bad integer '" + std::string(tok) + "'");
            return std::nullopt;
        };
        return read_records(el, scalar, integer);
    }

    std::string_view next_token() {
        while (pos_ < data_.size() && (detail::is_space(data_[pos_]) || data_[pos_] == '\n')) {
            if (data_[pos_] == '\n')
                ++data_line_;
            ++pos_;
        }
        const std::size_t b = pos_;
        while (pos_ < data_.size() && !detail::is_space(data_[pos_]) && data_[pos_] != '\n')
            ++pos_;
        return data_.substr(b, pos_ - b);
    }

    // --- binary ----------------------------------------------------------------------------
    std::optional<Error> read_binary(const Element& el) {
        auto scalar = [&](PlyType t, double& out) -> std::optional<Error> {
            return read_value(t, out);
        };
        auto integer = [&](PlyType t, long long& out) -> std::optional<Error> {
            double d = 0;
            if (auto e = read_value(t, d))
                return e;
            if (!is_integer(t))
                return fail("list counts and indices must be integers");
            out = static_cast<long long>(d);
            return std::nullopt;
        };
        return read_records(el, scalar, integer);
    }

    std::optional<Error> read_value(PlyType t, double& out) {
        const std::size_t n = type_size(t);
        if (data_.size() - pos_ < n)
            return fail("file is truncated");
        unsigned char b[8];
        std::memcpy(b, data_.data() + pos_, n);
        pos_ += n;
        const bool swap =
            (format_ == Format::BinaryBig) != (std::endian::native == std::endian::big);
        if (swap)
            for (std::size_t i = 0; i < n / 2; ++i)
                std::swap(b[i], b[n - 1 - i]);
        switch (t) {
        case PlyType::I8: {
            std::int8_t v;
            std::memcpy(&v, b, 1);
            out = v;
            break;
        }
        case PlyType::U8:
            out = b[0];
            break;
        case PlyType::I16: {
            std::int16_t v;
            std::memcpy(&v, b, 2);
            out = v;
            break;
        }
        case PlyType::U16: {
            std::uint16_t v;
            std::memcpy(&v, b, 2);
            out = v;
            break;
        }
        case PlyType::I32: {
            std::int32_t v;
            std::memcpy(&v, b, 4);
            out = v;
            break;
        }
        case PlyType::U32: {
            std::uint32_t v;
            std::memcpy(&v, b, 4);
            out = v;
            break;
        }
        case PlyType::F32: {
            float v;
            std::memcpy(&v, b, 4);
            out = v;
            break;
        }
        case PlyType::F64: {
            double v;
            std::memcpy(&v, b, 8);
            out = v;
            break;
        }
        }
        return std::nullopt;
    }

    Error fail(std::string msg) const {
        if (format_ == Format::Ascii)
            return Error{path_, header_lines_ + data_line_ + 1, 0, std::move(msg)};
        return Error{path_, 0, 0, std::move(msg) + " (at byte " + std::to_string(pos_) + ")"};
    }

    std::string_view data_;
    const std::string& path_;
    std::size_t pos_ = 0;
    std::size_t header_lines_ = 0;
    std::size_t data_line_ = 0;
    Format format_ = Format::Ascii;
    std::vector<Element> elements_;
    std::vector<std::uint32_t> corners_;
    TriangleMesh mesh_;

public:
    std::vector<Vec3> vertex_colors_, vertex_normals_; ///< per vertex, when the file has them

private:
    static float srgb_decode(float c) {
        c = std::clamp(c, 0.0f, 1.0f);
        return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
    }
};

} // namespace

Expected<SceneDesc> parse_ply_scene(std::string_view bytes, const std::string& path) {
    PlyParser parser(bytes, path);
    auto mesh = parser.run();
    if (!mesh)
        return mesh.error();
    MeshDesc desc = detail::named_mesh(std::move(*mesh), path);
    desc.colors = detail::per_corner(desc.mesh, parser.vertex_colors_);
    desc.normals = detail::per_corner(desc.mesh, parser.vertex_normals_);
    SceneDesc scene;
    scene.meshes.push_back(std::move(desc));
    return scene;
}

Expected<TriangleMesh> parse_ply(std::string_view bytes, const std::string& path) {
    return PlyParser(bytes, path).run();
}

} // namespace tritrace
