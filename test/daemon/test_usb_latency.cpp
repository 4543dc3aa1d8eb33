// The FTDI latency timer, on a sysfs tree of the test's own (the real one needs the adapter).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>

#include "usb_latency.hpp"

namespace {

namespace fs = std::filesystem;

struct FakePort {
    explicit FakePort(const std::string& name, const std::string& timer_text) {
        root = fs::temp_directory_path() / ("maghead-sysfs-" + name);
        fs::remove_all(root);
        fs::create_directories(root / "dev");
        fs::create_directories(root / "sys/class/tty" / name / "device");
        device = (root / "dev" / name).string();
        std::ofstream(device) << "";
        timer = (root / "sys/class/tty" / name / "device/latency_timer").string();
        if (!timer_text.empty())
            std::ofstream(timer) << timer_text;
        else
            fs::remove(root / "sys/class/tty" / name / "device");
    }
    ~FakePort() { fs::remove_all(root); }
    std::string sysfs() const { return (root / "sys").string(); }
    std::string read() const {
        std::ifstream in(timer);
        std::string text;
        in >> text;
        return text;
    }
    fs::path root;
    std::string device, timer;
};

}  // namespace

TEST_CASE("an FTDI adapter's 16 ms latency timer is set to 1 ms, and said so", "[daemon][usb]") {
    const FakePort port("ttyUSB7", "16\n");
    // Through a stable name, as udev makes it.
    const std::string link = (port.root / "dev/xsens0").string();
    fs::create_symlink(port.device, link);
    const maghead::daemon::LatencyTimer timer = maghead::daemon::lowerLatencyTimer(link, port.sysfs());
    CHECK(timer.present);
    CHECK(timer.before_ms == 16);
    CHECK(timer.after_ms == 1);
    CHECK(timer.error.empty());
    CHECK(port.read() == "1");
    CHECK_THAT(maghead::daemon::describe(timer, link), Catch::Contains("set from 16 ms to 1 ms"));
}

TEST_CASE("a latency timer at 1 ms, or none, is left alone and nothing is said", "[daemon][usb]") {
    const FakePort fast("ttyUSB8", "1\n");
    const auto already = maghead::daemon::lowerLatencyTimer(fast.device, fast.sysfs());
    CHECK(already.present);
    CHECK(already.after_ms == 1);
    CHECK(maghead::daemon::describe(already, fast.device).empty());
    const FakePort none("ttyACM0", "");
    const auto absent = maghead::daemon::lowerLatencyTimer(none.device, none.sysfs());
    CHECK_FALSE(absent.present);
    CHECK(maghead::daemon::describe(absent, none.device).empty());
    CHECK_FALSE(maghead::daemon::lowerLatencyTimer("/nonexistent/ttyUSB0", none.sysfs()).present);
}

TEST_CASE("a latency timer that cannot be written is reported with the udev rule that can", "[daemon][usb]") {
    // A file even root cannot write, standing in for sysfs without the right to set it:
    // /proc/sys/kernel/ngroups_max (mode 0444, a number above 1).
    const std::string read_only = "/proc/sys/kernel/ngroups_max";
    if (!fs::exists(read_only)) {
        WARN("no " << read_only << " here: the refused write is not tried");
        return;
    }
    const FakePort port("ttyUSB9", "16\n");
    fs::remove(port.timer);
    fs::create_symlink(read_only, port.timer);
    const auto timer = maghead::daemon::lowerLatencyTimer(port.device, port.sysfs());
    CHECK(timer.present);
    CHECK(timer.before_ms > 1);
    CHECK(timer.after_ms == timer.before_ms);
    CHECK_FALSE(timer.error.empty());
    CHECK_THAT(maghead::daemon::describe(timer, port.device),
               Catch::Contains("could not be set to 1 ms") && Catch::Contains("config/99-xsens.rules"));
}
