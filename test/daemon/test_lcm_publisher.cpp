// LcmPublisher counts what it could not publish (status_t.publish_failures) instead of dropping
// it silently.
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <string>

#include "lcm_publisher.hpp"
#include "maghead/calibration_t.hpp"

using namespace maghead::daemon;

TEST_CASE("a message the publisher cannot send is counted", "[lcm-publisher]") {
    lcm::LCM lcm("memq://");
    REQUIRE(lcm.good());
    std::atomic<std::int64_t> failures{0};
    LcmPublisher publisher(lcm, "T_");
    publisher.countFailuresIn(failures);
    maghead::calibration_t report{};
    report.message = "fits";
    CHECK(publisher.publish(publisher.channel("CALIBRATION"), report));
    CHECK(failures == 0);
    report.message = std::string(10000, 'x');  // larger than the publisher's buffer
    CHECK_FALSE(publisher.publish(publisher.channel("CALIBRATION"), report));
    CHECK(failures == 1);
}
