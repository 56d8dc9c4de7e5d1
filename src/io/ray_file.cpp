// SPDX-License-Identifier: MIT
// .rays and .hits: fixed-size little-endian records behind an 8-byte magic and a count.
#include <tritrace/core/file.h>
#include <tritrace/io/ray_file.h>

#include <bit>
#include <cstdint>
#include <cstring>

namespace tritrace {

namespace {

constexpr std::size_t kHeaderBytes = 16;

// Records are 32-bit words throughout, so a big-endian host swaps word by word.
void to_little_endian_words(void* data, std::size_t bytes) {
    if constexpr (std::endian::native == std::endian::big) {
        auto* p = static_cast<std::uint8_t*>(data);
        for (std::size_t i = 0; i + 4 <= bytes; i += 4) {
            std::swap(p[i], p[i + 3]);
            std::swap(p[i + 1], p[i + 2]);
        }
    } else {
        (void)data;
        (void)bytes;
    }
}

std::uint64_t load_u64_le(const char* p) {
    std::uint64_t v = 0;
    for (int i = 7; i >= 0; --i)
        v = (v << 8) | static_cast<std::uint8_t>(p[i]);
    return v;
}

template <typename Record>
Expected<std::vector<Record>> parse_records(std::string_view bytes, const std::string& path,
                                            std::string_view magic, const char* what) {
    if (bytes.size() < kHeaderBytes)
        return Error{path, 0, 0,
                     std::string("too short for a ") + what + " file header (" +
                         std::to_string(bytes.size()) + " bytes)"};
    if (bytes.substr(0, 8) != magic)
        return Error{path, 0, 0,
                     std::string("not a ") + what + " file (magic is not '" + std::string(magic) +
                         "')"};
    const std::uint64_t count = load_u64_le(bytes.data() + 8);
    const std::uint64_t payload = bytes.size() - kHeaderBytes;
    if (count > payload / sizeof(Record) || payload != count * sizeof(Record))
        return Error{path, 0, 0,
                     "header says " + std::to_string(count) + " records (" +
                         std::to_string(count * sizeof(Record)) + " bytes) but the file holds " +
                         std::to_string(payload) + " bytes after the header"};
    std::vector<Record> out(count);
    if (payload > 0) // memcpy with a null pointer is undefined even for 0 bytes
        std::memcpy(out.data(), bytes.data() + kHeaderBytes, payload);
    to_little_endian_words(out.data(), payload);
    return out;
}

template <typename Record>
Expected<void> write_records(const std::string& path, std::span<const Record> records,
                             std::string_view magic) {
    std::vector<std::uint8_t> buf(kHeaderBytes + records.size_bytes());
    std::memcpy(buf.data(), magic.data(), 8);
    std::uint64_t n = records.size();
    for (int i = 0; i < 8; ++i)
        buf[8 + i] = static_cast<std::uint8_t>(n >> (8 * i));
    if (!records.empty())
        std::memcpy(buf.data() + kHeaderBytes, records.data(), records.size_bytes());
    to_little_endian_words(buf.data() + kHeaderBytes, records.size_bytes());
    return write_file_atomically(path, buf);
}

template <typename Record>
Expected<std::vector<Record>> read_records(const std::string& path, std::string_view magic,
                                           const char* what,
                                           std::size_t max_bytes = std::size_t(16) << 30) {
    auto bytes = read_file(path, max_bytes);
    if (!bytes)
        return bytes.error();
    return parse_records<Record>(std::string_view(bytes->data(), bytes->size()), path, magic, what);
}

} // namespace

Expected<std::vector<Ray>> parse_rays(std::string_view bytes, const std::string& path) {
    return parse_records<Ray>(bytes, path, "TTRAYS01", "ray");
}
Expected<std::vector<Ray>> read_rays(const std::string& path, std::size_t max_bytes) {
    return read_records<Ray>(path, "TTRAYS01", "ray", max_bytes);
}
Expected<void> write_rays(const std::string& path, std::span<const Ray> rays) {
    return write_records(path, rays, "TTRAYS01");
}
Expected<std::vector<Hit>> parse_hits(std::string_view bytes, const std::string& path) {
    return parse_records<Hit>(bytes, path, "TTHITS01", "hit");
}
Expected<std::vector<Hit>> read_hits(const std::string& path) {
    return read_records<Hit>(path, "TTHITS01", "hit");
}
Expected<void> write_hits(const std::string& path, std::span<const Hit> hits) {
    return write_records(path, hits, "TTHITS01");
}

} // namespace tritrace
