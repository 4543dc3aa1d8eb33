#pragma once

// LCM over UDP multicast hands every message on the bus to every subscriber: magheadd, which
// listens only to <prefix>COMMAND, would receive each IMU and HEADING message it publishes itself
// (looped back to local subscribers), and LCM's receive thread would wake for each. A classic BPF
// socket filter on LCM's receive socket lets the kernel drop everything but the wanted channel
// before anyone wakes. At 400 Hz that is most of the LCM side's cost.

#include <linux/filter.h>

#include <optional>
#include <string>
#include <vector>

namespace maghead::daemon {

/// The filter program for a UDP socket: accepts LCM's small messages ("LC02") on `channel`, and
/// every fragment of a large one ("LC03", whose channel is only in the first fragment); drops the
/// rest. Offsets count from the UDP header, as the kernel runs UDP socket filters.
std::vector<sock_filter> lcmChannelFilter(const std::string& channel);

/// Attaches the filter to `fd`; an error message, empty on success.
std::string attachLcmChannelFilter(int fd, const std::string& channel);

/// The multicast port of an LCM URL ("udpm://239.255.76.67:7667?ttl=0" -> 7667; LCM's default
/// 7667 when the URL is empty or names no port); nothing for other providers.
std::optional<int> lcmMulticastPort(const std::string& url);

/// This process's UDP sockets bound to `port`. LCM creates its receive socket at the first
/// subscription: the one that is new after it is LCM's (others may be inherited from a parent).
std::vector<int> udpSocketsBoundTo(int port);

}  // namespace maghead::daemon
