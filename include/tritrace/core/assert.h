// SPDX-License-Identifier: MIT
// TT_ASSERT: internal invariants, checked in debug builds and compiled out with NDEBUG.
#pragma once

#include <cstdio>
#include <cstdlib>

#ifdef NDEBUG
#define TT_ASSERT(cond) ((void)0)
#else
#define TT_ASSERT(cond)                                                                            \
    ((cond) ? (void)0                                                                              \
            : (std::fprintf(stderr, "%s:%d: assertion failed: %s\n", __FILE__, __LINE__, #cond),   \
               std::abort()))
#endif
