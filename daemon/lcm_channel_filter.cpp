#include "lcm_channel_filter.hpp"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>

namespace maghead::daemon {
namespace {

constexpr std::uint32_t kShortMagic = 0x4c433032;  // "LC02": one datagram, channel at byte 8
constexpr std::uint32_t kUdpHeader = 8;
constexpr std::uint32_t kChannelOffset = kUdpHeader + 8;  // after magic and sequence number
constexpr std::uint32_t kIpv4Source = 12;                 // in the IPv4 header (SKF_NET_OFF)

sock_filter statement(std::uint16_t code, std::uint32_t k) {
    return sock_filter{code, 0, 0, k};
}
sock_filter jump(std::uint16_t code, std::uint32_t k, std::uint8_t if_true, std::uint8_t if_false) {
    return sock_filter{code, if_true, if_false, k};
}

}  // namespace

std::vector<sock_filter> lcmChannelFilter(const std::string& channel,
                                          const std::vector<std::uint32_t>& allowed_sources) {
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

    std::vector<sock_filter> program;
    // The source: one of the allowed addresses, or drop. [0] load it; one compare each (a match
    // skips the rest and the drop); drop.
    if (!allowed_sources.empty()) {
        const auto n = static_cast<std::uint8_t>(allowed_sources.size());
        program.push_back(
            statement(BPF_LD | BPF_W | BPF_ABS, static_cast<std::uint32_t>(SKF_NET_OFF) + kIpv4Source));
        for (std::uint8_t i = 0; i < n; ++i)
            program.push_back(
                jump(BPF_JMP | BPF_JEQ | BPF_K, allowed_sources[i], static_cast<std::uint8_t>(n - i), 0));
        program.push_back(statement(BPF_RET | BPF_K, 0));
    }
    // The channel: [0] load magic; [1] LC02? -> compares, else drop (a command is never large
    // enough to come in fragments, LC03); compares (2 each, a mismatch jumps to drop); accept; drop.
    const auto n = static_cast<std::uint8_t>(compares.size());
    program.push_back(statement(BPF_LD | BPF_W | BPF_ABS, kUdpHeader));
    program.push_back(jump(BPF_JMP | BPF_JEQ | BPF_K, kShortMagic, 0, static_cast<std::uint8_t>(2 * n + 1)));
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

std::vector<std::uint32_t> localIpv4Addresses() {
    // A multicast datagram sent on this host where no address of ours fits the route (only
    // loopback, whose address has host scope) carries 0.0.0.0; the kernel refuses that source
    // from any real interface for a group beyond 224.0.0.x, so it can only be ours.
    std::vector<std::uint32_t> addresses{0};
    ifaddrs* list = nullptr;
    if (::getifaddrs(&list) != 0) return addresses;
    for (const ifaddrs* entry = list; entry != nullptr; entry = entry->ifa_next) {
        if (entry->ifa_addr == nullptr || entry->ifa_addr->sa_family != AF_INET) continue;
        const auto* address = reinterpret_cast<const sockaddr_in*>(entry->ifa_addr);
        const std::uint32_t host_order = ntohl(address->sin_addr.s_addr);
        if (std::find(addresses.begin(), addresses.end(), host_order) == addresses.end())
            addresses.push_back(host_order);
    }
    ::freeifaddrs(list);
    return addresses;
}

std::string attachLcmChannelFilter(int fd, const std::string& channel,
                                   const std::vector<std::uint32_t>& allowed_sources) {
    if (allowed_sources.size() > kMaxAllowedSources)
        return "more than " + std::to_string(kMaxAllowedSources) + " addresses to allow";
    std::vector<sock_filter> program = lcmChannelFilter(channel, allowed_sources);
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
