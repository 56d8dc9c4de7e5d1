// SPDX-License-Identifier: MIT
// large_allocate: aligned allocation with a transparent-huge-page hint for big blocks.
#include <tritrace/core/memory.h>

#include <cstdlib>
#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace tritrace::detail {

namespace {
constexpr std::size_t kHugePage = std::size_t(2) << 20;
}

void* large_allocate(std::size_t bytes) {
    if (bytes == 0)
        bytes = 1;
    const std::size_t align = bytes >= kHugePage ? kHugePage : 64;
    const std::size_t rounded = (bytes + align - 1) / align * align;
    void* p = std::aligned_alloc(align, rounded);
    if (!p)
        throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    if (align == kHugePage)
        ::madvise(p, rounded, MADV_HUGEPAGE); // a hint: failure is harmless
#endif
    return p;
}

void large_deallocate(void* p) noexcept {
    std::free(p);
}

} // namespace tritrace::detail
