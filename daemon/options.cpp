#include "options.hpp"

#include <string_view>

#include "command_line.hpp"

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
    std::optional<std::uint64_t> device_id;
    settings::CommandLine command_line;
    command_line.text("--config", &options.config_path);
    command_line.text("-c", &options.config_path);
    command_line.text("--device", &options.device);
    command_line.text("--lcm-url", &options.lcm_url);
    command_line.text("--calibration-file", &options.calibration_file);
    command_line.text("--channel-prefix", &options.channel_prefix);
    // Not 0: that is "never", the default.
    command_line.number("--exit-when-idle", &options.exit_when_idle_s, 0.001, 86400.0);
    command_line.deviceId("--device-id", &device_id);
    command_line.flag("--calibrate", &options.calibrate);
    command_line.flag("--fast", &options.fast);
    command_line.flag("--check-config", &options.check_config);
    command_line.flag("--list-ports", &options.list_ports);
    command_line.flag("--verbose", &options.verbose);
    command_line.flag("-v", &options.verbose);
    command_line.versionAndHelp(&options.version, &options.help);
    if (!command_line.parse(argc, argv)) {
        result.error = command_line.error();
        if (result.error.starts_with("unknown option")) result.error += " (see magheadd --help)";
        return result;
    }
    if (device_id) options.device_id = *device_id;
    return result;
}

}  // namespace maghead::daemon
