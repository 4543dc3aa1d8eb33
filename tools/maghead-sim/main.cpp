// maghead-sim: an MTi-G710 with ground truth. The model and the device's protocol live in
// core/sim (I/O-free); this file does the files, the pseudo-terminals and the timing.
#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "command_line.hpp"
#include "common/angles.hpp"
#include "common/revision.hpp"
#include "common/rotation.hpp"
#include "sim/csv.hpp"
#include "sim/device.hpp"
#include "sim/simulator.hpp"

namespace {

using namespace maghead::sim;

const char kUsage[] = R"(Usage: maghead-sim [options]

Simulates an Xsens MTi-G710 (and the truth) and streams Xbus MTData2 as the device does.

Output (one of; default stdout):
  --out FILE            write the byte stream to FILE (the device starts streaming at once)
  --pty                 create a pseudo-terminal, print its path on stdout, and act as the
                        device on it (WakeUp, acks, configuration, then streaming)
  --pty-link PATH       with --pty: also keep a symlink PATH to it (follows an unplug,
                        removed at the end)
  --out2 FILE           two-imu: the second IMU's stream (default FILE.imu2; with --pty a
                        second pty is created and printed on the next line)
  --truth FILE          truth CSV (t_s, device_time_us, host_time_us, heading_deg, q_nb, ...)
  --csv FILE            the CSV interchange format of data/README.md (mag in uT)
  --phases FILE         the scenario's phases: phase (the truth's index), name, start_s, end_s
  --fast                as fast as possible (default: real time). With --pty, the scenario
                        advances as fast as the reader takes the data while it is measuring
  --speed X             X times real time (default 1), paced: a fast-forward a host keeps up with
Scenario:
  --scenario NAME       calibration | vehicle | parked | two-imu | car-park (default vehicle);
                        car-park: two circles to the left, two to the right, then the drive
  --seed N              (default 1)
  --rate HZ             inertial rate, 1..400, dividing 10000 (default 100)
  --mag-rate HZ         magnetometer rate, <= 100 (default 100)
  --hold S              calibration hold, and parked time at each heading (default 120)
  --random-poses N      calibration: N arbitrary static poses instead of x, y, z up
  --follow              calibration: a person doing as told: lies with z up, then takes each
                        pose named by a line on stdin ("x up", "y down", ...; "end" or EOF
                        ends), turning there in 8 s and holding it (--hold s at most); says
                        "maghead-sim: holding x up from T s" on stderr as each hold starts
  --tremor              calibration: hand tremor during holds and moves
  --with-calibration    vehicle/two-imu: the calibration holds first, then mount and drive
  --slopes              vehicle: road grades up to +-3 deg
  --harsh               vehicle: braking and acceleration up to 0.8 g, grades up to 15 %,
                        a 3 g pothole every 100 m of cruise
  --reverse-first-s S   vehicle: reverse out of the parking space first: back out turning by
                        90 deg, reverse S s straight at 5 m/s, stop, then drive forward
  --car-iron            the car's own iron, fixed in the vehicle and present only in it: a
                        hard iron of 0.05 to 0.2 of the field, a soft iron up to 10 % off
                        identity, and a field that follows the drive current (from the seed)
  --mount-yaw DEG       the IMU turned by DEG about the vehicle's vertical (clockwise seen from
                        above) from the configured mounting: its heading is the vehicle's + DEG,
                        the misalignment (GNSS course minus the IMU's heading) -DEG
  --disturbance F       peak power-line disturbance as a fraction of the field (default 0.25)
  --hard-iron X,Y,Z     first IMU's hard iron in nT, sensor frame
  --hard-iron2 X,Y,Z    second IMU's hard iron in nT
  --mag-unit NT         nT per Xsens arbitrary unit (default 50000)
  --lat DEG --lon DEG --alt M --year Y   place and date for WMM2025 (default Harbin, 2026.0)
  --orientation-error DEG   yaw error (std) of the device's own orientation (default 0.8)
  --ideal               no noise, no biases, no hard iron
Misbehaviour (for tests of the host):
  --drop-rate P         lose each byte sent with probability P
  --flip-rate P         flip one bit of each byte sent with probability P
  --stall-at S --stall-for S     go silent at device time S for a while
  --unplug-at S --unplug-for S   close the pty at S, reopen it (a new path) later; to a
                        file: nothing is written meanwhile, then the device powers up again
  --stream-during-config S       keep streaming S seconds after GoToConfig before the ack
  --refuse-config       answer SetOutputConfiguration with an error
Transport and clock:
  --usb-latency-ms N    with --pty, real time: hold the bytes and deliver them all at once
                        every N ms of host time, as a USB-serial adapter's latency timer does
  --clock-drift-ppm P   the device's clock runs P ppm fast (< 0: slow) against the host's
  --version             print the version and exit
  --help                this text
)";

