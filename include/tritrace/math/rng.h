// SPDX-License-Identifier: MIT
// Pcg32: a small, fast, seedable generator (O'Neill, PCG XSH RR) for per-pixel, per-ray streams.
#pragma once

#include <cstdint>

namespace tritrace {

/// Deterministic: the same (seed, stream) always gives the same sequence on every platform.
class Pcg32 {
public:
    explicit Pcg32(std::uint64_t seed = 0x853c49e6748fea9bull,
                   std::uint64_t stream = 0xda3e39cb94b95bdbull) {
        inc_ = (stream << 1u) | 1u;
        next_u32();
        state_ += seed;
        next_u32();
    }
    std::uint32_t next_u32() {
        const std::uint64_t old = state_;
        state_ = old * 6364136223846793005ull + inc_;
        const auto xorshifted = static_cast<std::uint32_t>(((old >> 18u) ^ old) >> 27u);
        const auto rot = static_cast<std::uint32_t>(old >> 59u);
        return (xorshifted >> rot) | (xorshifted << ((-rot) & 31));
    }
    /// Uniform in [0, 1): the top 24 bits, so every value is exact in float.
    float next_float() { return static_cast<float>(next_u32() >> 8) * (1.0f / 16777216.0f); }

private:
    std::uint64_t state_ = 0;
    std::uint64_t inc_ = 0;
};

} // namespace tritrace
