// SPDX-License-Identifier: MIT
// LargeAllocator: for big arrays (BVH nodes, triangle packets, build buffers).
#pragma once

#include <cstddef>
#include <new>
#include <vector>

namespace tritrace {

namespace detail {
/// Allocates `bytes` aligned to 64; blocks of 2 MiB or more are aligned to 2 MiB and marked
/// for transparent huge pages where the OS supports it (fewer page faults and TLB misses).
/// Throws std::bad_alloc on failure.
void* large_allocate(std::size_t bytes);
void large_deallocate(void* p) noexcept;
} // namespace detail

/// A std allocator that (1) backs large blocks with huge pages when it can and (2)
/// default-initialises elements, so resize() on trivially constructible types does not clear
/// memory that is about to be overwritten.
template <typename T>
struct LargeAllocator {
    using value_type = T;
    LargeAllocator() = default;
    template <typename U>
    LargeAllocator(const LargeAllocator<U>&) noexcept {}

    T* allocate(std::size_t n) {
        if (n > static_cast<std::size_t>(-1) / sizeof(T))
            throw std::bad_alloc();
        return static_cast<T*>(detail::large_allocate(n * sizeof(T)));
    }
    void deallocate(T* p, std::size_t) noexcept { detail::large_deallocate(p); }

    template <typename U>
    void construct(U* p) noexcept(noexcept(::new (static_cast<void*>(p)) U)) {
        ::new (static_cast<void*>(p)) U;
    }
    template <typename U, typename... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(static_cast<Args&&>(args)...);
    }
    template <typename U>
    bool operator==(const LargeAllocator<U>&) const noexcept {
        return true;
    }
};

/// A vector of large, mostly trivially constructible data.
template <typename T>
using LargeVector = std::vector<T, LargeAllocator<T>>;

} // namespace tritrace
