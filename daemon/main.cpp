// magheadd: reads a Xsens MTi, estimates heading, publishes it over LCM. See README.md.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <iostream>

#include "byte_source.hpp"
#include "command_key.hpp"
#include "common/revision.hpp"
#include "config.hpp"
#include "daemon.hpp"
#include "options.hpp"
#include "system.hpp"

using namespace maghead::daemon;
namespace settings = maghead::settings;

namespace {

constexpr int kExitUsage = 2;

// The command line overrides the file; the result is validated as a whole.
std::vector<settings::ConfigProblem> applyOverrides(const Options& options, Config& config) {
    std::vector<settings::ConfigProblem> problems;
    if (options.device) config.device.path = *options.device;
    if (options.lcm_url) config.lcm.url = *options.lcm_url;
    if (options.calibration_file) config.calibration.file = *options.calibration_file;
    if (options.channel_prefix) config.lcm.channel_prefix = *options.channel_prefix;
    DeviceSpec spec;
    if (std::string problem = parseDeviceSpec(config.device.path, spec); !problem.empty())
        problems.push_back({options.device ? "--device" : options.config_path, 0,
                            options.device ? "" : "device.path", problem});
    return problems;
}

}  // namespace

int main(int argc, char** argv) {
    const OptionsResult parsed = parseOptions(argc, argv);
    if (!parsed.error.empty()) {
        std::fprintf(stderr, "magheadd: %s\n", parsed.error.c_str());
        return kExitUsage;
    }
    const Options& options = parsed.options;
    if (options.help) {
        std::cout << usage();
        return 0;
    }
    if (options.version) {
        std::cout << maghead::versionLine("magheadd") << "\n";
        return 0;
    }
    if (options.list_ports) {
        const auto ports = listSerialPorts();
        if (ports.empty()) std::cout << "no serial ports found\n";
        for (const auto& port : ports) std::cout << port << "\n";
        return 0;
    }

    settings::ConfigResult loaded =
        options.config_path.empty() ? settings::ConfigResult{} : settings::loadConfig(options.config_path);
    if (loaded.ok()) {
        auto problems = applyOverrides(options, loaded.config);
        loaded.problems.insert(loaded.problems.end(), problems.begin(), problems.end());
    }
    if (!loaded.ok()) {
        for (const auto& problem : loaded.problems)
            std::fprintf(stderr, "magheadd: %s\n", problem.toString().c_str());
        return kExitUsage;
    }
    RunOptions run_options{options.fast, options.calibrate, options.exit_when_idle_s, {}, options.device_id};
    if (const std::string& key_file = loaded.config.lcm.command_key_file; !key_file.empty()) {
        settings::CommandKeyFile key = settings::loadCommandKey(key_file);
        if (!key.error.empty()) {
            std::fprintf(stderr, "magheadd: %s: lcm.command_key_file: %s\n",
                         options.config_path.empty() ? "defaults" : options.config_path.c_str(),
                         key.error.c_str());
            return kExitUsage;
        }
        run_options.command_key = std::move(key.key);
    }
    if (options.check_config) {
        std::printf("%s: valid\n", options.config_path.empty() ? "defaults" : options.config_path.c_str());
        return 0;
    }

    auto logger = spdlog::stderr_color_mt("magheadd");
    spdlog::set_default_logger(logger);
    spdlog::set_level(options.verbose ? spdlog::level::debug
                                      : spdlog::level::from_str(loaded.config.log.level));
    spdlog::info("{} on {}", maghead::versionLine("magheadd"), loaded.config.device.path);

    // Before any thread starts, so that only the main thread takes SIGINT, SIGTERM and SIGHUP.
    blockStopSignals();
    if (!run_options.command_key.empty()) spdlog::info("commands are taken only when signed with the key");
    Daemon daemon(loaded.config, std::move(run_options));
    return daemon.run();
}
