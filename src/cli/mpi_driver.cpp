// SPDX-License-Identifier: MIT
// The MPI drivers: a work queue on rank 0 served by a coordinator thread, so rank 0 computes
// like every other rank while it hands out work; every wait has a timeout, so a rank that
// stops answering ends the job with a message instead of a hang.
#include "mpi_driver.h"

#include "render_job.h"
#include "scene_setup.h"

#include <tritrace/core/file.h>
#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/io/ray_file.h>

#include <fmt/core.h>
#include <mpi.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace tritrace::cli::mpi {

bool launched_by_mpi() {
    for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS"})
        if (std::getenv(v))
            return true;
    return false;
}

Session::Session(int* argc, char*** argv) {
    int provided = 0;
    MPI_Init_thread(argc, argv, MPI_THREAD_MULTIPLE, &provided);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    if (provided < MPI_THREAD_SERIALIZED) {
        if (rank_ == 0)
            fmt::print(stderr, "tritrace: error: this MPI library offers no thread support "
                               "(MPI_THREAD_SERIALIZED is needed)\n");
        MPI_Abort(MPI_COMM_WORLD, kExitFailure);
    }
}

Session::~Session() {
    MPI_Finalize();
}

namespace {

constexpr int kTagRequest = 1, kTagAssign = 2, kTagResult = 3;

[[noreturn]] void abort_job(const std::string& msg) {
    fmt::print(stderr, "tritrace: error: {}\n", msg);
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, kExitFailure);
    std::abort();
}

/// Kills the job if a phase (loading, a collective) does not finish in time.
class Watchdog {
public:
    Watchdog(double seconds, std::string what, int rank)
        : thread_([this, seconds, what = std::move(what), rank] {
            std::unique_lock lock(m_);
            if (!cv_.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return done_; }))
                abort_job(fmt::format("rank {}: {} took more than {:.0f} s (--mpi-timeout); "
                                      "stopping the job",
                                      rank, what, seconds));
        }) {}
    ~Watchdog() {
        {
            std::lock_guard lock(m_);
            done_ = true;
        }
        cv_.notify_all();
        thread_.join();
    }

private:
    std::mutex m_;
    std::condition_variable cv_;
    bool done_ = false;
    std::thread thread_;
};

