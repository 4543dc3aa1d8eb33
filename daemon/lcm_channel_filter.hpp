#pragma once

// LCM over UDP multicast hands every message on the bus to every subscriber: magheadd, which
// listens only to <prefix>COMMAND, would receive each IMU and HEADING message it publishes itself
// (looped back to local subscribers), and LCM's receive thread would wake for each. A classic BPF
// socket filter on LCM's receive socket lets the kernel drop everything but the wanted channel
// before anyone wakes. At 400 Hz that is most of the LCM side's cost.

#include <linux/filter.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace maghead::daemon {

/// The filter program for a UDP socket: accepts LCM's small messages ("LC02") on `channel` sent
/// from one of `allowed_sources` (IPv4 addresses, host byte order; empty: from anywhere); drops
/// the rest, fragments of large messages ("LC03") included. Offsets count from the UDP header,
/// as the kernel runs UDP socket filters; the source is read from the IP header (SKF_NET_OFF).
std::vector<sock_filter> lcmChannelFilter(const std::string& channel,
                                          const std::vector<std::uint32_t>& allowed_sources = {});

/// BPF jumps are 8 bits wide: the most addresses one program compares.
inline constexpr std::size_t kMaxAllowedSources = 200;

/// Attaches the filter to `fd`; an error message, empty on success.
std::string attachLcmChannelFilter(int fd, const std::string& channel,
                                   const std::vector<std::uint32_t>& allowed_sources = {});

/// The IPv4 addresses of this host's interfaces (host byte order), loopback and 0.0.0.0 included:
/// whatever this host sends carries one of them as its source. A source address is no proof (a
/// host on the network can forge one); it keeps other hosts' commands out, not an attacker.
std::vector<std::uint32_t> localIpv4Addresses();

/// The multicast port of an LCM URL ("udpm://239.255.76.67:7667?ttl=0" -> 7667; LCM's default
/// 7667 when the URL is empty or names no port); nothing for other providers.
std::optional<int> lcmMulticastPort(const std::string& url);

/// This process's UDP sockets bound to `port`. LCM creates its receive socket at the first
/// subscription: the one that is new after it is LCM's (others may be inherited from a parent).
std::vector<int> udpSocketsBoundTo(int port);

}  // namespace maghead::daemon
