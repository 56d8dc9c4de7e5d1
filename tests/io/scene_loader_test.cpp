// SPDX-License-Identifier: MIT
// The scene-file loaders on the small files in tests/data/scenes (made by make.py there), and
// their error messages on broken ones.
#include <tritrace/core/file.h>
#include <tritrace/io/scene_io.h>
#include <tritrace/render/render_scene.h>
#include <tritrace/render/texture.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

namespace tritrace {
namespace {

const std::string kData = std::string(TT_SOURCE_DIR) + "/tests/data/scenes/";
const std::string kOut = std::string(TT_BINARY_DIR) + "/scene_loader_test";

const MaterialDesc& material_named(const SceneDesc& d, const std::string& name) {
    for (const auto& m : d.materials)
        if (m.name == name)
            return m;
    ADD_FAILURE() << "no material " << name;
    return d.materials.front();
}

std::string write(const std::string& name, const std::string& text) {
    std::filesystem::create_directories(kOut);
    const std::string path = kOut + "/" + name;
    EXPECT_TRUE(write_file_atomically(path, std::vector<std::uint8_t>(text.begin(), text.end())));
    return path;
}

TEST(ObjScene, MaterialsAndAttributesPerCorner) {
    auto d = load_scene_desc(kData + "quads.obj");
    ASSERT_TRUE(d) << d.error().to_string();
    ASSERT_EQ(d->meshes.size(), 1u);
    const MeshDesc& m = d->meshes[0];
    ASSERT_EQ(m.mesh.triangle_count(), 11u);
    ASSERT_EQ(m.materials.size(), 11u);
    EXPECT_EQ(d->materials[m.materials[0]].name, "default"); // before any usemtl
    EXPECT_EQ(d->materials[m.materials[1]].name, "matte");
    EXPECT_EQ(d->materials[m.materials[2]].name, "matte");
    EXPECT_EQ(d->materials[m.materials[10]].name, "undefined_here");
    ASSERT_EQ(m.normals.size(), 33u);
    EXPECT_TRUE(std::isnan(m.normals[0].x)); // no vn on the first face
    EXPECT_EQ(m.normals[3], (Vec3{0, 0, 1}));
    ASSERT_EQ(m.uvs.size(), 33u);
    EXPECT_EQ(m.uvs[5], (Vec2{1, 1})); // 2nd triangle of the quad: corners 1, 3, 4
    EXPECT_EQ(m.uvs[8], (Vec2{0, 1}));
    const MaterialDesc& matte = material_named(*d, "matte");
    EXPECT_EQ(matte.base_color, (Vec3{0.5f, 0.25f, 0.125f}));
    EXPECT_FALSE(matte.specular);
    const MaterialDesc& shiny = material_named(*d, "shiny");
    ASSERT_TRUE(shiny.specular);
    EXPECT_EQ(*shiny.specular, (Vec3{0.5f, 0.5f, 0.5f}));
    EXPECT_NEAR(shiny.roughness, std::sqrt(std::sqrt(2.0f / 102)), 1e-6f);
    const MaterialDesc& glass = material_named(*d, "glass");
    EXPECT_EQ(glass.transmission, 1);
    EXPECT_FLOAT_EQ(glass.ior, 1.33f);
    EXPECT_EQ(glass.base_color, (Vec3{0.9f, 1, 0.9f})); // Tf tints glass, not Kd
    EXPECT_EQ(material_named(*d, "lamp").emission, (Vec3{4, 3, 2}));
    const MaterialDesc& mirror = material_named(*d, "mirror");
    EXPECT_EQ(mirror.metallic, 1);
    EXPECT_EQ(mirror.base_color, (Vec3{0.9f, 0.8f, 0.7f}));
    const MaterialDesc& tex = material_named(*d, "textured");
    ASSERT_GE(tex.base_color_texture, 0);
    EXPECT_TRUE(d->textures[std::size_t(tex.base_color_texture)].path.ends_with("checker.png"));
    EXPECT_FLOAT_EQ(material_named(*d, "cutout").opacity, 0.25f);
    ASSERT_FALSE(d->warnings.empty());
    EXPECT_NE(d->warnings[0].find("undefined_here"), std::string::npos);
    // Building for rendering: the missing texture is a warning, not an error.
    auto rs = RenderScene::build(*d);
    ASSERT_TRUE(rs);
    bool warned = false;
    for (const auto& w : rs->warnings())
        warned |= w.find("no_such_file.png") != std::string::npos;
    EXPECT_TRUE(warned);
}

TEST(ObjScene, ForeignMaterialsAndLightsOutsideTheirRangesAreClampedWithAWarning) {
    // An MTL from elsewhere may hold negative colours and out-of-range factors; JSON scenes
    // refuse such values (JsonScene.ErrorsNameTheFieldOrLine), files from other tools are
    // brought into range for rendering, with a warning naming the material.
    write("odd.mtl", "newmtl odd\nKd 0.5 -0.2 0.5\nKe -1 0 0\nNi 0.5\n");
    auto d = load_scene_desc(write("odd.obj", "mtllib odd.mtl\nusemtl odd\n"
                                              "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
    ASSERT_TRUE(d) << d.error().to_string();
    LightDesc negative;
    negative.intensity = -3;
    d->lights.push_back(negative);
    auto rs = RenderScene::build(*d);
    ASSERT_TRUE(rs);
    const MaterialDesc& m = rs->material(0);
    EXPECT_EQ(m.base_color, (Vec3{0.5f, 0, 0.5f}));
    EXPECT_EQ(m.emission, (Vec3{0, 0, 0}));
    EXPECT_GE(m.ior, 1.0f);
    std::string all;
    for (const auto& w : rs->warnings())
        all += w + "\n";
    EXPECT_NE(all.find("material 'odd': base colour, emission"), std::string::npos) << all;
    EXPECT_NE(all.find("light 0: negative"), std::string::npos) << all;
}

TEST(ObjScene, MtllibTakesSeveralNamesOrOneWithSpaces) {
    write("lib_red.mtl", "newmtl red\nKd 1 0 0\n");
    write("lib_green.mtl", "newmtl green\nKd 0 1 0\n");
    write("my blue mats.mtl", "newmtl blue\nKd 0 0 1\n");
    const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    auto d =
        load_scene_desc(write("libs.obj", "mtllib lib_red.mtl lib_green.mtl # two files\n" + tri +
                                              "usemtl red\nf 1 2 3\nusemtl green\n"
                                              "f 1 2 3\nmtllib my blue mats.mtl\n"
                                              "usemtl blue\nf 1 2 3\n"));
    ASSERT_TRUE(d) << d.error().to_string();
    EXPECT_TRUE(d->warnings.empty()) << d->warnings[0];
    EXPECT_EQ(material_named(*d, "red").base_color, (Vec3{1, 0, 0}));
    EXPECT_EQ(material_named(*d, "green").base_color, (Vec3{0, 1, 0}));
    EXPECT_EQ(material_named(*d, "blue").base_color, (Vec3{0, 0, 1}));
}

TEST(ObjScene, MalformedMtlAndAttributeIndicesNameFileAndLine) {
    write("bad.mtl", "newmtl a\nKd 0.5 x 0.5\n");
    auto d = load_scene_desc(
        write("bad_mtl.obj", "mtllib bad.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
    ASSERT_FALSE(d);
    EXPECT_NE(d.error().to_string().find("bad.mtl:2:"), std::string::npos) << d.error().to_string();
    d = load_scene_desc(write("bad_vt.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n"));
    ASSERT_FALSE(d);
    EXPECT_NE(d.error().to_string().find("bad_vt.obj:5: texture coordinate index 2 out of range"),
              std::string::npos)
        << d.error().to_string();
    d = load_scene_desc(write("bad_vn.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0\nf 1 2 3\n"));
    ASSERT_FALSE(d);
    EXPECT_NE(d.error().to_string().find("bad_vn.obj:4: normal needs 3"), std::string::npos);
    // A missing MTL file is only a warning.
    d = load_scene_desc(
        write("no_mtl.obj", "mtllib nowhere.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
    ASSERT_TRUE(d);
    ASSERT_FALSE(d->warnings.empty());
}

TEST(ObjScene, TextureStatementsWithOptionsAndSpacesInNames) {
    SceneDesc d;
    auto ids = parse_mtl("newmtl a\nmap_Kd -s 2 2 1 -o 0.5 -bm 1 my texture file.png\n"
                         "newmtl b\nmap_Kd -clamp on -s 3 tex\\sub\\b.jpg \n"
                         "newmtl c\nnorm -bm 0.5 n.png\n",
                         "/x/m.mtl", d);
    ASSERT_TRUE(ids) << ids.error().to_string();
    ASSERT_EQ(d.textures.size(), 3u);
    EXPECT_EQ(d.textures[0].path, "/x/my texture file.png");
    EXPECT_EQ(d.textures[1].path, "/x/tex/sub/b.jpg"); // Windows separators
    EXPECT_EQ(d.textures[2].path, "/x/n.png");
    EXPECT_FALSE(d.textures[2].srgb); // normal maps are data
}

TEST(PlyScene, DiffuseNamedColours) {
    auto d = parse_ply_scene("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                             "property float y\nproperty float z\nproperty uchar diffuse_red\n"
                             "property uchar diffuse_green\nproperty uchar diffuse_blue\n"
                             "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                             "0 0 0 255 255 255\n1 0 0 0 0 0\n0 1 0 255 0 0\n3 0 1 2\n",
                             "d.ply");
    ASSERT_TRUE(d) << d.error().to_string();
    ASSERT_EQ(d->meshes[0].colors.size(), 3u);
    EXPECT_EQ(d->meshes[0].colors[0], (Vec3{1, 1, 1}));
    EXPECT_EQ(d->meshes[0].colors[2], (Vec3{1, 0, 0}));
}

TEST(Stl, AsciiAndBinaryWeldCorners) {
    for (const char* f : {"two.stl", "two_binary.stl"}) {
        auto d = load_scene_desc(kData + f);
        ASSERT_TRUE(d) << d.error().to_string();
        EXPECT_EQ(d->meshes[0].mesh.triangle_count(), 2u) << f;
        EXPECT_EQ(d->meshes[0].mesh.vertex_count(), 4u) << f; // the shared edge is shared
    }
    auto bad = parse_stl(std::string(84, '\0') + "x", "short.stl");
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message.find("header says 0 triangles"), std::string::npos);
    bad = parse_stl("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n", "a.stl");
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().line, 4u);
    bad = parse_stl("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nendloop\nendfacet\n",
                    "b.stl");
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message.find("facet needs 3 vertices, found 1"), std::string::npos);
    // Also usable as a plain mesh (trace, info).
    auto mesh = load_mesh(kData + "two_binary.stl");
    ASSERT_TRUE(mesh);
    EXPECT_EQ(mesh->triangle_count(), 2u);
}

TEST(PlyScene, VertexColoursAndNormals) {
    auto d = load_scene_desc(kData + "colored.ply");
    ASSERT_TRUE(d) << d.error().to_string();
    const MeshDesc& m = d->meshes[0];
    ASSERT_EQ(m.colors.size(), 3u);
    EXPECT_EQ(m.colors[0], (Vec3{1, 0, 0}));
    EXPECT_EQ(m.colors[2], (Vec3{0, 0, 1}));
    ASSERT_EQ(m.normals.size(), 3u);
    EXPECT_EQ(m.normals[1], (Vec3{0, 0, 1}));
}

TEST(Gltf, NodesMaterialsCameraAndLights) {
    for (const char* f : {"triangle.gltf", "triangle.glb"}) {
        SCOPED_TRACE(f);
        auto d = load_scene_desc(kData + f);
        ASSERT_TRUE(d) << d.error().to_string();
        EXPECT_EQ(d->meshes.size(), 1u);    // one primitive...
        EXPECT_EQ(d->instances.size(), 2u); // ...used by two nodes
        const MeshDesc flat = flatten(*d);
        ASSERT_EQ(flat.mesh.triangle_count(), 2u);
        EXPECT_EQ(flat.mesh.corners(0)[1], (Vec3{11, 0, 0})); // translated by 10
        EXPECT_EQ(flat.mesh.corners(1)[2], (Vec3{0, 2, 0}));  // under a parent scaled by 2
        const MaterialDesc& m = d->materials[flat.materials[0]];
        EXPECT_EQ(m.name, "orange");
        EXPECT_EQ(m.base_color, (Vec3{1, 0.5f, 0}));
        EXPECT_FLOAT_EQ(m.metallic, 0.25f);
        EXPECT_FLOAT_EQ(m.roughness, 0.75f);
        EXPECT_EQ(m.emission, (Vec3{3, 3, 3}));
        ASSERT_EQ(flat.uvs.size(), 6u);
        EXPECT_EQ(flat.uvs[0], (Vec2{0, 1})); // glTF's v runs down; ours up
        ASSERT_TRUE(d->camera && d->camera->eye);
        EXPECT_EQ(*d->camera->eye, (Vec3{0, 0, 5}));
        EXPECT_NEAR(*d->camera->fov_y_degrees, 0.5f * 180 / 3.14159265f, 1e-3f);
        ASSERT_EQ(d->lights.size(), 1u);
        EXPECT_EQ(d->lights[0].position, (Vec3{0, 3, 0}));
        EXPECT_FLOAT_EQ(d->lights[0].intensity, 1.0f); // 683 cd at 683 lm/W
    }
    auto bad =
        load_scene_desc(write("broken.gltf", "{\"asset\": {\"version\": \"2.0\"}, \"meshes\": ["));
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message.find("not a valid glTF"), std::string::npos);
    bad = load_scene_desc(write("empty.gltf", "{\"asset\": {\"version\": \"2.0\"}}"));
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message.find("no triangle meshes"), std::string::npos);
}

TEST(Gltf, AnUnreadRequiredExtensionIsAnErrorAReadOneIsNot) {
    // A file that requires, say, Draco compression cannot be read around: its positions are in
    // the compressed buffer. Extensions the reader knows may be required.
    auto text = read_file(kData + "triangle.gltf");
    ASSERT_TRUE(text);
    const std::string json(text->data(), text->size());
    const std::size_t open = json.find('{');
    ASSERT_NE(open, std::string::npos);
    auto requiring = [&](const std::string& ext) {
        std::string t = json;
        t.insert(open + 1, "\"extensionsRequired\": [\"" + ext + "\"], ");
        return load_scene_desc(write("required_" + ext + ".gltf", t));
    };
    auto draco = requiring("KHR_draco_mesh_compression");
    ASSERT_FALSE(draco);
    EXPECT_NE(
        draco.error().message.find("requires the glTF extension 'KHR_draco_mesh_compression'"),
        std::string::npos)
        << draco.error().message;
    auto quantized = requiring("KHR_mesh_quantization");
    EXPECT_TRUE(quantized) << quantized.error().to_string();
}

TEST(Gltf, EmbeddedTexturesAreDecodedWithTheirSampler) {
    auto d = load_scene_desc(kData + "textured.gltf");
    ASSERT_TRUE(d) << d.error().to_string();
    const MaterialDesc& m = d->materials[d->meshes[0].materials[0]];
    ASSERT_GE(m.base_color_texture, 0);
    const TextureDesc& td = d->textures[std::size_t(m.base_color_texture)];
    EXPECT_FALSE(td.encoded.empty());
    EXPECT_EQ(td.wrap, TextureDesc::Wrap::Clamp);
    EXPECT_TRUE(td.srgb);
    auto rs = RenderScene::build(*d);
    ASSERT_TRUE(rs);
    EXPECT_TRUE(rs->warnings().empty());
    // The first corner has glTF uv (0, 0): the top-left texel (red), times the factor (1, .5, 0).
    SurfacePoint sp;
    sp.material = d->meshes[0].materials[0];
    sp.uv = {0.0f, 1.0f}; // v flipped on load
    const Vec3 c = rs->base_color(sp);
    EXPECT_NEAR(c.x, 1.0f, 1e-5f);
    EXPECT_NEAR(c.y, 0.0f, 1e-5f);
}

TEST(Gltf, StripsQuantizedPositionsAndSparseAccessors) {
    auto d = load_scene_desc(kData + "strip_sparse.gltf");
    ASSERT_TRUE(d) << d.error().to_string();
    const TriangleMesh& m = d->meshes[0].mesh;
    ASSERT_EQ(m.triangle_count(), 2u);
    EXPECT_EQ(m.vertices[3], (Vec3{2, 2, 0})); // the sparse substitution
    EXPECT_EQ(m.vertices[1], (Vec3{1, 0, 0})); // unnormalized unsigned shorts
    EXPECT_EQ(m.triangles[0], (std::array<std::uint32_t, 3>{0, 1, 2}));
    EXPECT_EQ(m.triangles[1], (std::array<std::uint32_t, 3>{2, 1, 3})); // strip winding kept
}

TEST(JsonScene, ObjectsTransformsMaterialsAndSettings) {
    std::string settings;
    auto d = load_scene_desc(kData + "scene.json", {}, &settings);
    ASSERT_TRUE(d) << d.error().to_string();
    EXPECT_NE(settings.find("\"spp\":4"), std::string::npos);
    ASSERT_TRUE(d->camera && d->camera->fov_y_degrees);
    EXPECT_FLOAT_EQ(*d->camera->fov_y_degrees, 35);
    ASSERT_TRUE(d->environment);
    EXPECT_FLOAT_EQ(d->environment->strength, 2);
    ASSERT_EQ(d->lights.size(), 2u); // the file's spot and the glTF's point light
    const MeshDesc flat = flatten(*d);
    EXPECT_EQ(flat.mesh.triangle_count(), 2u + 11u + 2u);
    // two.stl, scaled by 2 then moved by +1 in z: corner (1, 0, 0) lands at (2, 0, 1).
    EXPECT_EQ(flat.mesh.corners(0)[1], (Vec3{2, 0, 1}));
    EXPECT_EQ(d->materials[flat.materials[0]].name, "red");
    // quads.obj rotated 90 degrees about +y: (1, 0, 0) goes to (0, 0, -1).
    const Vec3 r = flat.mesh.corners(2)[1];
    EXPECT_NEAR(r.x, 0, 1e-6f);
    EXPECT_NEAR(r.z, -1, 1e-6f);
    // The inline material override on the glTF object.
    const MaterialDesc& g = d->materials[flat.materials[13]];
    EXPECT_EQ(g.base_color, (Vec3{0, 0, 1}));
    EXPECT_EQ(g.emission, (Vec3{2, 2, 2}));
}

TEST(JsonScene, ErrorsNameTheFieldOrLine) {
    struct Case {
        std::string text, expect;
    };
    const std::string obj = kData + "two.stl";
    const std::vector<Case> cases = {
        {"{\n\"objects\": [\n{\"file\": \"x.obj\",}\n]}", "scene_error.json:3: invalid JSON"},
        {"{\"objects\": []}", "objects: expected a non-empty array"},
        {"{\"objects\": [{\"file\": \"" + obj + "\", \"scale\": [1, 2]}]}",
         "objects[0].scale: expected 3 numbers"},
        {"{\"objects\": [{\"file\": \"" + obj + "\", \"colour\": 1}]}",
         "objects[0]: unknown key 'colour'"},
        {"{\"objects\": [{\"file\": \"" + obj + "\", \"material\": \"nope\"}]}",
         "objects[0].material: no material named 'nope'"},
        {"{\"objects\": [{\"file\": \"" + obj + "\"}], \"lights\": [{\"type\": \"area\"}]}",
         "lights[0].type: must be point, spot or directional"},
        {"{\"objects\": [{\"file\": \"" + obj + "\"}], \"materials\": {\"m\": {\"roughness\": 2}}}",
         "materials.m.roughness: must be in [0, 1]"},
        {"{\"objects\": [{\"file\": \"missing.obj\"}]}", "missing.obj: cannot open"},
        {"{\"objects\": [{\"file\": \"scene_error.json\"}]}", "cannot include other scene files"},
        {"{\"objects\": [{\"file\": \"" + obj + "\", \"rotate\": [0, 0, 0, 90]}]}",
         "zero rotation axis"},
        // Light is never negative.
        {"{\"objects\": [{\"file\": \"" + obj + "\"}], \"lights\": [{\"intensity\": -5}]}",
         "lights[0].intensity: must not be negative"},
        {"{\"objects\": [{\"file\": \"" + obj + "\"}], \"lights\": [{\"color\": [1, -1, 1]}]}",
         "lights[0].color: must not be negative"},
        {"{\"objects\": [{\"file\": \"" + obj +
             "\"}], \"materials\": {\"m\": {\"base_color\": [0.5, 0.5, -0.1]}}}",
         "materials.m.base_color: must not be negative"},
        {"{\"objects\": [{\"file\": \"" + obj + "\"}], \"materials\": {\"m\": {\"emission\": -1}}}",
         "materials.m.emission: must not be negative"},
        {"{\"objects\": [{\"file\": \"" + obj + "\"}], \"environment\": {\"strength\": -2}}",
         "environment.strength: must not be negative"},
        {"{\"objects\": [{\"file\": \"" + obj + "\"}], \"camera\": {\"fov\": 180}}",
         "camera.fov: must be in (0, 180) degrees"},
    };
    for (const Case& c : cases) {
        auto d = load_scene_desc(write("scene_error.json", c.text));
        ASSERT_FALSE(d) << c.text;
        EXPECT_NE(d.error().to_string().find(c.expect), std::string::npos)
            << "got: " << d.error().to_string() << "\nwant: " << c.expect;
    }
}

TEST(JsonScene, FuzzFoundNumberOverflowIsAnError) {
    // tests/data/fuzz/scene_json_number_overflow.bin: fuzz_scene input (first byte: the parser)
    // whose JSON holds 77e7777, once an uncaught nlohmann::json out_of_range exception.
    auto bytes =
        read_file(std::string(TT_SOURCE_DIR) + "/tests/data/fuzz/scene_json_number_overflow.bin");
    ASSERT_TRUE(bytes);
    const std::string_view text(bytes->data() + 1, bytes->size() - 1);
    auto d = parse_json_scene(text, "fuzz.json", {}, nullptr);
    ASSERT_FALSE(d);
    EXPECT_NE(d.error().message.find("invalid JSON"), std::string::npos);
}

TEST(Texture, BilinearLookupWrapAndSrgb) {
    TextureDesc td;
    td.path = kData + "checker.png";
    auto t = Texture::load(td);
    ASSERT_TRUE(t) << t.error().to_string();
    EXPECT_EQ(t->width(), 2);
    // Texel centres: (0.25, 0.75) is the top-left texel (red), v runs up.
    Rgba c = t->sample(0.25f, 0.75f);
    EXPECT_NEAR(c[0], 1, 1e-6f);
    EXPECT_NEAR(c[1], 0, 1e-6f);
    c = t->sample(0.25f, 0.25f); // bottom-left: blue
    EXPECT_NEAR(c[2], 1, 1e-6f);
    EXPECT_NEAR(t->sample(0.75f, 0.25f)[3], 128 / 255.0f, 1e-6f); // alpha stays linear
    // Repeat wraps by whole periods.
    EXPECT_EQ(t->sample(1.25f, -0.25f), t->sample(0.25f, 0.75f));
    // Halfway between red and green texels: the mean of their linear values.
    c = t->sample(0.5f, 0.75f);
    EXPECT_NEAR(c[0], 0.5f, 1e-6f);
    EXPECT_NEAR(c[1], 0.5f, 1e-6f);
    td.path = kData + "materials.mtl";
    EXPECT_FALSE(Texture::load(td)); // not an image
}

TEST(Exr, RoundTripsFloatPixels) {
    Image img(5, 3);
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 5; ++x)
            img.at(x, y) = {float(x) * 10.5f, float(y) - 1, 1e-3f * float(x + y)};
    std::filesystem::create_directories(kOut);
    const std::string path = kOut + "/round.exr";
    ASSERT_TRUE(write_image(path, img));
    auto back = read_float_image(path);
    ASSERT_TRUE(back) << back.error().to_string();
    ASSERT_EQ(back->width, 5);
    ASSERT_EQ(back->height, 3);
    for (std::size_t i = 0; i < img.pixels.size(); ++i)
        EXPECT_EQ(back->pixels[i], img.pixels[i]);
    write("not.exr", "v/1\x01 garbage");
    EXPECT_FALSE(read_float_image(kOut + "/not.exr"));
}

} // namespace
} // namespace tritrace

namespace tritrace {
namespace {

TEST(Mtl, FuzzFoundIllumOverflowIsAnError) {
    // tests/data/fuzz/mtl_illum_overflow.bin: fuzz_scene input (first byte: the parser) whose
    // MTL holds "illum 5333...3" (a 30-digit number), once converted to int (undefined).
    auto bytes = read_file(std::string(TT_SOURCE_DIR) + "/tests/data/fuzz/mtl_illum_overflow.bin");
    ASSERT_TRUE(bytes);
    const std::string_view text(bytes->data() + 1, bytes->size() - 1);
    SceneDesc scene;
    auto ids = parse_mtl(text, "fuzz.mtl", scene);
    ASSERT_FALSE(ids);
    EXPECT_EQ(ids.error().line, 19u);
    EXPECT_NE(ids.error().message.find("illum must be an integer from 0 to 10"), std::string::npos)
        << ids.error().to_string();
    SceneDesc ok;
    EXPECT_TRUE(parse_mtl("newmtl a\nillum 7\n", "ok.mtl", ok));
    SceneDesc bad;
    EXPECT_FALSE(parse_mtl("newmtl a\nillum 2.5\n", "bad.mtl", bad));
}

} // namespace
} // namespace tritrace