[[noreturn]] void die(const std::string& message) {
    std::fprintf(stderr, "maghead-sim: %s\n", message.c_str());
    std::exit(2);
}

Eigen::Vector3d parseVector(const std::string& option, const std::string& text) {
    Eigen::Vector3d v;
    char tail = 0;
    if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &v.x(), &v.y(), &v.z(), &tail) != 3 || !v.allFinite())
        die(option + ": expected X,Y,Z, got '" + text + "'");
    return v;
}

struct Options {
    SimParams sim;
    DeviceParams device;
    std::string out_path, out2_path, truth_path, csv_path, phases_path, pty_link;
    bool pty = false;
    bool fast = false;
    double speed = 1.0;  // device time per real time, when not fast
    double usb_latency_ms = 0.0;
    double clock_drift_ppm = 0.0;
};

Options parse(int argc, char** argv) {
    Options o;
    bool ideal = false, tremor = false, harsh = false, version = false, help = false;
    std::string scenario;
    std::optional<std::string> hard_iron[2];
    std::optional<double> hold_s, orientation_error_deg, mount_yaw_deg;
    long seed = static_cast<long>(o.sim.seed), rate_hz = o.sim.rate_hz, mag_rate_hz = o.sim.mag_rate_hz;
    long random_poses = o.sim.calibration.random_pose_count;
    auto& misbehaviour = o.device.misbehaviour;
    maghead::settings::CommandLine command_line;
    command_line.text("--out", &o.out_path);
    command_line.text("--out2", &o.out2_path);
    command_line.flag("--pty", &o.pty);
    command_line.text("--pty-link", &o.pty_link);
    command_line.text("--truth", &o.truth_path);
    command_line.text("--csv", &o.csv_path);
    command_line.text("--phases", &o.phases_path);
    command_line.flag("--fast", &o.fast);
    command_line.number("--speed", &o.speed, 0.001, 1000.0);
    command_line.text("--scenario", &scenario);
    command_line.integer("--seed", &seed, 0, 1'000'000'000);
    command_line.integer("--rate", &rate_hz, 1, 400);
    command_line.integer("--mag-rate", &mag_rate_hz, 1, 100);
    command_line.number("--hold", &hold_s, 0.0, 1e6);
    command_line.integer("--random-poses", &random_poses, 0, 1000);
    command_line.flag("--follow", &o.sim.calibration.follow);
    command_line.flag("--tremor", &tremor);
    command_line.flag("--with-calibration", &o.sim.vehicle.with_calibration);
    command_line.flag("--slopes", &o.sim.vehicle.slopes);
    command_line.flag("--harsh", &harsh);
    command_line.number("--reverse-first-s", &o.sim.vehicle.reverse_s, 0.0, 600.0);
    command_line.flag("--car-iron", &o.sim.car_iron.enabled);
    command_line.number("--mount-yaw", &mount_yaw_deg, -180.0, 180.0);
    command_line.number("--disturbance", &o.sim.vehicle.disturbance_strength, 0.0, 10.0);
    command_line.text("--hard-iron", &hard_iron[0]);
    command_line.text("--hard-iron2", &hard_iron[1]);
    command_line.number("--mag-unit", &o.sim.mag_unit_nT, 1e-6, 1e9);
    command_line.number("--lat", &o.sim.latitude_deg, -90.0, 90.0);
    command_line.number("--lon", &o.sim.longitude_deg, -180.0, 180.0);
    command_line.number("--alt", &o.sim.altitude_m, -1e4, 1e5);
    command_line.number("--year", &o.sim.decimal_year, 1900.0, 2100.0);
    command_line.number("--orientation-error", &orientation_error_deg, 0.0, 180.0);
    command_line.flag("--ideal", &ideal);
    command_line.number("--drop-rate", &misbehaviour.drop_byte_probability, 0.0, 1.0);
    command_line.number("--flip-rate", &misbehaviour.flip_bit_probability, 0.0, 1.0);
    command_line.number("--stall-at", &misbehaviour.stall_at_s, 0.0, 1e9);
    command_line.number("--stall-for", &misbehaviour.stall_s, 0.0, 1e9);
    command_line.number("--unplug-at", &misbehaviour.unplug_at_s, 0.0, 1e9);
    command_line.number("--unplug-for", &misbehaviour.unplug_s, 0.0, 1e9);
    command_line.number("--stream-during-config", &misbehaviour.stream_during_config_s, 0.0, 1e9);
    command_line.flag("--refuse-config", &misbehaviour.refuse_output_configuration);
    command_line.number("--usb-latency-ms", &o.usb_latency_ms, 0.001, 1000.0);
    command_line.number("--clock-drift-ppm", &o.clock_drift_ppm, -10'000.0, 10'000.0);
    command_line.versionAndHelp(&version, &help);
    if (!command_line.parse(argc, argv)) die(command_line.error() + " (see --help)");
    if (help) {
        std::fputs(kUsage, stdout);
        std::exit(0);
    }
    if (version) {
        std::puts(maghead::versionLine("maghead-sim").c_str());
        std::exit(0);
    }
    if (!scenario.empty()) {
        try {
            o.sim.scenario = parseScenario(scenario);
        } catch (const std::invalid_argument& e) {
            die(e.what());
        }
    }
    o.sim.seed = static_cast<std::uint64_t>(seed);
    o.sim.rate_hz = static_cast<int>(rate_hz);
    o.sim.mag_rate_hz = static_cast<int>(mag_rate_hz);
    o.sim.calibration.random_pose_count = static_cast<int>(random_poses);
    if (hold_s) o.sim.calibration.hold_s = o.sim.parked.hold_s = *hold_s;
    if (tremor) o.sim.calibration.withTremor();
    if (harsh) o.sim.vehicle.withHarshDriving();
    if (mount_yaw_deg)
        for (auto& imu : o.sim.imu)
            imu.R_bs = maghead::rotationAboutDown(maghead::degToRad(*mount_yaw_deg)) * imu.R_bs;
    if (ideal) o.sim.imu[0] = o.sim.imu[1] = ImuErrorParams::ideal();
    if (o.sim.calibration.follow) {
        if (o.sim.scenario != Scenario::calibration) die("--follow needs --scenario calibration");
        o.sim.calibration.up_axes = {Eigen::Vector3d::UnitZ()};  // lying on the table
    }
    for (int k = 0; k < 2; ++k)
        if (hard_iron[k])
            o.sim.imu[k].hard_iron_nT = parseVector(k == 0 ? "--hard-iron" : "--hard-iron2", *hard_iron[k]);
    if (orientation_error_deg)
        o.sim.device_orientation.yaw_std_rad = maghead::degToRad(*orientation_error_deg);
    if (o.pty && !o.out_path.empty()) die("--pty and --out exclude each other");
    if (!o.pty_link.empty() && !o.pty) die("--pty-link needs --pty");
    if (o.usb_latency_ms > 0.0 && (!o.pty || o.fast))
        die("--usb-latency-ms needs --pty in real time (no --fast)");
    // A file or stdout is a capture of a configured device: streaming from the first sample.
    o.device.power_up_in_measurement = !o.pty;
    return o;
}

/// Where one device's bytes go: a file, stdout, or a pty whose other side is the host.
class Port {
public:
    static Port file(const std::string& path) {
        Port port;
        port.fd_ = path == "-" ? STDOUT_FILENO : ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (port.fd_ < 0) die("cannot write " + path + ": " + std::strerror(errno));
        return port;
    }
    static Port pty(const std::string& link) {
        Port port;
        port.is_pty_ = true;
        port.link_ = link;
        port.openPty();
        return port;
    }
    Port(Port&& other) noexcept { *this = std::move(other); }
    Port& operator=(Port&& other) noexcept {
        std::swap(fd_, other.fd_);
        std::swap(slave_fd_, other.slave_fd_);
        std::swap(is_pty_, other.is_pty_);
        std::swap(path_, other.path_);
        std::swap(link_, other.link_);
        return *this;
    }
    ~Port() { close(); }

    const std::string& path() const { return path_; }
    bool isPty() const { return is_pty_; }
    bool open() const { return fd_ >= 0; }

    /// What the host has sent (pty only), without waiting.
    std::size_t read(std::uint8_t* buffer, std::size_t size) {
        if (!is_pty_ || fd_ < 0) return 0;
        const ssize_t got = ::read(fd_, buffer, size);
        return got > 0 ? static_cast<std::size_t>(got) : 0;
    }
    /// Sends bytes. A pty nobody reads fills up: then, like a serial line, the rest is lost
    /// (returns false), unless `wait` (fast mode), which waits for the reader.
    bool write(std::span<const std::uint8_t> bytes, bool wait) {
        std::size_t done = 0;
        while (done < bytes.size() && fd_ >= 0) {
            const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
            if (n > 0) {
                done += static_cast<std::size_t>(n);
                continue;
            }
            if (n < 0 && errno == EINTR) continue;
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK) && wait) {
                pollfd p{fd_, POLLOUT, 0};
                ::poll(&p, 1, 100);
                continue;
            }
            if (n < 0 && !(errno == EAGAIN || errno == EWOULDBLOCK) && !is_pty_)
                die(std::string("write failed: ") + std::strerror(errno));
            return false;
        }
        return true;
    }
    /// An unplug, or the end: the host sees the line go away, and the link with it (as udev
    /// removes /dev/serial/by-id/...). Left behind, it would lead the host to whichever pty
    /// the kernel numbers alike next, another program's.
    void close() {
        if (is_pty_ && fd_ >= 0 && !link_.empty()) {
            char target[256];
            const ssize_t n = ::readlink(link_.c_str(), target, sizeof target - 1);
            if (n > 0 && std::string(target, static_cast<std::size_t>(n)) == path_) ::unlink(link_.c_str());
        }
        if (fd_ >= 0 && fd_ != STDOUT_FILENO) ::close(fd_);
        if (slave_fd_ >= 0) ::close(slave_fd_);
        fd_ = slave_fd_ = -1;
    }
    /// The device is plugged in again: a new pty (the kernel picks a new path; the link follows).
    void reopen() {
        close();
        openPty();
    }

