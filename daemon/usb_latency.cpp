#include "usb_latency.hpp"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace maghead::daemon {

LatencyTimer lowerLatencyTimer(const std::string& device_path, const std::string& sysfs_root) {
    LatencyTimer timer;
    std::error_code error;
    const std::filesystem::path device = std::filesystem::canonical(device_path, error);
    if (error) return timer;
    const std::filesystem::path file =
        std::filesystem::path(sysfs_root) / "class/tty" / device.filename() / "device/latency_timer";
    std::ifstream in(file);
    if (!(in >> timer.before_ms)) return timer;
    timer.present = true;
    timer.after_ms = timer.before_ms;
    if (timer.before_ms <= 1) return timer;
    std::ofstream out(file);
    if (!(out << 1 << std::flush)) {
        timer.error = file.string() + ": " + std::strerror(errno != 0 ? errno : EACCES);
        return timer;
    }
    out.close();
    std::ifstream check(file);
    if (!(check >> timer.after_ms) || timer.after_ms != 1) {
        timer.error = file.string() + " did not take 1";
        return timer;
    }
    return timer;
}

std::string describe(const LatencyTimer& timer, const std::string& device_path) {
    if (!timer.present || (timer.before_ms <= 1 && timer.error.empty())) return {};
    if (!timer.error.empty())
        return device_path + ": the USB adapter's latency timer is " + std::to_string(timer.before_ms) +
               " ms (samples arrive in bursts) and could not be set to 1 ms (" + timer.error +
               "); a udev rule can (config/99-xsens.rules)";
    return device_path + ": the USB adapter's latency timer set from " + std::to_string(timer.before_ms) +
           " ms to 1 ms, so that samples are not held back in bursts";
}

}  // namespace maghead::daemon
