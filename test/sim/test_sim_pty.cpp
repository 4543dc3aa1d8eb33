// maghead-sim on a pseudo-terminal, driven as a host drives a real MTi: open the pty through
// termios, configure the device with our own xbus::DeviceSession, read the stream, unplug.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "xbus/framer.hpp"
#include "xbus/messages.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/session.hpp"

namespace xbus = maghead::xbus;

namespace {

std::int64_t nowUs() {
    return std::chrono::duration_cast<std::chrono::microseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

/// maghead-sim running in the background; the lines it prints on stdout (pty paths) are read
/// one by one. Killed when the test ends.
class SimProcess {
public:
    explicit SimProcess(const std::vector<std::string>& args)
        : process_(maghead::test::binPath("maghead-sim"), args) {}
    /// The next line on its stdout, or "" after timeout_ms.
    std::string readLine(int timeout_ms) {
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
        while (std::chrono::steady_clock::now() < deadline) {
            const std::string out = process_.out();
            if (const auto end = out.find('\n', consumed_); end != std::string::npos) {
                const std::string line = out.substr(consumed_, end - consumed_);
                consumed_ = end + 1;
                return line;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        return "";
    }

private:
    maghead::test::ChildProcess process_;
    std::size_t consumed_ = 0;
};

/// Opens a serial device the way a host does for a pty: termios, raw, 115200 8N1.
int openSerial(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd < 0) return -1;
    termios tio{};
    if (::tcgetattr(fd, &tio) != 0) {
        ::close(fd);
        return -1;
    }
    ::cfmakeraw(&tio);
    ::cfsetispeed(&tio, B115200);
    ::cfsetospeed(&tio, B115200);
    tio.c_cflag |= CLOCAL | CREAD;
    ::tcsetattr(fd, TCSANOW, &tio);
    return fd;
}

xbus::OutputConfiguration configuration() {
    xbus::OutputConfiguration config;
    config.add({xbus::makeDataId(xbus::DataId::PacketCounter), 0xFFFF});
    config.add({xbus::makeDataId(xbus::DataId::SampleTimeFine), 0xFFFF});
    config.add({xbus::makeDataId(xbus::DataId::Acceleration), 100});
    config.add({xbus::makeDataId(xbus::DataId::RateOfTurn), 100});
    config.add({xbus::makeDataId(xbus::DataId::MagneticField), 50});
    return config;
}

struct HostResult {
    bool measuring = false;
    bool line_lost = false;  ///< the pty went away (an unplug)
    std::string failure;
    std::string device_id;
    std::vector<xbus::MtData2> data;
};

/// Runs our host session on the serial fd for duration_s of real time.
HostResult runHost(int fd, double duration_s, bool stop_on_loss) {
    HostResult result;
    xbus::SessionOptions options;
    options.output_configuration = configuration();
    options.reply_timeout_us = 300'000;
    xbus::DeviceSession session(options);
    xbus::Framer framer;
    session.start(nowUs());
    const auto end = nowUs() + static_cast<std::int64_t>(duration_s * 1e6);
    std::uint8_t buffer[4096];
    while (nowUs() < end) {
        if (!session.output().empty()) {
            const auto out = session.output();
            if (::write(fd, out.data(), out.size()) == static_cast<ssize_t>(out.size()))
                session.clearOutput();
        }
        pollfd p{fd, POLLIN, 0};
        ::poll(&p, 1, 20);
        if (p.revents & (POLLHUP | POLLERR)) {
            result.line_lost = true;
            if (stop_on_loss) break;
        }
        const ssize_t got = ::read(fd, buffer, sizeof buffer);
        if (got < 0 && errno == EIO) {
            result.line_lost = true;
            if (stop_on_loss) break;
        }
        if (got > 0) {
            framer.feed({buffer, static_cast<std::size_t>(got)}, [&](const xbus::Frame& frame) {
                session.onFrame(frame, nowUs());
                if (frame.mid == xbus::mid::kMtData2 && session.measuring())
                    result.data.push_back(xbus::decodeMtData2(frame.payload));
            });
        }
        session.onTime(nowUs());
        if (session.failed()) break;
    }
    result.measuring = session.measuring();
    result.failure = session.failure();
    result.device_id = session.identity().device_id_text;
    return result;
}

}  // namespace

TEST_CASE("a host configures maghead-sim through a pty and reads what it asked for", "[sim][pty]") {
    SimProcess sim({"--pty", "--scenario", "calibration", "--hold", "20", "--seed", "5"});
    const std::string path = sim.readLine(5000);
    REQUIRE(path.rfind("/dev/pts/", 0) == 0);
    const int fd = openSerial(path);
    REQUIRE(fd >= 0);
    const HostResult host = runHost(fd, 3.0, false);
    ::close(fd);
    INFO("session failure: " << host.failure);
    REQUIRE(host.measuring);
    CHECK(host.device_id == "037003F8");
    REQUIRE(host.data.size() > 150);  // about 100 Hz for the seconds after configuration
    std::size_t with_mag = 0;
    for (std::size_t i = 0; i < host.data.size(); ++i) {
        const xbus::MtData2& m = host.data[i];
        // Exactly what was configured: no quaternion, no status, magnetometer at 50 Hz.
        REQUIRE(m.acceleration);
        REQUIRE(m.rate_of_turn);
        REQUIRE_FALSE(m.quaternion);
        REQUIRE_FALSE(m.status_word);
        if (m.magnetic_field) ++with_mag;
        // At rest with the x axis up: the accelerometer reads +g on x.
        REQUIRE((*m.acceleration)[0] == Approx(9.80665).margin(0.2));
        if (i > 0)
            REQUIRE(*m.packet_counter == static_cast<std::uint16_t>(*host.data[i - 1].packet_counter + 1));
        if (i > 0) REQUIRE(*m.sample_time_fine == *host.data[i - 1].sample_time_fine + 100);
    }
    CHECK(static_cast<double>(with_mag) == Approx(static_cast<double>(host.data.size()) / 2.0).margin(2));
}

TEST_CASE("an unplug closes the pty, and the host reopens the link and configures again", "[sim][pty]") {
    const std::string link = "/tmp/maghead-sim-test-" + std::to_string(::getpid());
    SimProcess sim({"--pty", "--pty-link", link, "--scenario", "calibration", "--hold", "20", "--unplug-at",
                    "2.5", "--unplug-for", "0.5"});
    const std::string first = sim.readLine(5000);
    REQUIRE(!first.empty());
    int fd = openSerial(link);
    REQUIRE(fd >= 0);
    const HostResult before = runHost(fd, 6.0, true);
    ::close(fd);
    CHECK(before.measuring);
    CHECK(before.line_lost);
    const std::string second = sim.readLine(3000);
    INFO("first pty " << first << ", after the unplug " << second);
    REQUIRE(!second.empty());
    fd = openSerial(link);  // the link follows the device
    REQUIRE(fd >= 0);
    const HostResult after = runHost(fd, 2.0, true);
    ::close(fd);
    ::unlink(link.c_str());
    INFO("session failure: " << after.failure);
    CHECK(after.measuring);
    REQUIRE(after.data.size() > 50);
    CHECK(*after.data.front().sample_time_fine < 3 * 10000);  // the device restarted its clock
}