private:
    Port() = default;

    void openPty() {
        fd_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
        if (fd_ < 0 || ::grantpt(fd_) != 0 || ::unlockpt(fd_) != 0)
            die(std::string("cannot create a pty: ") + std::strerror(errno));
        path_ = ::ptsname(fd_);
        // Hold the slave open ourselves: raw mode sticks, and the pty lives while clients come
        // and go, as a serial port does.
        slave_fd_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY);
        if (slave_fd_ < 0) die("cannot open " + path_ + ": " + std::strerror(errno));
        termios tio{};
        if (::tcgetattr(slave_fd_, &tio) != 0) die("tcgetattr " + path_ + ": " + std::strerror(errno));
        ::cfmakeraw(&tio);
        ::cfsetispeed(&tio, B115200);
        ::cfsetospeed(&tio, B115200);
        if (::tcsetattr(slave_fd_, TCSANOW, &tio) != 0)
            die("tcsetattr " + path_ + ": " + std::strerror(errno));
        if (!link_.empty()) {
            const std::string temporary = link_ + ".new";
            ::unlink(temporary.c_str());
            if (::symlink(path_.c_str(), temporary.c_str()) != 0 ||
                ::rename(temporary.c_str(), link_.c_str()) != 0)
                die("cannot link " + link_ + " to " + path_ + ": " + std::strerror(errno));
        }
    }

    int fd_ = -1;
    int slave_fd_ = -1;
    bool is_pty_ = false;
    std::string path_;
    std::string link_;
};

