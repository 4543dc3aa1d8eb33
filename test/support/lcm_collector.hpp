#pragma once

// What the LCM tests share: the URL they talk on, and a collector that keeps every message of one
// type that arrives on a subscription, for the tests to inspect.

#include <lcm/lcm-cpp.hpp>

#include <string>
#include <vector>

namespace maghead::test {

/// LCM's default group with ttl=0; the integration tests run it inside test/netns-run's namespace.
inline constexpr const char* kLcmUrl = "udpm://239.255.76.67:7667?ttl=0";

template <typename Message>
struct Collector {
    void onMessage(const lcm::ReceiveBuffer*, const std::string&, const Message* msg) {
        messages.push_back(*msg);
    }
    std::vector<Message> messages;
};

}  // namespace maghead::test
