// SPDX-License-Identifier: MIT
// OBJ, PLY and ray/hit file parsing: valid files, and a table of malformed ones with the
// expected message and line.
#include <tritrace/core/file.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/io/ray_file.h>
#include <tritrace/io/scene_io.h>

#include <gtest/gtest.h>

#include <bit>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace tritrace {
namespace {

using Tri = std::array<std::uint32_t, 3>;

TEST(Obj, ReadsAllCornerFormsAndNegativeIndices) {
    const auto m = parse_obj("# comment\n"
                             "v 0 0 0\nv 1 0 0\nv 0 1 0\r\nv 1 1 0 1.0\n"
                             "vt 0 0\nvn 0 0 1\no thing\ng group\ns 1\nusemtl red\nmtllib x.mtl\n"
                             "f 1 2 3\n"
                             "f 1/1 2/1 3/1\n"
                             "f 1//1 2//1 3//1\n"
                             "f 1/1/1 2/1/1 3/1/1 # trailing comment\n"
                             "f -4 -3 -2\n"
                             "f\t2 4 3\n");
    ASSERT_TRUE(m) << m.error().to_string();
    ASSERT_EQ(m->vertex_count(), 4u);
    ASSERT_EQ(m->triangle_count(), 6u);
    for (int i = 0; i < 5; ++i)
        EXPECT_EQ(m->triangles[i], (Tri{0, 1, 2})) << i;
    EXPECT_EQ(m->triangles[5], (Tri{1, 3, 2}));
}

TEST(TextFormats, AUtf8ByteOrderMarkIsNotPartOfTheFirstLine) {
    // Some Windows tools start text files with EF BB BF. Before, an OBJ lost its first vertex
    // (the line read as an unknown statement, shifting every index after it), an MTL its first
    // material, and an ASCII STL was taken for a binary one.
    const std::string bom = "\xEF\xBB\xBF";
    const auto obj = parse_obj(bom + "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n");
    ASSERT_TRUE(obj) << obj.error().to_string();
    EXPECT_EQ(obj->vertex_count(), 3u);
    EXPECT_EQ(obj->vertices[0], (Vec3{0, 0, 0}));
    const auto ply = parse_ply(bom + "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                     "property float y\nproperty float z\nelement face 1\n"
                                     "property list uchar int vertex_indices\nend_header\n"
                                     "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    ASSERT_TRUE(ply) << ply.error().to_string();
    EXPECT_EQ(ply->triangle_count(), 1u);
    const auto stl = parse_stl(bom + "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                                     "vertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n",
                               "bom.stl");
    ASSERT_TRUE(stl) << stl.error().to_string();
    EXPECT_EQ(stl->meshes.at(0).mesh.triangle_count(), 1u);
    SceneDesc scene;
    const auto mtl = parse_mtl(bom + "newmtl red\r\nKd 1 0 0\r\n", "bom.mtl", scene);
    ASSERT_TRUE(mtl) << mtl.error().to_string();
    ASSERT_EQ(scene.materials.size(), 1u);
    EXPECT_EQ(scene.materials[0].name, "red");
    EXPECT_EQ(scene.materials[0].base_color, (Vec3{1, 0, 0}));
}

TEST(Obj, FanTriangulatesPolygonsInOrder) {
    const auto m =
        parse_obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 1 0\nf 1 2 3 4 5\nf 1 2 3\n");
    ASSERT_TRUE(m);
    ASSERT_EQ(m->triangle_count(), 4u);
    EXPECT_EQ(m->triangles[0], (Tri{0, 1, 2}));
    EXPECT_EQ(m->triangles[1], (Tri{0, 2, 3}));
    EXPECT_EQ(m->triangles[2], (Tri{0, 3, 4}));
    EXPECT_EQ(m->triangles[3], (Tri{0, 1, 2}));
}

TEST(Obj, NegativeIndicesCountFromVerticesSoFar) {
    const auto m = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nf -4 -3 -1\n");
    ASSERT_TRUE(m);
    EXPECT_EQ(m->triangles[0], (Tri{0, 1, 2}));
    EXPECT_EQ(m->triangles[1], (Tri{0, 1, 3}));
}

TEST(Obj, BackslashJoinsLinesButNotInComments) {
    // The specification's line continuation, with CRLF and spaces after the backslash; a
    // comment ending in a backslash (a Windows path) does not swallow the vertex after it.
    const auto m = parse_obj("v 0 0 0\nv 1 \\\r\n 0 0\n# C:\\models\\\nv 0 1 0\n"
                             "f 1 \\  \n 2 \\\n 3\nv 1 1 0\nf 2 4 3 \\");
    ASSERT_TRUE(m) << m.error().to_string();
    ASSERT_EQ(m->vertex_count(), 4u);
    EXPECT_EQ(m->vertices[1], (Vec3{1, 0, 0}));
    EXPECT_EQ(m->vertices[2], (Vec3{0, 1, 0}));
    ASSERT_EQ(m->triangle_count(), 2u);
    EXPECT_EQ(m->triangles[0], (Tri{0, 1, 2}));
    EXPECT_EQ(m->triangles[1], (Tri{1, 3, 2})); // the file ends in a backslash
    // An error in a joined line names the line it started on.
    const auto bad = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 \\\n 9\n", "j.obj");
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().line, 4u);
}

TEST(Obj, KeepsDegenerateTrianglesWithTheirIds) {
    const auto m = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 1\nf 1 2 3\n");
    ASSERT_TRUE(m);
    EXPECT_EQ(m->triangle_count(), 2u);
    EXPECT_EQ(m->degenerate_count(), 1u);
}

struct BadCase {
    const char* name;
    std::string text;
    std::size_t line;
    const char* message; ///< a substring of the error message
};

class ObjErrors : public ::testing::TestWithParam<BadCase> {};

TEST_P(ObjErrors, ReportsFirstErrorWithLine) {
    const BadCase& c = GetParam();
    const auto m = parse_obj(c.text, "bad.obj");
    ASSERT_FALSE(m) << c.name;
    EXPECT_EQ(m.error().path, "bad.obj");
    EXPECT_EQ(m.error().line, c.line) << m.error().to_string();
    EXPECT_NE(m.error().message.find(c.message), std::string::npos) << m.error().to_string();
}

const std::string kTri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
INSTANTIATE_TEST_SUITE_P(
    Table, ObjErrors,
    ::testing::Values(
        BadCase{"empty", "", 0, "empty"}, BadCase{"no_faces", kTri, 0, "no faces"},
        BadCase{"comments_only", "# nothing\n\n", 0, "no faces"},
        BadCase{"bad_number", "v 0 0 0\nv 1 x 0\n", 2, "expected a number"},
        BadCase{"number_suffix", "v 0 0 0\nv 1 2.0abc 0\n", 2, "after number"},
        BadCase{"missing_coordinate", "v 0 0\n", 1, "3 coordinates"},
        BadCase{"nan_coordinate", "v nan 0 0\n", 1, "non-finite"},
        BadCase{"inf_coordinate", "v 0 inf 0\n", 1, "non-finite"},
        BadCase{"huge_coordinate", "v 0 1e400 0\n", 1, "out of range"},
        BadCase{"index_zero", kTri + "f 0 1 2\n", 4, "index 0"},
        BadCase{"index_too_large", kTri + "f 1 2 9\n", 4, "out of range"},
        BadCase{"negative_too_far", kTri + "f -1 -2 -4\n", 4, "out of range"},
        BadCase{"forward_reference", "v 0 0 0\nf 1 2 3\nv 1 0 0\nv 0 1 0\n", 2, "out of range"},
        BadCase{"two_corners", kTri + "f 1 2\n", 4, "at least 3"},
        BadCase{"no_corners", kTri + "f\n", 4, "at least 3"},
        BadCase{"bad_corner", kTri + "f 1 2 x\n", 4, "bad face corner"},
        BadCase{"bad_corner_suffix", kTri + "f 1 2 3x\n", 4, "unexpected character"},
        BadCase{"huge_index", kTri + "f 1 2 99999999999999999999999\n", 4, "out of range"},
        BadCase{"binary", std::string("v 0 0 0\n\x01\x02\0\xff", 12), 2, "binary"}),
    [](const auto& p) { return std::string(p.param.name); });

// --- PLY ---------------------------------------------------------------------------------

std::string ply_header(const std::string& format, int vertices, int faces,
                       const std::string& index_type = "int") {
    return "ply\nformat " + format + " 1.0\ncomment test\nelement vertex " +
           std::to_string(vertices) +
           "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
           "element face " +
           std::to_string(faces) + "\nproperty list uchar " + index_type +
           " vertex_indices\nend_header\n";
}

template <typename T>
void put(std::string& s, T v, bool big) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (big != (std::endian::native == std::endian::big))
        std::reverse(b, b + sizeof(T));
    s.append(b, sizeof(T));
}

