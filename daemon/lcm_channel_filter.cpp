#include "lcm_channel_filter.hpp"

#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <cerrno>
#include <cstdint>
#include <cstring>

namespace maghead::daemon {
namespace {

constexpr std::uint32_t kShortMagic = 0x4c433032;     // "LC02": one datagram, channel at byte 8
constexpr std::uint32_t kFragmentMagic = 0x4c433033;  // "LC03": a fragment of a large message
constexpr std::uint32_t kUdpHeader = 8;
constexpr std::uint32_t kChannelOffset = kUdpHeader + 8;  // after magic and sequence number

sock_filter statement(std::uint16_t code, std::uint32_t k) {
    return sock_filter{code, 0, 0, k};
}
sock_filter jump(std::uint16_t code, std::uint32_t k, std::uint8_t if_true, std::uint8_t if_false) {
    return sock_filter{code, if_true, if_false, k};
}

}  // namespace

std::vector<sock_filter> lcmChannelFilter(const std::string& channel) {
    // The bytes to match: the channel's name and its terminating NUL, in big-endian words
    // (BPF loads are big-endian), then halfwords and a byte for the rest.
    std::string wanted = channel;
    wanted.push_back('\0');
    struct Compare {
        std::uint16_t size;  // BPF_W, BPF_H or BPF_B
        std::uint32_t offset, value;
    };
    std::vector<Compare> compares;
    for (std::size_t at = 0; at < wanted.size();) {
        const std::size_t left = wanted.size() - at;
        const std::size_t width = left >= 4 ? 4 : left >= 2 ? 2 : 1;
        std::uint32_t value = 0;
        for (std::size_t i = 0; i < width; ++i)
            value = (value << 8) | static_cast<std::uint8_t>(wanted[at + i]);
        compares.push_back({static_cast<std::uint16_t>(width == 4   ? BPF_W
                                                       : width == 2 ? BPF_H
                                                                    : BPF_B),
                            kChannelOffset + static_cast<std::uint32_t>(at), value});
        at += width;
    }

    // Layout: [0] load magic; [1] LC02? -> compares; [2] LC03? -> accept : drop;
    // compares (2 each, a mismatch jumps to drop); accept; drop.
    const auto n = static_cast<std::uint8_t>(compares.size());
    std::vector<sock_filter> program;
    program.push_back(statement(BPF_LD | BPF_W | BPF_ABS, kUdpHeader));
    program.push_back(jump(BPF_JMP | BPF_JEQ | BPF_K, kShortMagic, 1, 0));
    // Not LC02: accept if LC03 (skip to accept past the compares), else drop.
    program.push_back(jump(BPF_JMP | BPF_JEQ | BPF_K, kFragmentMagic, static_cast<std::uint8_t>(2 * n),
                           static_cast<std::uint8_t>(2 * n + 1)));
    for (std::uint8_t i = 0; i < n; ++i) {
        const Compare& compare = compares[i];
        program.push_back(
            statement(static_cast<std::uint16_t>(BPF_LD | compare.size | BPF_ABS), compare.offset));
        // On a mismatch, skip the remaining compares and the accept: land on drop.
        const auto to_drop = static_cast<std::uint8_t>(2 * (n - i - 1) + 1);
        program.push_back(jump(BPF_JMP | BPF_JEQ | BPF_K, compare.value, 0, to_drop));
    }
    program.push_back(statement(BPF_RET | BPF_K, 0xFFFFFFFFu));  // accept the whole datagram
    program.push_back(statement(BPF_RET | BPF_K, 0));            // drop
    return program;
}

std::string attachLcmChannelFilter(int fd, const std::string& channel) {
    std::vector<sock_filter> program = lcmChannelFilter(channel);
    const sock_fprog filter{static_cast<unsigned short>(program.size()), program.data()};
    if (::setsockopt(fd, SOL_SOCKET, SO_ATTACH_FILTER, &filter, sizeof filter) != 0)
        return std::string("SO_ATTACH_FILTER: ") + std::strerror(errno);
    return {};
}

std::optional<int> lcmMulticastPort(const std::string& url) {
    constexpr int kLcmDefaultPort = 7667;
    if (url.empty()) return kLcmDefaultPort;  // LCM's default provider is udpm
    const std::string scheme = "udpm://";
    if (url.compare(0, scheme.size(), scheme) != 0) return std::nullopt;
    const std::string address = url.substr(scheme.size(), url.find('?') - scheme.size());
    const auto colon = address.rfind(':');
    if (colon == std::string::npos) return kLcmDefaultPort;
    try {
        return std::stoi(address.substr(colon + 1));
    } catch (const std::exception&) {
        return std::nullopt;
    }
}

std::vector<int> udpSocketsBoundTo(int port) {
    std::vector<int> sockets;
    rlimit limit{};
    const int max_fd = ::getrlimit(RLIMIT_NOFILE, &limit) == 0 && limit.rlim_cur < 65536
                           ? static_cast<int>(limit.rlim_cur)
                           : 1024;
    for (int fd = 0; fd < max_fd; ++fd) {
        struct stat info {};
        if (::fstat(fd, &info) != 0 || !S_ISSOCK(info.st_mode)) continue;
        int type = 0;
        socklen_t type_size = sizeof type;
        if (::getsockopt(fd, SOL_SOCKET, SO_TYPE, &type, &type_size) != 0 || type != SOCK_DGRAM) continue;
        sockaddr_in bound{};
        socklen_t bound_size = sizeof bound;
        if (::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &bound_size) != 0 ||
            bound.sin_family != AF_INET)
            continue;
        if (ntohs(bound.sin_port) == port) sockets.push_back(fd);
    }
    return sockets;
}

}  // namespace maghead::daemon
