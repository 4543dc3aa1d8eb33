#include "user_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace maghead::settings {
namespace {

std::string kindOf(mode_t mode) {
    if (S_ISDIR(mode)) return "a directory";
    if (S_ISFIFO(mode)) return "a FIFO";
    if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device";
    if (S_ISSOCK(mode)) return "a socket";
    return "not a regular file";
}

std::string megabytes(double bytes) {
    char text[32];
    std::snprintf(text, sizeof text, "%.1f MB", bytes / 1e6);
    return text;
}

void setProblem(UserFile& result, const std::string& path, std::string problem) {
    result.problem = std::move(problem);
    result.error = path + ": " + result.problem;
}

// Opens `path` for reading without blocking (a FIFO with no writer would wait forever otherwise)
// and checks that it is a regular file; -1 and `error` when not.
int openRegular(const std::string& path, struct stat& info, UserFile& result) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd < 0) {
        result.missing = errno == ENOENT;
        setProblem(result, path, result.missing ? "no such file" : std::strerror(errno));
        return -1;
    }
    if (::fstat(fd, &info) != 0 || !S_ISREG(info.st_mode)) {
        setProblem(result, path, kindOf(info.st_mode) + ", not a file");
        ::close(fd);
        return -1;
    }
    return fd;
}

}  // namespace

UserFile readUserFile(const std::string& path, std::size_t max_bytes) {
    UserFile result;
    struct stat info {};
    const int fd = openRegular(path, info, result);
    if (fd < 0) return result;
    if (static_cast<std::size_t>(info.st_size) > max_bytes) {
        setProblem(result, path,
                   megabytes(static_cast<double>(info.st_size)) + ", more than the " +
                       megabytes(static_cast<double>(max_bytes)) + " such a file may have");
        ::close(fd);
        return result;
    }
    result.text.resize(static_cast<std::size_t>(info.st_size));
    std::size_t got = 0;
    for (;;) {
        if (got == result.text.size()) {
            // The file may have grown since fstat: read on, within the limit.
            if (got >= max_bytes) break;
            result.text.resize(std::min(max_bytes, got + 4096));
        }
        const ssize_t n = ::read(fd, result.text.data() + got, result.text.size() - got);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) {
            setProblem(result, path, std::string("cannot read: ") + std::strerror(errno));
            result.text.clear();
            break;
        }
        if (n == 0) break;
        got += static_cast<std::size_t>(n);
    }
    if (result.error.empty()) result.text.resize(got);
    ::close(fd);
    return result;
}

std::string checkUserFile(const std::string& path) {
    UserFile result;
    struct stat info {};
    const int fd = openRegular(path, info, result);
    if (fd >= 0) ::close(fd);
    return result.error;
}

}  // namespace maghead::settings
