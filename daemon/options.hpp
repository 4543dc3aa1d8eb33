#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace maghead::daemon {

/// magheadd's command line. What it sets overrides the configuration file.
struct Options {
    std::string config_path;                      ///< -c/--config; empty: defaults only
    std::optional<std::string> device;            ///< --device
    std::optional<std::string> lcm_url;           ///< --lcm-url
    std::optional<std::string> calibration_file;  ///< --calibration-file
    std::optional<std::string> channel_prefix;    ///< --channel-prefix
    std::uint64_t device_id = 0;  ///< --device-id: the device a file: or lcm: source comes from (0: unknown)
    bool calibrate = false;       ///< start the calibration procedure at once
    bool fast = false;            ///< file: sources as fast as possible instead of the device clock
    double exit_when_idle_s = 0.0;  ///< exit once no sample came for this long (0: never)
    bool verbose = false;           ///< log at debug level
    bool check_config = false;      ///< validate and exit
    bool list_ports = false;        ///< list serial ports and exit
    bool help = false;
    bool version = false;
};

struct OptionsResult {
    Options options;
    std::string error;  ///< empty when the command line is valid
};

OptionsResult parseOptions(int argc, const char* const* argv);

/// The --help text.
std::string usage();

}  // namespace maghead::daemon