/// Every rank reports whether its setup succeeded; all learn whether every rank did. A rank
/// that failed has printed its own error (prefixed with its rank).
bool all_ok(const Session& s, bool ok, double timeout_s) {
    Watchdog dog(timeout_s, "waiting for every rank to load the scene", s.rank());
    int mine = ok ? 1 : 0, all = 0;
    std::vector<int> each(std::size_t(s.size()), 0);
    MPI_Allreduce(&mine, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    MPI_Gather(&mine, 1, MPI_INT, each.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    if (!all && s.rank() == 0) {
        std::string failed;
        for (int r = 0; r < s.size(); ++r)
            if (!each[std::size_t(r)])
                failed += (failed.empty() ? "" : ", ") + std::to_string(r);
        fmt::print(stderr, "tritrace: error: rank(s) {} could not set up the job; stopping\n",
                   failed);
    }
    return all != 0;
}

/// Items [0, count) computed across all ranks. `compute(item, bytes)` runs on any rank (in
/// parallel on its threads); `collect(item, bytes)` runs on rank 0 for every item, serially.
/// `progress(done)` runs on rank 0. Items are handed out in batches of `batch`.
void distribute(const Session& s, std::size_t count, std::size_t batch, double timeout_s,
                const std::function<void(std::size_t, std::vector<char>&)>& compute,
                const std::function<void(std::size_t, std::vector<char>&&)>& collect,
                const std::function<void(std::size_t)>& progress) {
    auto compute_batch = [&](const std::vector<std::uint64_t>& items,
                             std::vector<std::vector<char>>& out) {
        out.assign(items.size(), {});
        parallel_for(items.size(), 1, [&](std::size_t b, std::size_t e) {
            for (std::size_t i = b; i < e; ++i)
                compute(std::size_t(items[i]), out[i]);
        });
    };
    if (s.rank() != 0) {
        for (;;) {
            std::uint64_t want = batch;
            MPI_Send(&want, 1, MPI_UINT64_T, 0, kTagRequest, MPI_COMM_WORLD);
            // Wait for the assignment, with a timeout (rank 0 may be gone without an error).
            MPI_Status st;
            int flag = 0;
            Timer waited;
            while (!flag) {
                MPI_Iprobe(0, kTagAssign, MPI_COMM_WORLD, &flag, &st);
                if (!flag) {
                    if (waited.elapsed_ms() > timeout_s * 1e3)
                        abort_job(fmt::format("rank {}: no answer from rank 0 for {:.0f} s "
                                              "(--mpi-timeout); stopping the job",
                                              s.rank(), timeout_s));
                    std::this_thread::sleep_for(std::chrono::microseconds(200));
                }
            }
            int n = 0;
            MPI_Get_count(&st, MPI_UINT64_T, &n);
            std::vector<std::uint64_t> items(static_cast<std::size_t>(n));
            MPI_Recv(items.data(), n, MPI_UINT64_T, 0, kTagAssign, MPI_COMM_WORLD,
                     MPI_STATUS_IGNORE);
            if (items.empty())
                return;
            std::vector<std::vector<char>> results;
            compute_batch(items, results);
            for (std::size_t i = 0; i < items.size(); ++i) {
                std::vector<char>& r = results[i];
                r.insert(r.begin(), reinterpret_cast<const char*>(&items[i]),
                         reinterpret_cast<const char*>(&items[i]) + sizeof(std::uint64_t));
                MPI_Send(r.data(), int(r.size()), MPI_BYTE, 0, kTagResult, MPI_COMM_WORLD);
            }
        }
    }
    // Rank 0: a coordinator thread serves the other ranks; this thread computes from the same
    // queue. Only the coordinator calls MPI until it has finished.
    std::atomic<std::size_t> next{0};
    std::atomic<std::size_t> done{0};
    std::mutex collect_mutex;
    auto take = [&](std::size_t n) {
        std::vector<std::uint64_t> items;
        for (std::size_t k = 0; k < n; ++k) {
            const std::size_t i = next.fetch_add(1);
            if (i >= count)
                break;
            items.push_back(i);
        }
        return items;
    };
    auto store = [&](std::size_t item, std::vector<char>&& bytes) {
        std::lock_guard lock(collect_mutex);
        collect(item, std::move(bytes));
        const std::size_t d = ++done;
        if (progress)
            progress(d);
    };
    std::thread coordinator([&] {
        std::vector<double> last_heard(std::size_t(s.size()), 0);
        std::vector<std::size_t> outstanding(std::size_t(s.size()), 0);
        int finished = 0;
        Timer clock;
        for (int r = 1; r < s.size(); ++r)
            last_heard[std::size_t(r)] = 0;
        while (finished < s.size() - 1) {
            MPI_Status st;
            int flag = 0;
            MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
            const double now = clock.elapsed_ms() / 1e3;
            if (!flag) {
                for (int r = 1; r < s.size(); ++r)
                    if (now - last_heard[std::size_t(r)] > timeout_s &&
                        last_heard[std::size_t(r)] >= 0)
                        abort_job(fmt::format("rank {} sent nothing for {:.0f} s (--mpi-timeout); "
                                              "stopping the job",
                                              r, timeout_s));
                std::this_thread::sleep_for(std::chrono::microseconds(100));
                continue;
            }
            const int from = st.MPI_SOURCE;
            last_heard[std::size_t(from)] = now;
            if (st.MPI_TAG == kTagRequest) {
                std::uint64_t want = 0;
                MPI_Recv(&want, 1, MPI_UINT64_T, from, kTagRequest, MPI_COMM_WORLD,
                         MPI_STATUS_IGNORE);
                const std::vector<std::uint64_t> items = take(std::size_t(want));
                outstanding[std::size_t(from)] += items.size();
                MPI_Send(items.data(), int(items.size()), MPI_UINT64_T, from, kTagAssign,
                         MPI_COMM_WORLD);
                if (items.empty()) {
                    ++finished;
                    last_heard[std::size_t(from)] = -1; // done: no longer expected to talk
                }
            } else if (st.MPI_TAG == kTagResult) {
                int n = 0;
                MPI_Get_count(&st, MPI_BYTE, &n);
                std::vector<char> buf(static_cast<std::size_t>(n));
                MPI_Recv(buf.data(), n, MPI_BYTE, from, kTagResult, MPI_COMM_WORLD,
                         MPI_STATUS_IGNORE);
                if (buf.size() < sizeof(std::uint64_t))
                    abort_job(fmt::format("rank {} sent a malformed result", from));
                std::uint64_t item;
                std::memcpy(&item, buf.data(), sizeof item);
                if (item >= count)
                    abort_job(fmt::format("rank {} sent a result for unknown item {}", from, item));
                buf.erase(buf.begin(), buf.begin() + sizeof(std::uint64_t));
                --outstanding[std::size_t(from)];
                store(std::size_t(item), std::move(buf));
            }
        }
    });
    for (;;) {
        const std::vector<std::uint64_t> items = take(batch);
        if (items.empty())
            break;
        std::vector<std::vector<char>> results;
        compute_batch(items, results);
        for (std::size_t i = 0; i < items.size(); ++i)
            store(std::size_t(items[i]), std::move(results[i]));
    }
    coordinator.join();
    if (done.load() != count)
        abort_job(fmt::format("only {} of {} work items came back", done.load(), count));
}

template <typename T>
void append(std::vector<char>& out, const std::vector<T>& v) {
    const std::uint64_t n = v.size();
    out.insert(out.end(), reinterpret_cast<const char*>(&n),
               reinterpret_cast<const char*>(&n) + sizeof n);
    out.insert(out.end(), reinterpret_cast<const char*>(v.data()),
               reinterpret_cast<const char*>(v.data()) + v.size() * sizeof(T));
}

template <typename T>
bool take(const std::vector<char>& in, std::size_t& pos, std::vector<T>& v) {
    std::uint64_t n;
    if (pos + sizeof n > in.size())
        return false;
    std::memcpy(&n, in.data() + pos, sizeof n);
    pos += sizeof n;
    if (n > (in.size() - pos) / sizeof(T))
        return false;
    v.resize(std::size_t(n));
    std::memcpy(v.data(), in.data() + pos, std::size_t(n) * sizeof(T));
    pos += std::size_t(n) * sizeof(T);
    return true;
}

} // namespace

int run_render(const Session& s, const RenderArgs& args, double timeout_s) {
    PreparedRender job;
    int code = 0;
    {
        Watchdog dog(timeout_s, "loading the scene", s.rank());
        code = prepare_render(args, job, s.rank() == 0);
    }
    if (code != 0 && s.rank() != 0)
        fmt::print(stderr, "tritrace: (the error above is rank {}'s)\n", s.rank());
    if (!all_ok(s, code == 0, timeout_s))
        return code ? code : kExitFailure;
    if (job.st.time_budget_s > 0) {
        if (s.rank() == 0)
            fmt::print(stderr, "tritrace: error: --time is not supported under MPI (the image "
                               "would depend on timing); give --spp\n");
        return kExitUsage;
    }
    const std::size_t tiles = tile_count(*job.camera, job.st);
    std::vector<TileData> gathered(s.rank() == 0 ? tiles : 0);
    ProgressFn progress = make_progress_printer(args.quiet || s.rank() != 0);
    Timer timer;
    std::atomic<std::uint64_t> rays{0};
    with_thread_limit(args.accel.threads, [&] {
        distribute(
            s, tiles,
            std::max(2u, 2 * (args.accel.threads ? args.accel.threads : hardware_threads())),
            timeout_s,
            [&](std::size_t t, std::vector<char>& out) {
                TileData d = render_tile(*job.rs, *job.camera, job.st, t);
                append(out, d.color);
                append(out, d.albedo);
                append(out, d.normal);
                append(out, d.count);
                append(out, std::vector<std::uint64_t>{d.rays});
            },
            [&](std::size_t t, std::vector<char>&& in) {
                TileData& d = gathered[t];
                d.tile = std::uint32_t(t);
                std::size_t pos = 0;
                std::vector<std::uint64_t> r;
                if (!take(in, pos, d.color) || !take(in, pos, d.albedo) ||
                    !take(in, pos, d.normal) || !take(in, pos, d.count) || !take(in, pos, r) ||
                    r.size() != 1)
                    abort_job(fmt::format("tile {} arrived damaged", t));
                d.rays = r[0];
                rays += r[0];
            },
            [&](std::size_t done) {
                RenderProgress p;
                p.fraction = double(done) / double(tiles);
                p.rays = rays.load();
                p.seconds = timer.elapsed_ms() / 1e3;
                p.samples_done = done == tiles ? job.st.spp : 0;
                progress.update(p);
            });
    });
    if (s.rank() != 0)
        return 0;
    progress.finish();
    RenderResult result;
    with_thread_limit(args.accel.threads,
                      [&] { result = assemble_tiles(*job.rs, *job.camera, job.st, gathered); });
    result.seconds = timer.elapsed_ms() / 1e3;
    return write_render(args, job, result, false, s.size());
}

int run_trace(const Session& s, const TraceArgs& a, double timeout_s) {
    std::optional<LoadedScene> loaded;
    std::vector<Ray> rays;
    int code = 0;
    {
        Watchdog dog(timeout_s, "loading the scene and rays", s.rank());
        // Rank 0 writes the hits: it refuses an output it could not create before any work.
        if (s.rank() == 0)
            if (auto ok = check_output_directory(a.output); !ok)
                code = refuse_output(a.output, ok.error());
        if (code == 0) {
            auto r = read_rays(a.rays, a.accel.max_input_bytes());
            if (!r) {
                code = report(r.error());
            } else {
                rays = std::move(*r);
                auto l = load_scene(a.scene, a.accel);
                if (!l)
                    code = report(l.error());
                else
                    loaded.emplace(std::move(*l));
            }
        }
    }
    if (code != 0 && s.rank() != 0)
        fmt::print(stderr, "tritrace: (the error above is rank {}'s)\n", s.rank());
    if (!all_ok(s, code == 0, timeout_s))
        return code ? code : kExitFailure;
    const Scene& scene = *loaded->scene;
    constexpr std::size_t kChunk = 1 << 16;
    const std::size_t chunks = (rays.size() + kChunk - 1) / kChunk;
    std::vector<Hit> hits(s.rank() == 0 ? rays.size() : 0);
    const Query q = a.occlusion ? Query::AnyHit : Query::Closest;
    Timer timer;
    with_thread_limit(a.accel.threads, [&] {
        distribute(
            s, chunks, 1, timeout_s,
            [&](std::size_t c, std::vector<char>& out) {
                const std::size_t b = c * kChunk, n = std::min(kChunk, rays.size() - b);
                std::vector<Hit> h(n);
                scene.intersect(std::span<const Ray>(rays.data() + b, n), h, q);
                append(out, h);
            },
            [&](std::size_t c, std::vector<char>&& in) {
                std::vector<Hit> h;
                std::size_t pos = 0;
                const std::size_t b = c * kChunk, n = std::min(kChunk, rays.size() - b);
                if (!take(in, pos, h) || h.size() != n)
                    abort_job(fmt::format("hits of chunk {} arrived damaged", c));
                std::copy(h.begin(), h.end(), hits.begin() + std::ptrdiff_t(b));
            },
            nullptr);
    });
    const double trace_ms = timer.elapsed_ms();
    if (s.rank() != 0)
        return 0;
    if (auto w = write_hits(a.output, hits); !w)
        return report(w.error());
    print_trace_summary(a, *loaded, hits, trace_ms, s.size());
    return 0;
}

} // namespace tritrace::cli::mpi
