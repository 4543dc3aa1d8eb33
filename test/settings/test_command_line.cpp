// The one command-line parser of magheadd, the tools and the test programs.
#include <catch2/catch.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "command_line.hpp"

namespace {
enum class Speed { kSlow, kFast };
}  // namespace

TEST_CASE("the command line: options with values in both spellings, flags, positionals and clear errors",
          "[settings][command-line]") {
    struct Parsed {
        bool ok = false;
        std::string error;
        bool flag = false;
        std::string text;
        double number = 0.0;
        long whole = 0;
        std::optional<std::uint64_t> id;
        std::optional<Speed> speed;
        std::optional<std::uint64_t> device;
        std::optional<std::string> given_text;
        std::optional<double> given_number;
        std::string mode = "slow";
        std::vector<std::string> rest;
    };
    const auto parse = [](std::vector<std::string> args, std::size_t max_positional = 2) {
        Parsed p;
        maghead::settings::CommandLine options;
        options.flag("--flag", &p.flag);
        options.text("--text", &p.text);
        options.number("--number", &p.number, -1.0, 1.0);
        options.integer("--whole", &p.whole, 1, 10);
        options.hex("--id", &p.id);
        options.deviceId("--device", &p.device);
        options.text("--given-text", &p.given_text);
        options.text("-g", &p.given_text);
        options.number("--given-number", &p.given_number, 0.0, 5.0);
        options.choice("--mode", &p.mode, {"slow", "fast"});
        options.choice(
            "--speed", &p.speed,
            std::vector<std::pair<std::string, Speed>>{{"slow", Speed::kSlow}, {"fast", Speed::kFast}});
        options.positional(&p.rest, max_positional);
        args.insert(args.begin(), "program");
        std::vector<const char*> argv;
        for (const auto& arg : args) argv.push_back(arg.c_str());
        p.ok = options.parse(static_cast<int>(argv.size()), argv.data());
        p.error = options.error();
        return p;
    };
    const Parsed good =
        parse({"--flag", "--text=a b", "--number", "-0.5", "in.bin", "--whole=7", "--id", "0x037003F8", "-"});
    INFO(good.error);
    REQUIRE(good.ok);
    CHECK(good.flag);
    CHECK(good.text == "a b");
    CHECK(good.number == -0.5);
    CHECK(good.whole == 7);
    CHECK(good.id == std::optional<std::uint64_t>(0x037003F8));
    CHECK_FALSE(good.speed.has_value());
    CHECK(good.rest == std::vector<std::string>{"in.bin", "-"});
    CHECK_FALSE(good.given_text.has_value());
    CHECK_FALSE(good.given_number.has_value());
    CHECK(good.mode == "slow");

    const Parsed overrides = parse(
        {"-g", "", "--given-number=5", "--mode", "fast", "--speed=fast", "--id", "0", "--device", "37003f8"});
    INFO(overrides.error);
    REQUIRE(overrides.ok);
    CHECK(overrides.given_text == std::optional<std::string>(""));
    CHECK(overrides.given_number == std::optional<double>(5.0));
    CHECK(overrides.mode == "fast");
    CHECK(overrides.speed == std::optional<Speed>(Speed::kFast));
    CHECK(overrides.id ==
          std::optional<std::uint64_t>(0));  // given, even as 0: the program says what 0 means

    const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
        {{"--bogus"}, "unknown option '--bogus'"},
        {{"--flag=1"}, "--flag takes no value"},
        {{"--text"}, "--text needs a value"},
        {{"--number", "2"}, "--number: 2 is outside [-1, 1]"},
        {{"--number", "x"}, "--number: 'x' is not a number"},
        {{"--whole", "3.5"}, "--whole: '3.5' is not a whole number"},
        {{"--whole", "11"}, "--whole: 11 is outside [1, 10]"},
        {{"--id", "xyz"}, "--id: 'xyz' is not a device id (hex, e.g. 037003F8)"},
        {{"a", "b", "c"}, "unexpected argument 'c'"},
        {{"--given-number", "-1"}, "--given-number: -1 is outside [0, 5]"},
        {{"--mode", "medium"}, "--mode: 'medium' is not one of slow, fast"},
        {{"--speed", "Fast"}, "--speed: 'Fast' is not one of slow, fast"},
        {{"--id", "-1"}, "--id: '-1' is not a device id (hex, e.g. 037003F8)"},
        {{"--device", "0x0"}, "--device: 0 is not a device id (hex, e.g. 037003F8)"},
        {{"-g"}, "-g needs a value"},
    };
    for (const auto& [args, expected] : bad) {
        const Parsed p = parse(args);
        CHECK_FALSE(p.ok);
        CHECK(p.error == expected);
    }
}
