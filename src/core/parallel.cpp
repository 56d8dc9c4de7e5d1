// SPDX-License-Identifier: MIT
// parallel_for and thread limits on top of oneTBB.
#include <tritrace/core/parallel.h>

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace tritrace {

void parallel_for(std::size_t count, std::size_t grain,
                  const std::function<void(std::size_t, std::size_t)>& body) {
    if (count == 0)
        return;
    if (grain == 0)
        grain = 1;
    if (count <= grain) {
        body(0, count);
        return;
    }
    // simple_partitioner: split to the grain, never more coarsely when threads are few.
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, count, grain),
        [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); },
        tbb::simple_partitioner());
}

void with_thread_limit(unsigned threads, const std::function<void()>& fn) {
    if (threads == 0) {
        fn();
        return;
    }
    tbb::task_arena arena(static_cast<int>(threads));
    arena.execute(fn);
}

unsigned hardware_threads() {
    return static_cast<unsigned>(tbb::info::default_concurrency());
}

} // namespace tritrace
