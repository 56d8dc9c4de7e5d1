// SPDX-License-Identifier: MIT
// Timer: wall-clock milliseconds for reports and benchmarks.
#pragma once

#include <chrono>

namespace tritrace {

/// Measures elapsed wall-clock time from construction (or the last reset()).
class Timer {
public:
    Timer()
        : start_(Clock::now()) {}
    void reset() { start_ = Clock::now(); }
    /// Milliseconds since construction or reset().
    double elapsed_ms() const {
        return std::chrono::duration<double, std::milli>(Clock::now() - start_).count();
    }

private:
    using Clock = std::chrono::steady_clock;
    Clock::time_point start_;
};

} // namespace tritrace
