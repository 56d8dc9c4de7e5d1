// SPDX-License-Identifier: MIT
// Error and Expected<T>: how IO boundaries report failure without exceptions.
#pragma once

#include <cstddef>
#include <string>
#include <utility>
#include <variant>

namespace tritrace {

/// A failure at an IO boundary. `line` and `column` are 1-based; 0 means "not applicable"
/// (for example a binary file, or an error about the whole file).
struct Error {
    std::string path;
    std::size_t line = 0;
    std::size_t column = 0;
    std::string message;

    /// "path:line: message" (or "path: message" when there is no line), as the CLI prints it.
    std::string to_string() const {
        std::string s = path;
        if (line > 0) {
            s.push_back(':');
            s.append(std::to_string(line));
        }
        if (!s.empty())
            s.append(": ");
        s.append(message);
        return s;
    }
};

/// Either a value or an Error; a small stand-in for C++23's std::expected.
/// Accessing value() on an error (or error() on a value) is a programming error and throws
/// std::bad_variant_access.
template <typename T>
class Expected {
public:
    Expected(T value)
        : v_(std::in_place_index<0>, std::move(value)) {}
    Expected(Error error)
        : v_(std::in_place_index<1>, std::move(error)) {}

    bool has_value() const noexcept { return v_.index() == 0; }
    explicit operator bool() const noexcept { return has_value(); }

    T& value() & { return std::get<0>(v_); }
    const T& value() const& { return std::get<0>(v_); }
    T&& value() && { return std::get<0>(std::move(v_)); }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }
    T& operator*() & { return value(); }
    const T& operator*() const& { return value(); }

    const Error& error() const& { return std::get<1>(v_); }

private:
    std::variant<T, Error> v_;
};

/// Expected<void>: success or an Error.
template <>
class Expected<void> {
public:
    Expected() = default;
    Expected(Error error)
        : error_(std::move(error))
        , ok_(false) {}
    bool has_value() const noexcept { return ok_; }
    explicit operator bool() const noexcept { return ok_; }
    const Error& error() const& { return error_; }

private:
    Error error_;
    bool ok_ = true;
};

} // namespace tritrace