/// --follow: the poses a person is told, one a line on stdin, read without waiting.
class PoseRequests {
public:
    enum class Kind { none, pose, end };
    struct Request {
        Kind kind = Kind::none;
        Eigen::Vector3d up_axis = Eigen::Vector3d::Zero();
    };

    /// The next complete request, if one has come.
    Request poll() {
        if (!ended_) {
            pollfd p{STDIN_FILENO, POLLIN, 0};
            if (::poll(&p, 1, 0) > 0) {
                char chunk[256];
                const ssize_t got = ::read(STDIN_FILENO, chunk, sizeof chunk);
                if (got > 0) pending_.append(chunk, static_cast<std::size_t>(got));
                if (got == 0) ended_ = true;
            }
        }
        const std::size_t newline = pending_.find('\n');
        if (newline == std::string::npos) return {ended_ ? Kind::end : Kind::none, {}};
        const std::string line = pending_.substr(0, newline);
        pending_.erase(0, newline + 1);
        return parse(line);
    }

private:
    static Request parse(const std::string& line) {
        if (line == "end") return {Kind::end, {}};
        const char axes[] = {'x', 'y', 'z'};
        for (int axis = 0; axis < 3; ++axis) {
            const std::string name(1, axes[axis]);
            if (line == name + " up") return {Kind::pose, Eigen::Vector3d::Unit(axis)};
            if (line == name + " down") return {Kind::pose, -Eigen::Vector3d::Unit(axis)};
        }
        std::fprintf(stderr, "maghead-sim: --follow: '%s' is no pose (x|y|z up|down, or end)\n",
                     line.c_str());
        return {Kind::none, {}};
    }