std::string binary_quad(bool big, const std::string& index_type = "int") {
    std::string s =
        ply_header(big ? "binary_big_endian" : "binary_little_endian", 4, 1, index_type);
    const float v[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    for (const auto& p : v) {
        for (float x : p)
            put(s, x, big);
        put<std::uint8_t>(s, 200, big);
    }
    put<std::uint8_t>(s, 4, big);
    for (int i = 0; i < 4; ++i) {
        if (index_type == "int")
            put<std::int32_t>(s, i, big);
        else
            put<std::uint16_t>(s, static_cast<std::uint16_t>(i), big);
    }
    return s;
}

TEST(Ply, ReadsAsciiWithPolygon) {
    const auto m =
        parse_ply(ply_header("ascii", 4, 1) + "0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 3\n");
    ASSERT_TRUE(m) << m.error().to_string();
    ASSERT_EQ(m->triangle_count(), 2u);
    EXPECT_EQ(m->triangles[1], (Tri{0, 2, 3}));
    EXPECT_EQ(m->vertices[2], (Vec3{1, 1, 0}));
}

TEST(Ply, ReadsBinaryBothEndiansAndIndexTypes) {
    for (bool big : {false, true})
        for (const char* type : {"int", "ushort"}) {
            const auto m = parse_ply(binary_quad(big, type));
            ASSERT_TRUE(m) << m.error().to_string();
            ASSERT_EQ(m->triangle_count(), 2u);
            EXPECT_EQ(m->triangles[0], (Tri{0, 1, 2}));
            EXPECT_EQ(m->vertices[2], (Vec3{1, 1, 0}));
        }
}

TEST(Ply, ReadsTriangleStripsWithRestartsInBothEncodings) {
    // Some scanner and SGI-era files hold "tristrips" instead of faces: -1 ends a strip, and
    // every other triangle is turned so that all wind as the first.
    const std::string header = "ply\nformat FORMAT 1.0\nelement vertex 5\nproperty float x\n"
                               "property float y\nproperty float z\nelement tristrips 1\n"
                               "property list int int vertex_indices\nend_header\n";
    auto with = [&](const std::string& format) {
        std::string h = header;
        h.replace(h.find("FORMAT"), 6, format);
        return h;
    };
    const std::vector<Tri> want = {{0, 1, 2}, {2, 1, 3}, {1, 3, 4}, {4, 3, 0}};
    const std::string points = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n2 2 0\n";
    const auto ascii = parse_ply(with("ascii") + points + "9 0 1 2 3 -1 1 3 4 0\n");
    ASSERT_TRUE(ascii) << ascii.error().to_string();
    EXPECT_EQ(ascii->triangles, want);
    std::string bin = with("binary_little_endian");
    for (float x : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 1.f, 1.f, 0.f, 2.f, 2.f, 0.f})
        put(bin, x, false);
    put<std::int32_t>(bin, 9, false);
    for (int i : {0, 1, 2, 3, -1, 1, 3, 4, 0})
        put<std::int32_t>(bin, i, false);
    const auto binary = parse_ply(bin);
    ASSERT_TRUE(binary) << binary.error().to_string();
    EXPECT_EQ(binary->triangles, want);
    // Other negative indices stay errors.
    EXPECT_FALSE(parse_ply(with("ascii") + points + "4 0 1 2 -2\n"));
}

