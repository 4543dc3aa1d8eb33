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
    CHECK(parse({"-c"}).error == "--config needs a value");
}