    std::string pending_;
    bool ended_ = false;
};

// A device sends when its clock says, not when the host's scheduler wakes it (tens of us late on
// a virtual machine's idle core): sleep to just before, then wait on the clock. Returns how late
// it woke, us (0 when the wait on the clock was reached in time).
double sleepUntilExactly(std::chrono::steady_clock::time_point at) {
    std::this_thread::sleep_until(at - std::chrono::microseconds(100));
    auto now = std::chrono::steady_clock::now();
    const double late_us = std::chrono::duration<double, std::micro>(now - at).count();
    while (now < at) now = std::chrono::steady_clock::now();
    return std::max(0.0, late_us);
}

// How late the emulator itself was (a sample written after it was due, a USB delivery after the
// adapter's timer): a delay that is the emulator's, not the link's, printed at the end so that a
// benchmark can tell the two apart. 1 us bins, no allocation per sample.
class Lateness {
public:
    void add(double late_us) {
        ++bins_[static_cast<std::size_t>(std::clamp(late_us, 0.0, static_cast<double>(kBins - 1)))];
        max_us_ = std::max(max_us_, late_us);
        ++count_;
    }
    void print(const char* what) const {
        if (count_ == 0) return;
        std::fprintf(stderr, "maghead-sim: %s late by p50 %.0f, p99 %.0f, max %.0f us (%llu)\n", what,
                     quantile(0.5), quantile(0.99), max_us_, static_cast<unsigned long long>(count_));
    }

private:
    static constexpr int kBins = 10'000;
    double quantile(double fraction) const {
        const auto rank = static_cast<std::uint64_t>(fraction * static_cast<double>(count_ - 1));
        std::uint64_t seen = 0;
        for (std::size_t i = 0; i < bins_.size(); ++i) {
            seen += bins_[i];
            if (seen > rank) return static_cast<double>(i);
        }
        return max_us_;
    }
    std::array<std::uint64_t, kBins> bins_{};
    double max_us_ = 0.0;
    std::uint64_t count_ = 0;
};

// SIGINT or SIGTERM ends the stream after the current sample: the files are complete and the
// summary is printed.
std::atomic<bool> g_stop{false};

void onStopSignal(int) {
    g_stop.store(true);
}

std::int64_t wallUsOf(std::chrono::system_clock::time_point at) {
    return std::chrono::duration_cast<std::chrono::microseconds>(at.time_since_epoch()).count();
}

struct CsvFile {
    std::FILE* file = nullptr;
    explicit CsvFile(const std::string& path, const std::string& header) {
        if (path.empty()) return;
        file = std::fopen(path.c_str(), "w");
        if (!file) die("cannot write " + path + ": " + std::strerror(errno));
        std::fprintf(file, "%s\n", header.c_str());
    }
    ~CsvFile() {
        if (file) std::fclose(file);
    }
    void row(std::span<const char> text) {
        if (!file) return;
        std::fwrite(text.data(), 1, text.size(), file);
        std::fputc('\n', file);
    }
};

