// Device strings pick the transport; the tty and file paths move real bytes through a real pty
// and a real file.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <unistd.h>
#include <catch2/catch.hpp>

#include <array>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "byte_source.hpp"
#include "loopback_listener.hpp"

using namespace maghead::daemon;

TEST_CASE("device strings are parsed into transports", "[byte-source]") {
    DeviceSpec spec;
    REQUIRE(parseDeviceSpec("/dev/ttyUSB0", spec).empty());
    CHECK(spec.kind == DeviceSpec::Kind::serial);
    REQUIRE(parseDeviceSpec("tty:/dev/ttyS1", spec).empty());
    CHECK(spec.kind == DeviceSpec::Kind::tty);
    CHECK(spec.path == "/dev/ttyS1");
    REQUIRE(parseDeviceSpec("tcp://192.0.2.1:4001", spec).empty());
    CHECK(spec.kind == DeviceSpec::Kind::tcp);
    CHECK(spec.path == "192.0.2.1");
    CHECK(spec.port == 4001);
    REQUIRE(parseDeviceSpec("tcp://[::1]:23", spec).empty());
    CHECK(spec.path == "::1");
    REQUIRE(parseDeviceSpec("file:/tmp/capture.bin", spec).empty());
    CHECK(spec.kind == DeviceSpec::Kind::file);
    REQUIRE(parseDeviceSpec("lcm:MAGHEAD_IMU", spec).empty());
    CHECK(spec.kind == DeviceSpec::Kind::lcm);
    CHECK(spec.path == "MAGHEAD_IMU");

    CHECK(parseDeviceSpec("tcp://host", spec) == "expected tcp://HOST:PORT, got 'tcp://host'");
    CHECK(parseDeviceSpec("tcp://host:99999", spec) == "bad TCP port in 'tcp://host:99999'");
    CHECK(parseDeviceSpec("udp://host:1", spec) == "unknown transport in 'udp://host:1'");
    CHECK(parseDeviceSpec("lcm:", spec) == "missing an LCM channel after 'lcm:'");
    CHECK_FALSE(parseDeviceSpec("", spec).empty());
}

TEST_CASE("a pty path goes through termios and carries bytes both ways", "[byte-source]") {
    const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
    REQUIRE(master >= 0);
    REQUIRE(::grantpt(master) == 0);
    REQUIRE(::unlockpt(master) == 0);
    const std::string slave = ::ptsname(master);

    DeviceSpec spec;
    REQUIRE(parseDeviceSpec(slave, spec).empty());
    CHECK(spec.kind == DeviceSpec::Kind::tty);  // libserialport refuses ptys
    auto source = makeByteSource(spec, 115200);
    REQUIRE(source->open().empty());

    const std::array<std::uint8_t, 5> frame{0xFA, 0xFF, 0x30, 0x00, 0xD1};
    REQUIRE(::write(master, frame.data(), frame.size()) == static_cast<ssize_t>(frame.size()));
    std::array<std::uint8_t, 64> buffer{};
    std::size_t got = 0;
    for (int tries = 0; tries < 20 && got < frame.size(); ++tries) {
        const auto outcome = source->read(std::span(buffer).subspan(got), 100);
        if (outcome.kind == ReadOutcome::Kind::data) got += outcome.bytes;
    }
    REQUIRE(got == frame.size());
    CHECK(std::equal(frame.begin(), frame.end(), buffer.begin()));

    REQUIRE(source->write(frame));
    std::array<std::uint8_t, 64> echoed{};
    ssize_t n = 0;
    for (int tries = 0; tries < 20 && n <= 0; ++tries) {
        n = ::read(master, echoed.data(), echoed.size());
        if (n <= 0) ::usleep(10'000);
    }
    CHECK(n == static_cast<ssize_t>(frame.size()));

    ::close(master);  // an unplug: the source must say the device is gone, not spin on zero bytes
    ReadOutcome outcome;
    for (int tries = 0; tries < 20; ++tries) {
        outcome = source->read(buffer, 100);
        if (outcome.kind != ReadOutcome::Kind::timeout) break;
    }
    CHECK(outcome.kind == ReadOutcome::Kind::gone);
}

TEST_CASE("a capture file is read to its end", "[byte-source]") {
    const auto path =
        std::filesystem::temp_directory_path() / ("maghead-capture-" + std::to_string(::getpid()));
    std::ofstream(path, std::ios::binary) << std::string(1000, '\x5A');
    auto source = makeByteSource({DeviceSpec::Kind::file, path.string(), 0}, 0);
    REQUIRE(source->open().empty());
    std::array<std::uint8_t, 256> buffer{};
    std::size_t total = 0;
    ReadOutcome outcome;
    for (int reads = 0; reads < 100; ++reads) {
        outcome = source->read(buffer, 100);
        if (outcome.kind != ReadOutcome::Kind::data) break;
        total += outcome.bytes;
    }
    CHECK(total == 1000);
    CHECK(outcome.kind == ReadOutcome::Kind::end);
    std::filesystem::remove(path);
}

TEST_CASE("opening what is not there names the device", "[byte-source]") {
    auto serial = makeByteSource({DeviceSpec::Kind::serial, "/dev/ttyNOPE9", 0}, 115200);
    CHECK(serial->open().find("no serial port /dev/ttyNOPE9") == 0);
    auto tty = makeByteSource({DeviceSpec::Kind::tty, "/nonexistent/tty", 0}, 115200);
    CHECK(tty->open().find("cannot open /nonexistent/tty") == 0);
    auto file = makeByteSource({DeviceSpec::Kind::file, "/nonexistent/capture", 0}, 0);
    CHECK(file->open().find("cannot open the capture /nonexistent/capture: no such file") == 0);
}

TEST_CASE("a TCP bridge that never answers is given up after a bounded wait", "[byte-source][tcp]") {
    // A loopback listener that never accepts: once its queue is full, a connect gets no answer.
    maghead::test::LoopbackListener listener(0);
    REQUIRE(listener.fd >= 0);
    std::vector<std::unique_ptr<ByteSource>> queued;  // connected ones stay open, in the queue
    std::string error;
    // Fill the queue (its size depends on the kernel); bounded: a few tries at most.
    for (int attempt = 0; attempt < 8 && error.empty(); ++attempt) {
        auto source = makeByteSource({DeviceSpec::Kind::tcp, "127.0.0.1", listener.port}, 0);
        error = source->open();
        if (error.empty()) queued.push_back(std::move(source));
    }
    INFO(error);
    CHECK(error.find("no answer within 1000 ms") != std::string::npos);
}
