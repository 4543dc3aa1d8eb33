#pragma once

// Keeps every LCM message of one type that arrives on a subscription, for the tests to inspect.

#include <lcm/lcm-cpp.hpp>

#include <string>
#include <vector>

namespace maghead::test {

template <typename Message>
struct Collector {
    void onMessage(const lcm::ReceiveBuffer*, const std::string&, const Message* msg) {
        messages.push_back(*msg);
    }
    std::vector<Message> messages;
};

}  // namespace maghead::test
