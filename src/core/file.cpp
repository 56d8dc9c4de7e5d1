// SPDX-License-Identifier: MIT
// read_file and write_file_atomically on POSIX file descriptors.
#include <tritrace/core/file.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

namespace tritrace {

namespace {
Error errno_error(const std::string& path, const char* what) {
    return Error{path, 0, 0, std::string(what) + ": " + std::strerror(errno)};
}
} // namespace

Expected<LargeVector<char>> read_file(const std::string& path, std::size_t max_bytes) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return errno_error(path, "cannot open");
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
        Error e = errno_error(path, "cannot stat");
        ::close(fd);
        return e;
    }
    if (S_ISDIR(st.st_mode)) {
        ::close(fd);
        return Error{path, 0, 0, "is a directory"};
    }
    if (static_cast<std::size_t>(st.st_size) > max_bytes) {
        ::close(fd);
        return Error{path, 0, 0,
                     "file is " + std::to_string(st.st_size) + " bytes, over the limit of " +
                         std::to_string(max_bytes)};
    }
    // Read straight into a buffer of the file's size (then keep going in case it grew).
    LargeVector<char> data(static_cast<std::size_t>(st.st_size)); // not cleared, huge pages
    std::size_t size = 0;
    for (;;) {
        if (size == data.size()) {
            if (data.size() >= max_bytes) {
                char probe;
                const ssize_t more = ::read(fd, &probe, 1);
                if (more == 0)
                    break;
                ::close(fd);
                return Error{path, 0, 0,
                             "file is over the limit of " + std::to_string(max_bytes) + " bytes"};
            }
            data.resize(std::min(max_bytes, std::max<std::size_t>(2 * data.size(), 1 << 16)));
        }
        const ssize_t n = ::read(fd, data.data() + size, data.size() - size);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            Error e = errno_error(path, "read failed");
            ::close(fd);
            return e;
        }
        if (n == 0)
            break;
        size += static_cast<std::size_t>(n);
    }
    data.resize(size);
    ::close(fd);
    return data;
}

Expected<void> write_file_atomically(const std::string& path, std::span<const std::uint8_t> bytes) {
    std::string tmpl = path + ".tmp.XXXXXX";
    const int fd = ::mkstemp(tmpl.data());
    if (fd < 0)
        return errno_error(path, "cannot create temporary file");
    auto fail = [&](const char* what) {
        Error e = errno_error(path, what);
        ::close(fd);
        ::unlink(tmpl.c_str());
        return e;
    };
    std::size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            return fail("write failed");
        }
        done += static_cast<std::size_t>(n);
    }
    // mkstemp creates 0600; give the result the usual permissions for a new file.
    const mode_t mask = ::umask(0);
    ::umask(mask);
    ::fchmod(fd, 0666 & ~mask);
    if (::fsync(fd) != 0)
        return fail("fsync failed");
    if (::close(fd) != 0) {
        Error e = errno_error(path, "close failed");
        ::unlink(tmpl.c_str());
        return e;
    }
    if (::rename(tmpl.c_str(), path.c_str()) != 0) {
        Error e = errno_error(path, "cannot rename temporary file into place");
        ::unlink(tmpl.c_str());
        return e;
    }
    return {};
}

std::string lower_extension(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& ch : ext)
        ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    return ext;
}

Expected<void> check_output_directory(const std::string& path) {
    std::filesystem::path dir = std::filesystem::path(path).parent_path();
    if (dir.empty())
        dir = ".";
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec))
        return Error{path, 0, 0, "cannot write here: '" + dir.string() + "' is not a directory"};
    return {};
}

} // namespace tritrace