class PlyErrors : public ::testing::TestWithParam<BadCase> {};

TEST_P(PlyErrors, ReportsError) {
    const BadCase& c = GetParam();
    const auto m = parse_ply(c.text, "bad.ply");
    ASSERT_FALSE(m) << c.name;
    EXPECT_EQ(m.error().line, c.line) << m.error().to_string();
    EXPECT_NE(m.error().message.find(c.message), std::string::npos) << m.error().to_string();
}

INSTANTIATE_TEST_SUITE_P(
    Table, PlyErrors,
    ::testing::Values(
        BadCase{"empty", "", 0, "empty"}, BadCase{"not_ply", "plx\n", 1, "not a PLY"},
        BadCase{"no_end_header", "ply\nformat ascii 1.0\n", 2, "end_header"},
        BadCase{"bad_format", "ply\nformat weird 1.0\nend_header\n", 2, "unknown PLY format"},
        BadCase{"bad_type",
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty quux x\nend_header\n", 4,
                "unknown property type"},
        BadCase{"no_xyz",
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n", 0,
                "lacks x, y and z"},
        BadCase{
            "count_too_big",
            binary_quad(false).replace(binary_quad(false).find("vertex 4"), 8, "vertex 999999999"),
            0, "more than the file can hold"},
        BadCase{"truncated", binary_quad(false).substr(0, binary_quad(false).size() - 3), 0,
                "truncated"},
        BadCase{"ascii_bad_number",
                ply_header("ascii", 4, 1) + "0 0 0 1\n1 q 0 2\n1 1 0 3\n0 1 0 4\n3 0 1 2\n", 13,
                "expected a number"},
        BadCase{"ascii_short_face",
                ply_header("ascii", 4, 1) + "0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n2 0 1\n", 16,
                "at least 3"},
        BadCase{"ascii_index_range",
                ply_header("ascii", 4, 1) + "0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n3 0 1 7\n", 0,
                "out of range"},
        BadCase{"ascii_negative_index",
                ply_header("ascii", 4, 1) + "0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n3 0 1 -1\n", 16,
                "out of range"},
        BadCase{"ascii_truncated",
                ply_header("ascii", 4, 1) + "0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n3 0 1  ", 16,
                "end of data"},
        BadCase{"ascii_count_beyond_size", ply_header("ascii", 4, 1) + "0 0 0 1\n", 0,
                "more than the file can hold"}),
    [](const auto& p) { return std::string(p.param.name); });

