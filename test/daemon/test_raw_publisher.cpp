// RawPublisher's hand encoding is lcm-gen's raw_t: what it sends decodes (through wire::decode)
// to the bytes and fields it was given, and a read longer than MAX_CHUNK goes out in order.
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <cstdint>
#include <vector>

#include "maghead/raw_t.hpp"
#include "raw_publisher.hpp"
#include "wire.hpp"

using namespace maghead::daemon;

namespace {

struct RawCollector {
    std::vector<maghead::raw_t> messages;
    int malformed = 0;
    void onMessage(const lcm::ReceiveBuffer* buffer, const std::string&) {
        maghead::raw_t raw;
        if (maghead::wire::decode(buffer->data, buffer->data_size, raw))
            messages.push_back(std::move(raw));
        else
            ++malformed;
    }
};

}  // namespace

TEST_CASE("RawPublisher sends lcm-gen's raw_t and splits a read longer than MAX_CHUNK", "[raw-publisher]") {
    lcm::LCM lcm("memq://");
    REQUIRE(lcm.good());
    RawCollector collector;
    lcm.subscribe("T_RAW", &RawCollector::onMessage, &collector);
    RawPublisher publisher(lcm, "T_RAW", "/dev/ttyUSB0");

    std::vector<std::uint8_t> read(10000);
    for (std::size_t i = 0; i < read.size(); ++i) read[i] = static_cast<std::uint8_t>(i * 7);
    const RawContext context{1'700'000'000'000'000, 123'456'789, 3, maghead::raw_t::PHASE_MEASURING};
    CHECK(publisher.publish(read, context));
    CHECK(publisher.publish(std::vector<std::uint8_t>{0xFA, 0xFF},
                            RawContext{5, 6, 4, maghead::raw_t::PHASE_SETUP}));
    while (lcm.handleTimeout(0) > 0) {
    }
    CHECK(collector.malformed == 0);
    REQUIRE(collector.messages.size() == 4);  // 4096 + 4096 + 1808, then 2
    std::vector<std::uint8_t> joined;
    for (std::size_t i = 0; i < 3; ++i) {
        const auto& raw = collector.messages[i];
        INFO("message " << i);
        CHECK(raw.sequence == static_cast<std::int64_t>(i));
        CHECK(raw.utime == context.utime);
        CHECK(raw.arrival_steady_us == context.arrival_steady_us);
        CHECK(raw.link_opens == 3);
        CHECK(raw.phase == maghead::raw_t::PHASE_MEASURING);
        CHECK(raw.device == "/dev/ttyUSB0");
        CHECK(raw.length == (i < 2 ? maghead::raw_t::MAX_CHUNK : 10000 - 2 * maghead::raw_t::MAX_CHUNK));
        joined.insert(joined.end(), raw.data.begin(), raw.data.end());
    }
    CHECK(joined == read);
    const auto& last = collector.messages[3];
    CHECK(last.sequence == 3);
    CHECK(last.phase == maghead::raw_t::PHASE_SETUP);
    CHECK(last.link_opens == 4);
    CHECK(last.data == std::vector<std::uint8_t>{0xFA, 0xFF});
}
