#include <catch2/catch.hpp>

#include <vector>

#include "options.hpp"

using maghead::daemon::parseOptions;

namespace {
maghead::daemon::OptionsResult parse(std::vector<const char*> args) {
    args.insert(args.begin(), "magheadd");
    return parseOptions(static_cast<int>(args.size()), args.data());
}
}  // namespace

TEST_CASE("command-line options override and select", "[options]") {
    const auto result =
        parse({"-c", "my.yaml", "--device=/dev/pts/3", "--lcm-url", "memq://", "--fast", "-v"});
    REQUIRE(result.error.empty());
    CHECK(result.options.config_path == "my.yaml");
    CHECK(result.options.device == "/dev/pts/3");
    CHECK(result.options.lcm_url == "memq://");
    CHECK(result.options.fast);
    CHECK(result.options.verbose);
    CHECK_FALSE(result.options.check_config);
    CHECK_FALSE(result.options.calibration_file.has_value());
}

TEST_CASE("bad command lines are named", "[options]") {
    CHECK(parse({"--bogus"}).error == "unknown option '--bogus' (see magheadd --help)");
    CHECK(parse({"--device"}).error == "--device needs a value");
    CHECK(parse({"-c"}).error == "-c needs a value");
    CHECK(parse({"--fast=yes"}).error == "--fast takes no value");
}

TEST_CASE("the option --exit-when-idle takes a number of seconds", "[options]") {
    const auto result = parse({"--device", "lcm:MAGHEAD_IMU", "--exit-when-idle", "2.5"});
    REQUIRE(result.error.empty());
    CHECK(result.options.exit_when_idle_s == 2.5);
    CHECK(parse({}).options.exit_when_idle_s == 0.0);
    for (const char* bad : {"0", "-1", "soon", "2s", "1e9"}) {
        INFO(bad);
        CHECK(parse({"--exit-when-idle", bad}).error.find("--exit-when-idle: ") == 0);
    }
}