TEST(Obj, VeryLongLinesAndHugePolygonsParseInLinearTime) {
    // A 20 MB comment line, a vertex line padded with 10 MB of blanks, and one face with 200,000
    // corners (fan-triangulated): all must be handled in one pass.
    std::string text = "#";
    text.append(std::size_t(20) << 20, 'x').append("\n");
    for (int i = 0; i < 200000; ++i)
        text.append("v ")
            .append(std::to_string(i))
            .append(" ")
            .append(std::to_string(i % 7))
            .append(" 0\n");
    text.append("v 1 2").append(std::size_t(10) << 20, ' ').append(" 3\nf");
    for (int i = 1; i <= 200000; ++i)
        text.append(" ").append(std::to_string(i));
    text.append("\n");
    const auto t0 = std::chrono::steady_clock::now();
    const auto m = parse_obj(text);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(m) << m.error().to_string();
    EXPECT_EQ(m->triangle_count(), 199998u);
    EXPECT_EQ(m->vertices.back(), (Vec3{1, 2, 3}));
    EXPECT_LT(s, 5.0) << "parsing must stay linear (generous bound for sanitizer builds)";
}

// Inputs found by fuzzing (tests/fuzz): each once hung or crashed a parser.
TEST(Fuzzed, RegressionInputsFailFastWithAnError) {
    for (const char* name : {"ply_element_without_properties.ply"}) {
        const auto m = load_mesh(std::string(TT_SOURCE_DIR) + "/tests/data/fuzz/" + name);
        EXPECT_FALSE(m) << name;
    }
}

