// SPDX-License-Identifier: MIT
// End-to-end: the `tritrace` binary against the oracle, the golden image, and its error paths.
#include "../support/generators.h"

#include <tritrace/accel/brute_force.h>
#include <tritrace/geometry/kernels.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/io/ray_file.h>
#include <tritrace/render/image.h>

#include <fcntl.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>

namespace tritrace {
namespace {

const std::string kCli = TT_CLI_PATH;
const std::string kSrc = TT_SOURCE_DIR;
const std::string kOut = TT_BINARY_DIR "/cli_test";

struct CliRun {
    int code;
    std::string out, err;
};

/// Runs `tritrace ARGS`, capturing stdout and stderr.
CliRun run(const std::string& args) {
    std::filesystem::create_directories(kOut);
    // ctest runs test cases as parallel processes: one stderr file per process and call.
    static int calls = 0;
    const std::string err_path =
        kOut + "/stderr." + std::to_string(getpid()) + "." + std::to_string(calls++) + ".txt";
    const std::string cmd = kCli + " " + args + " 2>" + err_path + " </dev/null";
    FILE* p = popen(cmd.c_str(), "r");
    CliRun r{-1, {}, {}};
    std::array<char, 4096> buf;
    std::size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p)) > 0)
        r.out.append(buf.data(), n);
    const int status = pclose(p);
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    {
        std::ifstream e(err_path);
        r.err.assign(std::istreambuf_iterator<char>(e), {});
    }
    std::filesystem::remove(err_path);
    return r;
}

nlohmann::json last_json_line(const std::string& out) {
    const std::size_t end = out.find_last_not_of('\n');
    const std::size_t begin = out.find_last_of('\n', end);
    return nlohmann::json::parse(out.substr(begin == std::string::npos ? 0 : begin + 1));
}

void write_text(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
}

TEST(Cli, HelpAndUsageErrors) {
    EXPECT_EQ(run("--help").code, 0);
    for (const char* sub : {"render", "trace", "info", "rays"}) {
        const CliRun r = run(std::string(sub) + " --help");
        EXPECT_EQ(r.code, 0) << sub;
        EXPECT_NE(r.out.find("--"), std::string::npos) << sub;
    }
    EXPECT_EQ(run("").code, 2);
    EXPECT_EQ(run("frobnicate").code, 2);
    EXPECT_EQ(run("render " + kSrc + "/examples/bunny.obj").code, 2) << "-o is required";
    EXPECT_EQ(run("render x.obj -o y.png --width 0").code, 2);
    EXPECT_EQ(run("render x.obj -o y.png --eye 1,2").code, 2);
    EXPECT_EQ(run("render x.obj -o y.png --eye 1,2,nan").code, 2);
    EXPECT_EQ(run("trace a.obj b.rays -o c.hits --accel octree").code, 2);
    const CliRun quality = run("trace a.obj b.rays -o c.hits --bvh-quality ultra");
    EXPECT_EQ(quality.code, 2);
    EXPECT_NE(quality.err.find("--bvh-quality"), std::string::npos) << quality.err;
    EXPECT_EQ(run("trace a.obj b.rays -o c.hits --bogus").code, 2);
    const CliRun same = run("render " + kSrc + "/examples/bunny.obj -o " + kOut +
                            "/x.png --eye 0,0,0 --target 0,0,0");
    EXPECT_EQ(same.code, 2);
    EXPECT_NE(same.err.find("eye and target"), std::string::npos) << same.err;
    // An output that cannot be written is refused before the scene is read (x.obj does not
    // exist), not after a render that may have taken hours.
    const CliRun jpg = run("render x.obj -o y.jpg");
    EXPECT_EQ(jpg.code, 2);
    EXPECT_NE(jpg.err.find("-o y.jpg: unknown image format '.jpg'"), std::string::npos) << jpg.err;
    const CliRun nodir = run("render x.obj -o " + kOut + "/no/such/dir/y.png");
    EXPECT_EQ(nodir.code, 2);
    EXPECT_NE(nodir.err.find("is not a directory"), std::string::npos) << nodir.err;
    // A scene file's render settings are checked as the options are, naming the file's key.
    write_text(kOut + "/settings.json", "{\"objects\": [{\"file\": \"" + kSrc +
                                            "/examples/bunny.obj\"}], \"render\": {\"sp\": 4}}");
    const CliRun key = run("render " + kOut + "/settings.json -o " + kOut + "/s.png");
    EXPECT_EQ(key.code, 1);
    EXPECT_NE(key.err.find("settings.json: render.sp: unknown setting"), std::string::npos)
        << key.err;
    write_text(kOut + "/settings.json", "{\"objects\": [{\"file\": \"" + kSrc +
                                            "/examples/bunny.obj\"}], \"render\": {\"width\": 0}}");
    const CliRun width = run("render " + kOut + "/settings.json -o " + kOut + "/s.png");
    EXPECT_NE(width.err.find("render.width: expected an integer in [1, 65536], not '0'"),
              std::string::npos)
        << width.err;
    const CliRun hits = run("trace a.obj b.rays -o " + kOut + "/no/such/dir/c.hits");
    EXPECT_EQ(hits.code, 2);
    EXPECT_NE(hits.err.find("is not a directory"), std::string::npos) << hits.err;
}

