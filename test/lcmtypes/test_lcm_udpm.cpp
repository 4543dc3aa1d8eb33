// LCM over real UDP multicast, inside the private network namespace that test/netns-run makes:
// the transport the daemon and its subscribers use on a vehicle.
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <optional>
#include <string>

#include "maghead/heading_t.hpp"

namespace {
constexpr const char* kLoopbackMulticastUrl = "udpm://239.255.76.67:7667?ttl=0";

struct HeadingReceiver {
    void onMessage(const lcm::ReceiveBuffer*, const std::string&, const maghead::heading_t* msg) {
        received = *msg;
    }
    std::optional<maghead::heading_t> received;
};
}  // namespace

TEST_CASE("heading_t crosses UDP multicast between two LCM instances", "[lcmtypes][udpm]") {
    lcm::LCM publisher(kLoopbackMulticastUrl);
    lcm::LCM subscriber(kLoopbackMulticastUrl);
    REQUIRE(publisher.good());
    REQUIRE(subscriber.good());
    HeadingReceiver receiver;
    subscriber.subscribe("MAGHEAD_HEADING", &HeadingReceiver::onMessage, &receiver);

    maghead::heading_t sent{};
    sent.utime = 1'765'000'000'000'001;
    sent.heading_true_deg = 123.25;
    sent.mag_status = maghead::heading_t::MAG_USED;
    // Bounded: a handful of tries, each waiting at most 200 ms.
    for (int attempt = 0; attempt < 10 && !receiver.received; ++attempt) {
        REQUIRE(publisher.publish("MAGHEAD_HEADING", &sent) == 0);
        subscriber.handleTimeout(200);
    }
    REQUIRE(receiver.received.has_value());
    CHECK(receiver.received->utime == sent.utime);
    CHECK(receiver.received->heading_true_deg == sent.heading_true_deg);
}
