#pragma once

// FTDI USB-serial adapters hold received bytes for up to their latency timer (16 ms by default)
// before sending them to the host, which delivers samples 10 ms apart in bursts. The kernel's
// ftdi_sio driver exposes the timer in sysfs; magheadd sets it to 1 ms when it may, or says how
// to (config/99-xsens.rules does it for Xsens' own adapters).

#include <string>

namespace maghead::daemon {

struct LatencyTimer {
    bool present = false;  ///< the port has a latency timer (an FTDI adapter)
    int before_ms = 0;
    int after_ms = 0;
    std::string error;  ///< why it could not be set (then after_ms == before_ms)
};

/// The latency timer of the USB-serial port behind `device_path` (a symlink such as /dev/xsens0
/// is followed), lowered to 1 ms when larger. `sysfs_root` is "/sys" but for the tests.
LatencyTimer lowerLatencyTimer(const std::string& device_path, const std::string& sysfs_root = "/sys");

/// One log line for what lowerLatencyTimer did; empty when there was nothing to do or say.
std::string describe(const LatencyTimer& timer, const std::string& device_path);

}  // namespace maghead::daemon