TEST(Cli, InputErrorsNameTheFileAndLine) {
    const CliRun missing = run("info " + kOut + "/nope.obj");
    EXPECT_EQ(missing.code, 1);
    EXPECT_NE(missing.err.find("nope.obj"), std::string::npos) << missing.err;
    write_text(kOut + "/bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
    const CliRun bad = run("render " + kOut + "/bad.obj -o " + kOut + "/bad.png");
    EXPECT_EQ(bad.code, 1);
    EXPECT_NE(bad.err.find("bad.obj:4:"), std::string::npos) << bad.err;
    write_text(kOut + "/bad.rays", "TTRAYS01\x05");
    const CliRun rays =
        run("trace " + kSrc + "/examples/bunny.obj " + kOut + "/bad.rays -o " + kOut + "/x.hits");
    EXPECT_EQ(rays.code, 1);
    EXPECT_NE(rays.err.find("bad.rays"), std::string::npos) << rays.err;
    EXPECT_FALSE(std::filesystem::exists(kOut + "/x.hits"));
    // A configurable input limit, enforced before the file is read.
    const CliRun limited = run("info " + kSrc + "/examples/bunny.obj --max-input-mb 1");
    EXPECT_EQ(limited.code, 0) << limited.err;
    write_text(kOut + "/big.obj", std::string(std::size_t(3) << 20, ' '));
    const CliRun big = run("info " + kOut + "/big.obj --max-input-mb 2");
    EXPECT_EQ(big.code, 1);
    EXPECT_NE(big.err.find("over the limit"), std::string::npos) << big.err;
}

TEST(Cli, FailedRunLeavesExistingOutputIntact) {
    write_text(kOut + "/keep.png", "precious");
    write_text(kOut + "/broken.obj", "v 0 0 0\nf 1 1\n");
    EXPECT_EQ(run("render " + kOut + "/broken.obj -o " + kOut + "/keep.png").code, 1);
    std::ifstream in(kOut + "/keep.png");
    std::string text((std::istreambuf_iterator<char>(in)), {});
    EXPECT_EQ(text, "precious");
}

TEST(Cli, InfoReportsCountsAndBounds) {
    const CliRun r = run("info --json " + kSrc + "/examples/bunny.obj");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto j = last_json_line(r.out);
    EXPECT_EQ(j["triangles"], 3674);
    EXPECT_EQ(j["vertices"], 1839);
    EXPECT_EQ(j["degenerate"], 0);
    EXPECT_TRUE(j.contains("bounds_min") && j.contains("load_ms"));
}

/// Rays from the camera plus random ones, written to a .rays file.
std::vector<Ray> mixed_rays(const TriangleMesh& mesh) {
    std::vector<Ray> rays = test::make_random_rays(7, 3000);
    const Aabb b = mesh.bounds();
    for (Ray& r : rays) { // scale the random rays to the scene
        r.org = b.center() + r.org * (0.6f * length(b.extent()));
        r.dir = r.dir * length(b.extent());
    }
    rays[0].org.x = std::numeric_limits<float>::quiet_NaN();
    rays[1].t_max = 0;
    return rays;
}

TEST(Cli, TraceMatchesTheOracleForBothQueries) {
    const std::string scene = kSrc + "/examples/bunny.obj";
    const auto mesh = load_mesh(scene);
    ASSERT_TRUE(mesh);
    const std::vector<Ray> rays = mixed_rays(*mesh);
    ASSERT_TRUE(write_rays(kOut + "/mixed.rays", rays));
    const BruteForce<WatertightKernel, float> oracle(*mesh);
    for (const char* accel : {"bvh", "brute", "bvh --bvh-quality high", "bvh --bvh-quality fast"}) {
        const CliRun r = run("trace " + scene + " " + kOut + "/mixed.rays -o " + kOut +
                             "/mixed.hits --repeat 3 --accel " + accel);
        ASSERT_EQ(r.code, 0) << r.err;
        const auto j = last_json_line(r.out);
        for (const char* key : {"triangles", "rays", "build_ms", "trace_ms", "mrays_per_s"})
            EXPECT_TRUE(j.contains(key)) << key;
        EXPECT_EQ(j["rays"], rays.size());
        const auto hits = read_hits(kOut + "/mixed.hits");
        ASSERT_TRUE(hits);
        ASSERT_EQ(hits->size(), rays.size());
        std::size_t found = 0;
        for (std::size_t i = 0; i < rays.size(); ++i) {
            const Hit want = oracle.intersect(rays[i]);
            ASSERT_EQ((*hits)[i].prim, want.prim) << accel << " ray " << i;
            EXPECT_EQ((*hits)[i].t, want.t);
            EXPECT_EQ((*hits)[i].u, want.u);
            found += want.found();
        }
        EXPECT_GT(found, 100u);
        const CliRun o = run("trace " + scene + " " + kOut + "/mixed.rays -o " + kOut +
                             "/occ.hits --occlusion --accel " + accel);
        ASSERT_EQ(o.code, 0) << o.err;
        const auto occ = read_hits(kOut + "/occ.hits");
        ASSERT_TRUE(occ);
        for (std::size_t i = 0; i < rays.size(); ++i) {
            ASSERT_EQ((*occ)[i].prim != kInvalidPrim, oracle.occluded(rays[i])) << "ray " << i;
            if ((*occ)[i].prim == kInvalidPrim) {
                EXPECT_TRUE(std::isinf((*occ)[i].t));
            } else {
                EXPECT_LE((*occ)[i].t, rays[i].t_max);
            }
        }
    }
}

TEST(Cli, TraceAgreesWithOracleOnSharedScenes) {
    const std::string scene = kSrc + "/../shared/scenes/cylinder_engine.obj";
    if (!std::filesystem::exists(scene))
        GTEST_SKIP() << "../shared/scenes not present";
    ASSERT_EQ(run("rays " + scene + " -o " + kOut + "/engine.rays --width 64 --height 64").code, 0);
    const CliRun r =
        run("trace " + scene + " " + kOut + "/engine.rays -o " + kOut + "/engine.hits");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto mesh = load_mesh(scene);
    const auto rays = read_rays(kOut + "/engine.rays");
    const auto hits = read_hits(kOut + "/engine.hits");
    ASSERT_TRUE(mesh && rays && hits);
    const BruteForce<WatertightKernel, float> oracle(*mesh);
    for (std::size_t i = 0; i < rays->size(); i += 7) {
        const Hit want = oracle.intersect((*rays)[i]);
        ASSERT_EQ((*hits)[i].prim, want.prim) << "ray " << i;
        EXPECT_EQ((*hits)[i].t, want.t);
    }
}

TEST(Cli, RenderMatchesGoldenImage) {
    const std::string golden = kSrc + "/tests/golden/bunny_headlight_128.pfm";
    const std::string actual = kOut + "/bunny_headlight_128.pfm";
    const CliRun r = run("render " + kSrc + "/examples/bunny.obj -o " + actual +
                         " --width 128 --height 128 --integrator headlight");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto want = read_image(golden);
    const auto got = read_image(actual);
    ASSERT_TRUE(want) << want.error().to_string();
    ASSERT_TRUE(got);
    ASSERT_EQ(got->width, want->width);
    ASSERT_EQ(got->height, want->height);
    std::size_t beyond = 0;
    Image diff(got->width, got->height);
    for (std::size_t i = 0; i < want->pixels.size(); ++i) {
        const Vec3 d = got->pixels[i] - want->pixels[i];
        const float e = std::max({std::fabs(d.x), std::fabs(d.y), std::fabs(d.z)});
        diff.pixels[i] = {e * 10, e * 10, e * 10};
        beyond += e > 0.02f;
    }
    if (beyond > want->pixels.size() / 200) {
        ASSERT_TRUE(write_image(kOut + "/bunny_headlight_128.diff.pfm", diff));
        FAIL() << beyond << " pixels differ by more than 0.02; see " << actual
               << " and the .diff.pfm beside it";
    }
    // PNG output and the summary line.
    const CliRun png = run("render " + kSrc + "/examples/bunny.obj -o " + kOut +
                           "/bunny.png --width 64 --height 48 --threads 1");
    ASSERT_EQ(png.code, 0) << png.err;
    EXPECT_TRUE(last_json_line(png.out).contains("render_ms"));
    std::ifstream f(kOut + "/bunny.png", std::ios::binary);
    char magic[4] = {};
    f.read(magic, 4);
    EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

} // namespace
} // namespace tritrace