// --- load_mesh -------------------------------------------------------------------------

TEST(LoadMesh, NamesMissingFilesAndUnknownExtensions) {
    const auto missing = load_mesh("/nonexistent/scene.obj");
    ASSERT_FALSE(missing);
    EXPECT_EQ(missing.error().path, "/nonexistent/scene.obj");
    EXPECT_NE(missing.error().message.find("cannot open"), std::string::npos);
    const auto unknown = load_mesh("scene.xyz");
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.error().message.find("unknown scene format"), std::string::npos);
}

TEST(LoadMesh, ReadsCommittedExample) {
    const auto m = load_mesh(std::string(TT_SOURCE_DIR) + "/examples/bunny.obj");
    ASSERT_TRUE(m) << m.error().to_string();
    EXPECT_EQ(m->triangle_count(), 3674u);
    EXPECT_EQ(m->vertex_count(), 1839u);
}

// --- .rays and .hits ---------------------------------------------------------------------

TEST(RayFile, RoundTripsAndRejectsBadFiles) {
    const std::string dir = TT_BINARY_DIR "/ray_file_test";
    std::filesystem::create_directories(dir);
    std::vector<Ray> rays(3);
    rays[1].org = {1, 2, 3};
    rays[1].dir = {0, 0, -1};
    rays[1].t_min = 0.5f;
    rays[1].t_max = 7;
    ASSERT_TRUE(write_rays(dir + "/a.rays", rays));
    const auto back = read_rays(dir + "/a.rays");
    ASSERT_TRUE(back);
    ASSERT_EQ(back->size(), 3u);
    EXPECT_EQ((*back)[1].org, rays[1].org);
    EXPECT_EQ((*back)[1].t_max, 7.0f);

    std::string bytes = "TTRAYS01";
    EXPECT_NE(parse_rays(bytes).error().message.find("too short"), std::string::npos);
    bytes += std::string("\x02\0\0\0\0\0\0\0", 8) + std::string(32, '\0');
    EXPECT_NE(parse_rays(bytes).error().message.find("header says 2 records"), std::string::npos);
    std::string huge = "TTRAYS01" + std::string("\xff\xff\xff\xff\xff\xff\xff\x7f", 8);
    EXPECT_FALSE(parse_rays(huge));
    EXPECT_NE(parse_rays("TTHITS01" + std::string(8, '\0')).error().message.find("magic"),
              std::string::npos);
    EXPECT_TRUE(parse_rays("TTRAYS01" + std::string(8, '\0'))) << "an empty batch is fine";

    std::vector<Hit> hits(2);
    hits[0] = {1.5f, 0.25f, 0.5f, 7};
    ASSERT_TRUE(write_hits(dir + "/a.hits", hits));
    const auto hb = read_hits(dir + "/a.hits");
    ASSERT_TRUE(hb);
    EXPECT_EQ((*hb)[0].prim, 7u);
    EXPECT_EQ((*hb)[1].prim, kInvalidPrim);
    EXPECT_TRUE(std::isinf((*hb)[1].t));
}

TEST(AtomicWrite, FailureLeavesExistingFileIntact) {
    const std::string dir = TT_BINARY_DIR "/atomic_test";
    std::filesystem::create_directories(dir);
    const std::string path = dir + "/keep.bin";
    const std::uint8_t old_bytes[] = {1, 2, 3};
    ASSERT_TRUE(write_file_atomically(path, old_bytes));
    // Writing into a directory that does not exist fails without touching anything.
    EXPECT_FALSE(write_file_atomically(dir + "/missing/x.bin", old_bytes));
    // A directory in the way of the rename makes the write fail; no temporary is left behind.
    std::filesystem::create_directories(dir + "/blocker");
    std::filesystem::create_directories(dir + "/blocker/inner");
    EXPECT_FALSE(write_file_atomically(dir + "/blocker", old_bytes));
    for (const auto& e : std::filesystem::directory_iterator(dir))
        EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
    const auto back = read_file(path);
    ASSERT_TRUE(back);
    EXPECT_EQ(back->size(), 3u);
}

} // namespace
} // namespace tritrace