int run(const Options& o) {
    Simulator sim(o.sim);
    const int imu_count = sim.imuCount();
    std::vector<std::unique_ptr<EmulatedDevice>> devices;
    std::vector<Port> ports;
    for (int i = 0; i < imu_count; ++i) {
        DeviceParams params = o.device;
        params.device_id += static_cast<std::uint32_t>(i);
        devices.push_back(std::make_unique<EmulatedDevice>(o.sim, params, i));
        if (o.pty) {
            const std::string link = o.pty_link.empty() ? "" : o.pty_link + (i == 0 ? "" : "2");
            ports.push_back(Port::pty(link));
            std::printf("%s\n", ports.back().path().c_str());
        } else {
            std::string path = o.out_path.empty() ? "-" : o.out_path;
            if (i == 1) path = !o.out2_path.empty() ? o.out2_path : (path == "-" ? "" : path + ".imu2");
            if (path.empty()) die("two-imu on stdout: give --out and --out2 (or --pty)");
            ports.push_back(Port::file(path));
        }
    }
    std::fflush(stdout);

    if (!o.phases_path.empty()) {
        CsvFile phases(o.phases_path, "phase,name,start_s,end_s");
        char line[256];
        for (std::size_t i = 0; i < sim.phases().size(); ++i) {
            const Phase& phase = sim.phases()[i];
            const int n = std::snprintf(line, sizeof line, "%zu,%s,%.6f,%.6f", i, phase.name.c_str(),
                                        phase.start_s, phase.end_s);
            phases.row({line, static_cast<std::size_t>(std::clamp(n, 0, static_cast<int>(sizeof line) - 1))});
        }
    }
    CsvFile truth(o.truth_path, truthCsvHeader(imu_count));
    const double declination = sim.earthField_nT().declination_rad;
    // The declination too: ref_q is against magnetic north, the GNSS velocity against true north.
    char declination_text[48];
    std::snprintf(declination_text, sizeof declination_text, "; declination %.6f deg",
                  maghead::radToDeg(declination));
    std::string interchange_header = "# maghead-sim " + std::string(scenarioName(o.sim.scenario)) + " seed " +
                                     std::to_string(o.sim.seed) + "; mag in uT" + declination_text + "\n" +
                                     interchangeCsvHeader();
    CsvFile interchange(o.csv_path, interchange_header);

    const auto start = std::chrono::steady_clock::now();
    const auto start_wall = std::chrono::system_clock::now();
    for (auto& device : devices) device->setUtcClock(wallUsOf(start_wall), o.clock_drift_ppm);
    // The host time at which a sample of device time t is taken: the device's clock runs
    // clock_drift_ppm fast, and --speed (not --fast) runs both clocks faster.
    auto due = [&](double t) {
        const double host_s = t / (1.0 + o.clock_drift_ppm * 1e-6) / (o.fast ? 1.0 : o.speed);
        return start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                           std::chrono::duration<double>(host_s));
    };
    // --usb-latency-ms: what the device sent waits for the adapter's next delivery.
    const auto usb_period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double, std::milli>(o.usb_latency_ms));
    auto next_delivery = start + usb_period;
    std::vector<std::vector<std::uint8_t>> held(ports.size());
    auto deliverHeld = [&] {
        for (std::size_t i = 0; i < ports.size(); ++i) {
            if (ports[i].open() && !held[i].empty()) ports[i].write(held[i], false);
            held[i].clear();
        }
    };
    const Misbehaviour& m = o.device.misbehaviour;
    bool unplugged = false, replugged = false;
    Frame frame;
    char row[2048];
    std::uint8_t input[4096];
    PoseRequests requests;
    int reported_phase = -1;
    Lateness sent_late, delivered_late;
    while (!g_stop.load() && sim.next(frame)) {
        const double t = frame.truth.t_s;
        if (o.sim.calibration.follow) {
            const PoseRequests::Request request = requests.poll();
            if (request.kind == PoseRequests::Kind::pose) sim.takePose(request.up_axis);
            if (request.kind == PoseRequests::Kind::end) sim.endFollow();
            const Phase& phase = sim.phases()[static_cast<std::size_t>(frame.truth.phase)];
            if (frame.truth.phase != reported_phase && phase.kind == PhaseKind::hold) {
                std::fprintf(stderr, "maghead-sim: holding %s from %.2f s\n", phase.name.substr(5).c_str(),
                             t);
                reported_phase = frame.truth.phase;
            }
        }
        const bool measuring = devices[0]->mode() == DeviceMode::measurement;
        const bool paced = !o.fast || (o.pty && !measuring);
        const auto taken_at = due(t);
        if (o.usb_latency_ms > 0.0) {
            for (; next_delivery <= taken_at; next_delivery += usb_period) {
                delivered_late.add(sleepUntilExactly(next_delivery));
                deliverHeld();
            }
        }
        if (paced) sent_late.add(sleepUntilExactly(taken_at));
        const std::int64_t host_time_us =
            paced ? wallUsOf(start_wall) +
                        std::chrono::duration_cast<std::chrono::microseconds>(taken_at - start).count()
                  : wallUsOf(std::chrono::system_clock::now());
        if (m.unplug_at_s >= 0.0 && !unplugged && t >= m.unplug_at_s) {
            unplugged = true;
            for (Port& port : ports)
                if (port.isPty()) port.close();
            std::fprintf(stderr, "maghead-sim: unplugged at %.2f s\n", t);
        }
        if (unplugged && !replugged && t >= m.unplug_at_s + m.unplug_s) {
            replugged = true;
            for (std::size_t i = 0; i < ports.size(); ++i) {
                devices[i]->powerUp(t);
                if (!ports[i].isPty()) continue;
                ports[i].reopen();
                std::printf("%s\n", ports[i].path().c_str());
            }
            std::fflush(stdout);
            std::fprintf(stderr, "maghead-sim: plugged in again at %.2f s\n", t);
        }
        for (std::size_t i = 0; i < ports.size(); ++i) {
            EmulatedDevice& device = *devices[i];
            if (const std::size_t got = ports[i].read(input, sizeof input); got > 0)
                device.receive({input, got});
            device.onSample(frame);
            // A file records the line: nothing while the device is unplugged.
            const bool line_down = unplugged && !replugged;
            if (ports[i].open() && !line_down) {
                if (o.usb_latency_ms > 0.0)
                    held[i].insert(held[i].end(), device.output().begin(), device.output().end());
                else
                    ports[i].write(device.output(), o.fast);
            }
            device.clearOutput();
        }
        if (truth.file) truth.row({row, formatTruthCsvRow(frame, host_time_us, row)});
        if (interchange.file)
            interchange.row({row, formatInterchangeCsvRow(frame, 0, o.sim.mag_unit_nT, declination, row)});
    }
    for (std::size_t i = 0; i < devices.size(); ++i) {
        const DeviceStats& s = devices[i]->stats();
        std::fprintf(
            stderr,
            "maghead-sim: imu %zu: %llu packets, %llu bytes, %llu commands, %llu errors sent, "
            "%llu bytes dropped, %llu bits flipped\n",
            i + 1, static_cast<unsigned long long>(s.packets), static_cast<unsigned long long>(s.bytes_sent),
            static_cast<unsigned long long>(s.commands), static_cast<unsigned long long>(s.errors_sent),
            static_cast<unsigned long long>(s.bytes_dropped),
            static_cast<unsigned long long>(s.bits_flipped));
    }
    sent_late.print(o.usb_latency_ms > 0.0 ? "samples taken" : "samples sent");
    delivered_late.print("USB deliveries");
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    const Options options = parse(argc, argv);
    // A sample goes out when it is due, not up to 50 us later (Linux's default timer slack): the
    // truth's host_time_us is when it was due.
    ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    struct sigaction stop_action {};
    stop_action.sa_handler = onStopSignal;
    ::sigaction(SIGINT, &stop_action, nullptr);
    ::sigaction(SIGTERM, &stop_action, nullptr);
    try {
        return run(options);
    } catch (const std::exception& e) {
        die(e.what());
    }
}
