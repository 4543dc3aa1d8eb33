#include "options.hpp"

#include <cstdlib>
#include <string_view>

#include "calibration_store.hpp"

namespace maghead::daemon {

std::string usage() {
    return "Usage: magheadd [options]\n"
           "Reads a Xsens MTi, estimates heading and publishes it over LCM.\n"
           "\n"
           "  -c, --config FILE        configuration (YAML), e.g. /etc/magheadd/magheadd.yaml\n"
           "      --device DEV         device: /dev/ttyUSB0, tty:PATH, /dev/pts/N, tcp://HOST:PORT,\n"
           "                           file:CAPTURE or lcm:CHANNEL (overrides device.path)\n"
           "      --lcm-url URL        LCM provider (overrides lcm.url)\n"
           "      --channel-prefix P   LCM channel prefix (overrides lcm.channel_prefix)\n"
           "      --calibration-file FILE\n"
           "                           calibration file (overrides calibration.file)\n"
           "      --device-id HEX      the device id of a file: capture or lcm: replay that does not\n"
           "                           carry one (which calibration record applies)\n"
           "      --calibrate          start the hard-iron calibration procedure at once\n"
           "      --fast               replay file: sources as fast as possible\n"
           "      --exit-when-idle S   exit once no sample came for S seconds after the first (the end\n"
           "                           of an lcm-logplayer replay, or of an emulated drive)\n"
           "      --check-config       validate the configuration and exit (0 when valid)\n"
           "      --list-ports         list serial ports and exit\n"
           "  -v, --verbose            log at debug level\n"
           "      --version            print the version and exit\n"
           "  -h, --help               this text\n"
           "Exit codes: 0 done or stopped by SIGINT/SIGTERM, 1 runtime failure, 2 bad command line or "
           "configuration.\n";
}

OptionsResult parseOptions(int argc, const char* const* argv) {
    OptionsResult result;
    Options& options = result.options;
    struct ValueOption {
        std::string_view name;
        std::string_view short_name;
        std::optional<std::string>* target;
    };
    std::optional<std::string> config_path;
    std::optional<std::string> exit_when_idle;
    std::optional<std::string> device_id;
    const ValueOption value_options[] = {
        {"--config", "-c", &config_path},
        {"--device", "", &options.device},
        {"--lcm-url", "", &options.lcm_url},
        {"--calibration-file", "", &options.calibration_file},
        {"--channel-prefix", "", &options.channel_prefix},
        {"--exit-when-idle", "", &exit_when_idle},
        {"--device-id", "", &device_id},
    };
    struct FlagOption {
        std::string_view name;
        std::string_view short_name;
        bool* target;
    };
    const FlagOption flag_options[] = {
        {"--calibrate", "", &options.calibrate},
        {"--fast", "", &options.fast},
        {"--check-config", "", &options.check_config},
        {"--list-ports", "", &options.list_ports},
        {"--verbose", "-v", &options.verbose},
        {"--version", "", &options.version},
        {"--help", "-h", &options.help},
    };
    for (int i = 1; i < argc; ++i) {
        const std::string_view arg = argv[i];
        bool known = false;
        for (const ValueOption& option : value_options) {
            // "--name VALUE", "-n VALUE" or "--name=VALUE".
            if (arg == option.name || (!option.short_name.empty() && arg == option.short_name)) {
                if (i + 1 >= argc) {
                    result.error = std::string(option.name) + " needs a value";
                    return result;
                }
                *option.target = argv[++i];
                known = true;
            } else if (arg.size() > option.name.size() && arg.substr(0, option.name.size()) == option.name &&
                       arg[option.name.size()] == '=') {
                *option.target = std::string(arg.substr(option.name.size() + 1));
                known = true;
            }
        }
        for (const FlagOption& option : flag_options) {
            if (arg == option.name || (!option.short_name.empty() && arg == option.short_name)) {
                *option.target = true;
                known = true;
            }
        }
        if (!known) {
            result.error = "unknown option '" + std::string(arg) + "' (see magheadd --help)";
            return result;
        }
    }
    options.config_path = config_path.value_or("");
    if (exit_when_idle) {
        char* end = nullptr;
        options.exit_when_idle_s = std::strtod(exit_when_idle->c_str(), &end);
        if (end == exit_when_idle->c_str() || *end != '\0' || !(options.exit_when_idle_s > 0.0) ||
            options.exit_when_idle_s > 86400.0) {
            result.error =
                "--exit-when-idle: '" + *exit_when_idle + "' is not a number of seconds in (0, 86400]";
            return result;
        }
    }
    if (device_id) {
        const std::optional<std::uint64_t> id = settings::parseDeviceId(*device_id);
        if (!id || *id == 0) {
            result.error = "--device-id: '" + *device_id + "' is not a device id (hex, e.g. 037003F8)";
            return result;
        }
        options.device_id = *id;
    }
    return result;
}

}  // namespace maghead::daemon
