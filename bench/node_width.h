// SPDX-License-Identifier: MIT
// Private to bench/node_width*.cpp: the entry points of the per-width files. node_width.cpp
// (the driver, built without -m flags) calls them only after checking the CPU: node_width8.cpp
// is built for AVX2, node_width16.cpp for AVX-512F, and each includes node_width_walk.h.
#pragma once

#include <tritrace/accel/bvh.h>

#include <cstdint>
#include <memory>

namespace tritrace::bench {

struct Counts {
    std::uint64_t nodes = 0, packets = 0;
};

/// A tree built with max_children = 4, copied into 112-byte 4-wide nodes (node_width8.cpp).
struct Wide4;
std::shared_ptr<const Wide4> make_4_wide(const Bvh& bvh4);
std::size_t node_bytes(const Wide4& w);
Hit trace_4(const Wide4& w, const Bvh& bvh4, const Ray& ray, Query q, Counts* counts);
/// The library's 8-wide nodes through the same walk (node_width8.cpp).
Hit trace_8(const Bvh& bvh8, const Ray& ray, Query q, Counts* counts);
/// The 8-wide tree with its leaves of at most 8 distinct vertices stored each vertex once
/// (node_width8.cpp): the leaf layout measured against the packets.
struct WideIndexed;
std::shared_ptr<const WideIndexed> make_indexed_leaves(const Bvh& bvh8);
std::size_t indexed_count(const WideIndexed& w);
std::size_t leaf_count(const WideIndexed& w);
Hit trace_8_indexed(const WideIndexed& w, const Bvh& bvh8, const Ray& ray, Query q, Counts* counts);
/// The 8-wide tree with each node's child boxes quantised to 8 bits per plane within the
/// node's own box (128-byte nodes, node_width8.cpp): the node layout measured against the
/// library's 224-byte float nodes.
struct Quantized8;
std::shared_ptr<const Quantized8> make_quantized_8(const Bvh& bvh8);
std::size_t node_bytes(const Quantized8& w);
Hit trace_8_quantized(const Quantized8& w, const Bvh& bvh8, const Ray& ray, Query q,
                      Counts* counts);
/// 16-wide nodes made from an 8-wide tree (node_width16.cpp; AVX-512F at run time).
struct Wide16;
std::shared_ptr<const Wide16> make_16_wide(const Bvh& bvh8);
std::size_t node_bytes(const Wide16& w);
Hit trace_16(const Wide16& w, const Bvh& bvh8, const Ray& ray, Query q, Counts* counts);

} // namespace tritrace::bench
