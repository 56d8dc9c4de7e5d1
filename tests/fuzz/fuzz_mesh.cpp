// SPDX-License-Identifier: MIT
// libFuzzer target for a mesh parser (TT_FUZZ_PLY picks PLY, else OBJ): any input must give a
// valid mesh or an Error, never a crash, a hang or an index out of range.
#include <tritrace/io/mesh_io.h>

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view bytes(reinterpret_cast<const char*>(data), size);
#if defined(TT_FUZZ_PLY)
    auto result = tritrace::parse_ply(bytes, "fuzz");
#else
    auto result = tritrace::parse_obj(bytes, "fuzz");
#endif
    if (result) {
        result->validate(); // indices must be in range: throws (a finding) otherwise
        volatile std::size_t n = result->degenerate_count();
        (void)n;
    } else {
        volatile std::size_t n = result.error().to_string().size();
        (void)n;
    }
    return 0;
}
