#include "user_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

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
    auto tooLarge = [&](double bytes) {
        setProblem(result, path,
                   megabytes(bytes) + ", more than the " + megabytes(static_cast<double>(max_bytes)) +
                       " such a file may have");
        result.text.clear();
    };
    if (static_cast<std::size_t>(info.st_size) > max_bytes) {
        tooLarge(static_cast<double>(info.st_size));
        ::close(fd);
        return result;
    }
    // Read to the end, not to the size fstat gave: the file may grow meanwhile, within the limit.
    result.text.reserve(static_cast<std::size_t>(info.st_size));
    char chunk[65536];
    for (;;) {
        const ssize_t n = ::read(fd, chunk, sizeof chunk);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) {
            setProblem(result, path, std::string("cannot read: ") + std::strerror(errno));
            result.text.clear();
            break;
        }
        if (n == 0) break;
        if (result.text.size() + static_cast<std::size_t>(n) > max_bytes) {
            tooLarge(static_cast<double>(result.text.size() + static_cast<std::size_t>(n)));
            break;
        }
        result.text.append(chunk, static_cast<std::size_t>(n));
    }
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
