// SPDX-License-Identifier: MIT
// libFuzzer target: the .rays and .hits parsers must return records or an Error for any input.
#include <tritrace/io/ray_file.h>

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string_view bytes(reinterpret_cast<const char*>(data), size);
    auto result = tritrace::parse_rays(bytes, "fuzz");
    if (result) {
        volatile std::size_t n = result->size();
        (void)n;
    } else {
        volatile std::size_t n = result.error().to_string().size();
        (void)n;
    }
    auto hits = tritrace::parse_hits(bytes, "fuzz");
    volatile bool ok = hits.has_value();
    (void)ok;
    return 0;
}
