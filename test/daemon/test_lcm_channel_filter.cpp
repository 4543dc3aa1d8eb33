// The kernel filter that keeps only the command channel on magheadd's LCM socket, run by the
// kernel on real UDP datagrams over loopback.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>
#include <catch2/catch.hpp>

#include <algorithm>
#include <string>
#include <vector>

#include "lcm_channel_filter.hpp"

using namespace maghead::daemon;

namespace {

// An LCM datagram as the udpm provider writes it: magic, sequence number, channel, NUL, payload.
std::string lcmDatagram(const std::string& magic, const std::string& channel,
                        const std::string& payload = "xyz") {
    return magic + std::string("\0\0\0\7", 4) + channel + std::string(1, '\0') + payload;
}

struct LoopbackPair {
    LoopbackPair() {
        receiver = ::socket(AF_INET, SOCK_DGRAM, 0);
        sender = ::socket(AF_INET, SOCK_DGRAM, 0);
        REQUIRE(receiver >= 0);
        REQUIRE(sender >= 0);
        address.sin_family = AF_INET;
        address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        REQUIRE(::bind(receiver, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0);
        socklen_t size = sizeof address;
        REQUIRE(::getsockname(receiver, reinterpret_cast<sockaddr*>(&address), &size) == 0);
    }
    ~LoopbackPair() {
        ::close(receiver);
        ::close(sender);
    }
    // Sends each datagram, then says which arrived (their order kept).
    std::vector<std::string> pass(const std::vector<std::string>& datagrams) const {
        for (const auto& datagram : datagrams)
            REQUIRE(::sendto(sender, datagram.data(), datagram.size(), 0,
                             reinterpret_cast<const sockaddr*>(&address),
                             sizeof address) == static_cast<ssize_t>(datagram.size()));
        std::vector<std::string> arrived;
        pollfd ready{receiver, POLLIN, 0};
        while (::poll(&ready, 1, 200) > 0) {
            char buffer[2048];
            const ssize_t n = ::recv(receiver, buffer, sizeof buffer, 0);
            if (n < 0) break;
            arrived.emplace_back(buffer, static_cast<std::size_t>(n));
        }
        return arrived;
    }
    int receiver = -1, sender = -1;
    sockaddr_in address{};
};

}  // namespace

TEST_CASE("the LCM socket filter passes the command channel, nothing else, no fragment", "[lcm_filter]") {
    for (const std::string channel : {"MAGHEAD_COMMAND", "CAR1_COMMAND", "X", "AB", "ABC"}) {
        INFO("channel " << channel);
        LoopbackPair pair;
        REQUIRE(attachLcmChannelFilter(pair.receiver, channel).empty());
        const std::string wanted = lcmDatagram("LC02", channel);
        const auto arrived = pair.pass({
            lcmDatagram("LC02", "MAGHEAD_HEADING"), wanted,
            lcmDatagram("LC02", channel + "X"),                          // a longer name with the same start
            lcmDatagram("LC02", channel.substr(0, channel.size() - 1)),  // a shorter one
            lcmDatagram("LC01", channel),                                // not an LCM datagram
            "LC03" + std::string(20, '\1'),  // a fragment: no command is that large
            "LC0",                           // too short to hold a header
        });
        REQUIRE(arrived.size() == 1);
        CHECK(arrived[0] == wanted);
    }
}

TEST_CASE("the LCM socket filter takes commands only from the allowed source addresses", "[lcm_filter]") {
    // Every 127/8 address is this host's, so both sides stay on loopback: the filter is told that
    // only 127.0.0.2 is ours, and a sender bound to 127.0.0.1 stands for another host.
    const std::uint32_t ours = 0x7F000002;  // 127.0.0.2, host byte order
    LoopbackPair other;
    REQUIRE(attachLcmChannelFilter(other.receiver, "MAGHEAD_COMMAND", {ours}).empty());
    CHECK(other.pass({lcmDatagram("LC02", "MAGHEAD_COMMAND")}).empty());

    LoopbackPair local;
    sockaddr_in from{};
    from.sin_family = AF_INET;
    from.sin_addr.s_addr = htonl(ours);
    REQUIRE(::bind(local.sender, reinterpret_cast<sockaddr*>(&from), sizeof from) == 0);
    REQUIRE(attachLcmChannelFilter(local.receiver, "MAGHEAD_COMMAND", {0x7F000009, ours}).empty());
    const auto arrived =
        local.pass({lcmDatagram("LC02", "MAGHEAD_COMMAND"), lcmDatagram("LC02", "MAGHEAD_HEADING")});
    REQUIRE(arrived.size() == 1);
    CHECK(arrived[0] == lcmDatagram("LC02", "MAGHEAD_COMMAND"));
}

TEST_CASE("this host's addresses include loopback", "[lcm_filter]") {
    const auto addresses = localIpv4Addresses();
    CHECK(std::find(addresses.begin(), addresses.end(), 0x7F000001u) != addresses.end());
}

TEST_CASE("without the filter every datagram arrives (the test above is not vacuous)", "[lcm_filter]") {
    LoopbackPair pair;
    CHECK(
        pair.pass({lcmDatagram("LC02", "MAGHEAD_HEADING"), lcmDatagram("LC02", "MAGHEAD_COMMAND")}).size() ==
        2);
}

TEST_CASE("the multicast port is read from the LCM URL", "[lcm_filter]") {
    CHECK(lcmMulticastPort("udpm://239.255.76.67:7667?ttl=0") == 7667);
    CHECK(lcmMulticastPort("udpm://239.255.76.67:7700") == 7700);
    CHECK(lcmMulticastPort("udpm://239.255.76.67") == 7667);
    CHECK(lcmMulticastPort("") == 7667);
    CHECK_FALSE(lcmMulticastPort("memq://").has_value());
    CHECK_FALSE(lcmMulticastPort("file:///tmp/log?mode=w").has_value());
}

TEST_CASE("the sockets bound to a port are found", "[lcm_filter]") {
    LoopbackPair pair;
    const auto found = udpSocketsBoundTo(ntohs(pair.address.sin_port));
    REQUIRE(found.size() == 1);
    CHECK(found.front() == pair.receiver);
}
