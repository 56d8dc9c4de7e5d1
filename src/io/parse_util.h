// SPDX-License-Identifier: MIT
// Private: a cursor over one line of text with strict number parsing, shared by the text parsers.
#pragma once

#include <charconv>
#include <cmath>
#include <optional>
#include <string>
#include <string_view>

namespace tritrace::detail {

/// Text files saved by some Windows tools begin with a UTF-8 byte-order mark (EF BB BF). It is
/// not part of the first line: the text parsers drop it, so that line reads as written.
inline std::string_view skip_utf8_bom(std::string_view text) {
    return text.substr(0, 3) == "\xEF\xBB\xBF" ? text.substr(3) : text;
}

inline bool is_space(char ch) {
    return ch == ' ' || ch == '\t' || ch == '\r' || ch == '\v' || ch == '\f';
}

/// Reads tokens from a line. Errors come back as messages; the caller adds file and line.
struct Cursor {
    std::string_view s;
    std::size_t pos = 0;

    bool done() const { return pos >= s.size(); }
    char peek() const { return s[pos]; }
    void advance() { ++pos; }
    void skip_space() {
        while (pos < s.size() && is_space(s[pos]))
            ++pos;
    }
    /// The next run of non-space characters.
    std::string_view word() {
        skip_space();
        const std::size_t b = pos;
        while (pos < s.size() && !is_space(s[pos]))
            ++pos;
        return s.substr(b, pos - b);
    }
    /// A finite float; the token must end at a space, '/', '#' or the end of the line.
    std::optional<std::string> parse_float(float& out) {
        const char* b = s.data() + pos;
        const char* e = s.data() + s.size();
        if (b < e && *b == '+')
            ++b;
        const auto r = std::from_chars(b, e, out);
        if (r.ec == std::errc::result_out_of_range) {
            // Denormal underflow is harmless; anything too large is not.
            double d;
            const auto rd = std::from_chars(b, e, d);
            if (rd.ec == std::errc() && std::fabs(d) < 1.0) {
                out = static_cast<float>(d);
                pos = static_cast<std::size_t>(rd.ptr - s.data());
                return end_of_token();
            }
            return "number out of range: '" + std::string(token_at(b)) + "'";
        }
        if (r.ec != std::errc())
            return "expected a number, found '" + std::string(token_at(b)) + "'";
        if (!std::isfinite(out))
            return "non-finite number: '" + std::string(token_at(b)) + "'";
        pos = static_cast<std::size_t>(r.ptr - s.data());
        return end_of_token();
    }
    /// A decimal integer with an optional sign.
    std::optional<std::string> parse_int(long long& out) {
        const char* b = s.data() + pos;
        const char* e = s.data() + s.size();
        if (b < e && *b == '+')
            ++b;
        const auto r = std::from_chars(b, e, out);
        if (r.ec == std::errc::result_out_of_range)
            return "integer out of range: '" + std::string(token_at(b)) + "'";
        if (r.ec != std::errc())
            return "expected an integer, found '" + std::string(token_at(b)) + "'";
        pos = static_cast<std::size_t>(r.ptr - s.data());
        return std::nullopt;
    }

private:
    std::optional<std::string> end_of_token() const {
        if (pos < s.size() && !is_space(s[pos]) && s[pos] != '#' && s[pos] != '/')
            return "unexpected character '" + std::string(1, s[pos]) + "' after number";
        return std::nullopt;
    }
    std::string_view token_at(const char* b) const {
        const char* e = b;
        const char* end = s.data() + s.size();
        while (e < end && !is_space(*e) && e - b < 32)
            ++e;
        return {b, static_cast<std::size_t>(e - b)};
    }
};

} // namespace tritrace::detail
