// tools/examples/subscribe_heading.py as a user runs it, against headings published over UDP
// multicast. Built only where LCM's Python binding is importable (see CMakeLists.txt).
#ifdef MAGHEAD_PYTHON_WITH_LCM
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <string>

#include "child_process.hpp"
#include "lcm_collector.hpp"
#include "maghead/heading_t.hpp"

TEST_CASE("the Python example prints each heading message in words", "[tools][python]") {
    using namespace std::chrono_literals;
    const char* const kUrl = maghead::test::kLcmUrl;
    maghead::test::ChildProcess::Options with_types;
    with_types.environment = {std::string("PYTHONPATH=") + MAGHEAD_LCMTYPES_PYTHON_DIR};
    maghead::test::ChildProcess example(
        {MAGHEAD_PYTHON_WITH_LCM, std::string(MAGHEAD_SOURCE_DIR) + "/tools/examples/subscribe_heading.py",
         "--lcm-url", kUrl, "--count", "3"},
        with_types);
    INFO(example.transcript());
    REQUIRE(example.waitForOutput("listening on MAGHEAD_HEADING", 20s));
    lcm::LCM lcm(kUrl);
    for (int k = 0; k < 3; ++k) {
        maghead::heading_t heading{};
        heading.device_time_us = 1'500'000 + 10'000 * k;
        heading.heading_true_deg = 271.5 + k;
        heading.heading_magnetic_deg = 268.25 + k;
        heading.heading_std_deg = 0.5;
        heading.stage = maghead::heading_t::STAGE_HEADING;
        heading.mag_status = k == 2 ? maghead::heading_t::MAG_REJECTED_DIP : maghead::heading_t::MAG_USED;
        REQUIRE(lcm.publish("MAGHEAD_HEADING", &heading) == 0);
    }
    const auto exit_code = example.waitExit(10s);
    INFO(example.transcript());
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 0);
    CHECK(example.out().find("t      1.500 s  heading 271.50 deg true (268.25 magnetic) +- 0.50") !=
          std::string::npos);
    CHECK(example.out().find("t      1.520 s  heading 273.50 deg true (270.25 magnetic)") !=
          std::string::npos);
    CHECK(example.out().find("stage heading  mag rejected: dip") != std::string::npos);
}
#endif