namespace tritrace {
namespace {

TEST(Cli, BvhCacheIsWrittenThenReused) {
    const std::string scene = kSrc + "/examples/bunny.obj";
    const std::string cache = kOut + "/bunny.bvh";
    std::filesystem::remove(cache);
    ASSERT_EQ(run("rays " + scene + " -o " + kOut + "/cache.rays --width 32 --height 32").code, 0);
    const std::string trace = "trace " + scene + " " + kOut + "/cache.rays -o " + kOut +
                              "/cache.hits --bvh-cache " + cache;
    const CliRun first = run(trace);
    ASSERT_EQ(first.code, 0) << first.err;
    EXPECT_NE(first.err.find("built and saved"), std::string::npos) << first.err;
    EXPECT_TRUE(std::filesystem::exists(cache));
    const CliRun second = run(trace);
    ASSERT_EQ(second.code, 0) << second.err;
    EXPECT_NE(second.err.find("loaded"), std::string::npos) << second.err;
    EXPECT_EQ(last_json_line(first.out)["hits"], last_json_line(second.out)["hits"]);
}

} // namespace
} // namespace tritrace

namespace tritrace {
namespace {

/// Starts `tritrace ARGS...`, sends `sig` after `delay_ms`, returns the wait status.
int run_and_signal(const std::vector<std::string>& args, int sig, int delay_ms) {
    std::vector<char*> argv{const_cast<char*>(kCli.c_str())};
    for (const std::string& a : args)
        argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    pid_t pid;
    if (posix_spawn(&pid, kCli.c_str(), &fa, nullptr, argv.data(), environ) != 0)
        return -1;
    posix_spawn_file_actions_destroy(&fa);
    usleep(static_cast<useconds_t>(delay_ms) * 1000);
    kill(pid, sig);
    int status = 0;
    waitpid(pid, &status, 0);
    return status;
}

std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

TEST(Cli, KilledOrInterruptedRenderLeavesOldOutputIntact) {
    // The brute-force oracle makes a 512x512 render take seconds, so the signal lands midway;
    // the headlight shader is one pass, so an interrupted one has nothing to show.
    const std::string dir = kOut + "/signals";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const std::string out = dir + "/keep.png";
    const std::vector<std::string> args{"render",       kSrc + "/examples/bunny.obj",
                                        "-o",           out,
                                        "--accel",      "brute",
                                        "--width",      "512",
                                        "--height",     "512",
                                        "--integrator", "headlight"};
    write_text(out, "precious");
    const int killed = run_and_signal(args, SIGKILL, 300);
    EXPECT_TRUE(WIFSIGNALED(killed));
    EXPECT_EQ(slurp(out), "precious");
    const int interrupted = run_and_signal(args, SIGINT, 300);
    ASSERT_TRUE(WIFEXITED(interrupted));
    EXPECT_EQ(WEXITSTATUS(interrupted), 130);
    EXPECT_EQ(slurp(out), "precious");
    std::size_t files = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir))
        ++files;
    EXPECT_EQ(files, 1u) << "no temporary file may be left behind";
}

TEST(Cli, InterruptedPathTracingWritesTheImageSoFar) {
    // Many samples: the first passes finish quickly, the whole job would take minutes.
    const std::string dir = kOut + "/signals_path";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const std::string out = dir + "/partial.pfm";
    write_text(out, "precious");
    const std::vector<std::string> args{"render",    kSrc + "/examples/bunny.obj",
                                        "-o",        out,
                                        "--width",   "96",
                                        "--height",  "64",
                                        "--spp",     "100000",
                                        "--threads", "1"};
    const int interrupted = run_and_signal(args, SIGINT, 1500);
    ASSERT_TRUE(WIFEXITED(interrupted));
    EXPECT_EQ(WEXITSTATUS(interrupted), 130);
    const auto img = read_image(out);
    ASSERT_TRUE(img) << "the partial image must be a complete, valid file";
    EXPECT_EQ(img->width, 96);
    float brightest = 0;
    for (const Vec3& p : img->pixels)
        brightest = std::max(brightest, p.x);
    EXPECT_GT(brightest, 0.0f);
    std::size_t files = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir))
        ++files;
    EXPECT_EQ(files, 1u) << "no temporary file may be left behind";
}

} // namespace
} // namespace tritrace
