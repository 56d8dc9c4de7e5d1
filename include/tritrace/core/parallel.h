// SPDX-License-Identifier: MIT
// Parallel loops over index ranges, backed by oneTBB (kept out of the public headers).
#pragma once

#include <cstddef>
#include <functional>

namespace tritrace {

/// Calls `body(begin, end)` on disjoint chunks covering [0, count), in parallel, handed out
/// dynamically. The chunks themselves are fixed: [0, count) halved until a piece has at most
/// `grain` indices, whatever the thread count, so work that depends on where a chunk starts
/// (ray packets, the any-hit a batch returns) is the same on every run. Blocks until all chunks
/// are done. Exceptions thrown by `body` propagate to the caller. The order of chunks is
/// unspecified, so results must not depend on it.
void parallel_for(std::size_t count, std::size_t grain,
                  const std::function<void(std::size_t begin, std::size_t end)>& body);

/// Runs `fn` with at most `threads` worker threads (0 = all hardware threads) for every
/// parallel construct inside it. Thread-safe; nests.
void with_thread_limit(unsigned threads, const std::function<void()>& fn);

/// Hardware threads available to this process.
unsigned hardware_threads();

} // namespace tritrace
