// SPDX-License-Identifier: MIT
// libFuzzer target: the OBJ parser must return a mesh or an Error for any input, never crash.
#include <tritrace/io/mesh_io.h>

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view bytes(reinterpret_cast<const char*>(data), size);
    auto result = tritrace::parse_obj(bytes, "fuzz");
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
