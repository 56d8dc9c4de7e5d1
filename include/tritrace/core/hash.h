// SPDX-License-Identifier: MIT
// hash_bytes: a fast 64-bit checksum for the data that files must match (meshes, BVH images).
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace tritrace {

inline constexpr std::uint64_t kHashStart = 0x27D4EB2F165667C5ull; // any odd seed

/// Continues the hash `h` over `bytes` bytes. Each 64-bit word goes into one of four lanes (word
/// i into lane i % 4, so the lanes' multiplications overlap: 100 MB out of cache in about 15 ms
/// on the benchmark machine, bound by memory) by an xxHash64-style round: lane = rotl(lane +
/// word * P2, 31) * P1, which spreads a difference in any bit of the word over the lane before
/// the next word arrives (a plain FNV step, xor then multiply, carries a difference only
/// upwards, so two flipped bits in one lane could cancel). The lanes, the tail bytes and the
/// length are folded in by the same round, and murmur3's finaliser mixes the result. It detects
/// damage, not tampering. Words are read in the machine's byte order (files that store a hash
/// also store theirs).
inline std::uint64_t hash_bytes(const void* data, std::size_t bytes,
                                std::uint64_t h = kHashStart) noexcept {
    constexpr std::uint64_t kP1 = 0x9E3779B185EBCA87ull, kP2 = 0xC2B2AE3D27D4EB4Full;
    auto round = [](std::uint64_t s, std::uint64_t w) { return std::rotl(s + w * kP2, 31) * kP1; };
    const auto* p = static_cast<const unsigned char*>(data);
    std::uint64_t lane[4] = {h, h + kP1, h + kP2, h - kP1};
    std::size_t i = 0;
    for (; i + 32 <= bytes; i += 32)
        for (int k = 0; k < 4; ++k) {
            std::uint64_t w;
            std::memcpy(&w, p + i + 8 * k, 8);
            lane[k] = round(lane[k], w);
        }
    for (std::uint64_t l : lane)
        h = round(h, l);
    for (; i + 8 <= bytes; i += 8) {
        std::uint64_t w;
        std::memcpy(&w, p + i, 8);
        h = round(h, w);
    }
    for (; i < bytes; ++i)
        h = round(h, p[i]);
    h = round(h, bytes);
    h ^= h >> 33; // murmur3's fmix64
    h *= 0xff51afd7ed558ccdull;
    h ^= h >> 33;
    h *= 0xc4ceb9fe1a85ec53ull;
    h ^= h >> 33;
    return h;
}

} // namespace tritrace
