// The emulated MTi-G710, I/O-free: its answers to each command, the stream it sends decoded by
// our own Xbus decoder against the simulator's truth, and its misbehaviour on request.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "common/rotation.hpp"
#include "sim/device.hpp"
#include "xbus/framer.hpp"
#include "xbus/messages.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/session.hpp"

using namespace maghead::sim;
using maghead::angleBetween;
namespace xbus = maghead::xbus;

namespace {

struct Received {
    std::uint8_t mid;
    std::vector<std::uint8_t> payload;
};

/// Everything the device has sent so far, as frames (and clears its output).
std::vector<Received> drain(EmulatedDevice& device, xbus::Framer& framer) {
    std::vector<Received> frames;
    framer.feed(device.output(), [&](const xbus::Frame& frame) {
        frames.push_back({frame.mid, {frame.payload.begin(), frame.payload.end()}});
    });
    device.clearOutput();
    return frames;
}

std::vector<Received> ask(EmulatedDevice& device, xbus::Framer& framer, const xbus::FrameBytes& request) {
    device.receive(request.bytes());
    return drain(device, framer);
}

SimParams shortDrive() {
    SimParams params;
    params.vehicle.initial_stop_s = 5.0;
    params.vehicle.final_stop_s = 5.0;
    DriveSegment segment;
    segment.length_m = 150.0;
    segment.disturbed = true;
    params.vehicle.segments = {segment, segment};
    return params;
}

/// Host (our DeviceSession) and emulated device connected back to back, sample by sample.
struct Link {
    Simulator sim;
    EmulatedDevice device;
    xbus::DeviceSession session;
    xbus::Framer host_framer;
    std::vector<xbus::MtData2> data;      // MTData2 the host received while measuring
    std::vector<Frame> frames_at_data;    // the simulator's frame when each was received
    std::vector<Frame> frames_sent;       // the simulator's frame of each MTData2 sent, in order
    std::vector<std::uint8_t> all_bytes;  // everything the device sent

    Link(const SimParams& params, DeviceParams device_params, xbus::SessionOptions options)
        : sim(params), device(params, std::move(device_params)), session(std::move(options)) {}

    void run(double until_s) {
        Frame frame;
        session.start(0);
        while (sim.next(frame) && frame.truth.t_s <= until_s) {
            const auto now_us = static_cast<std::int64_t>(std::llround(frame.truth.t_s * 1e6));
            const auto packets_before = device.stats().packets;
            device.onSample(frame);
            if (device.stats().packets != packets_before) frames_sent.push_back(frame);
            const auto out = device.output();
            all_bytes.insert(all_bytes.end(), out.begin(), out.end());
            host_framer.feed(out, [&](const xbus::Frame& f) {
                session.onFrame(f, now_us);
                if (f.mid == xbus::mid::kMtData2 && session.measuring()) {
                    data.push_back(xbus::decodeMtData2(f.payload));
                    frames_at_data.push_back(frame);
                }
            });
            device.clearOutput();
            session.onTime(now_us);
            if (!session.output().empty()) {
                device.receive(session.output());
                session.clearOutput();
            }
        }
    }
};

xbus::OutputConfiguration hostConfiguration(int rate_hz) {
    xbus::OutputConfiguration config;
    const auto rate = static_cast<std::uint16_t>(rate_hz);
    config.add({xbus::makeDataId(xbus::DataId::PacketCounter), 0xFFFF});
    config.add({xbus::makeDataId(xbus::DataId::SampleTimeFine), 0xFFFF});
    config.add(
        {xbus::makeDataId(xbus::DataId::Quaternion, xbus::Precision::Float64, xbus::CoordinateFrame::Ned),
         rate});
    config.add({xbus::makeDataId(xbus::DataId::Acceleration, xbus::Precision::Float64), rate});
    config.add({xbus::makeDataId(xbus::DataId::RateOfTurn, xbus::Precision::Float64), rate});
    config.add({xbus::makeDataId(xbus::DataId::MagneticField, xbus::Precision::Float64), 100});
    config.add({xbus::makeDataId(xbus::DataId::StatusWord), 0xFFFF});
    config.add({xbus::makeDataId(xbus::DataId::LatLon, xbus::Precision::Float64), 4});
    config.add(
        {xbus::makeDataId(xbus::DataId::VelocityXYZ, xbus::Precision::Float64, xbus::CoordinateFrame::Ned),
         4});
    return config;
}

}  // namespace

TEST_CASE("the emulated device answers each command", "[sim][device]") {
    SimParams params;
    EmulatedDevice device(params);
    xbus::Framer framer;

    // Power-up: WakeUp first.
    auto frames = drain(device, framer);
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kWakeUp);

    frames = ask(device, framer, xbus::goToConfig());
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kGoToConfigAck);
    CHECK(device.mode() == DeviceMode::config);

    frames = ask(device, framer, xbus::reqDeviceId());
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kDeviceId);
    CHECK(xbus::decodeDeviceId(frames[0].payload) == std::optional<std::uint64_t>(0x037003F8));

    frames = ask(device, framer, xbus::reqProductCode());
    REQUIRE(frames.size() == 1);
    CHECK(xbus::decodeProductCode(frames[0].payload) == std::optional<std::string>("MTi-G-710-2A8G4"));

    frames = ask(device, framer, xbus::reqFirmwareRevision());
    REQUIRE(frames.size() == 1);
    REQUIRE(xbus::decodeFirmwareRevision(frames[0].payload));
    CHECK(xbus::decodeFirmwareRevision(frames[0].payload)->text() == "1.8.2");

    // The stored configuration, then a new one, echoed.
    frames = ask(device, framer, xbus::reqOutputConfiguration());
    REQUIRE(frames.size() == 1);
    CHECK(xbus::decodeOutputConfiguration(frames[0].payload) == defaultOutputConfiguration(params));
    const xbus::OutputConfiguration asked = hostConfiguration(100);
    frames = ask(device, framer, xbus::setOutputConfiguration(asked));
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kOutputConfiguration);
    CHECK(xbus::decodeOutputConfiguration(frames[0].payload) == asked);
    CHECK(device.outputConfiguration() == asked);

    // Baud rate: request, set, reject a code that does not exist.
    frames = ask(device, framer, xbus::reqBaudrate());
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].payload == std::vector<std::uint8_t>{0x02});
    frames = ask(device, framer, *xbus::setBaudrate(921600));
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kBaudrateAck);
    CHECK(device.baudrate() == 921600);
    const std::uint8_t bad_code[1] = {0x77};
    frames = ask(device, framer, xbus::makeFrame(xbus::mid::kSetBaudrate, bad_code));
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kError);
    CHECK(frames[0].payload == std::vector<std::uint8_t>{xbus::error_code::kBaudrateOutOfRange});

    frames = ask(device, framer, xbus::goToMeasurement());
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kGoToMeasurementAck);
    CHECK(device.mode() == DeviceMode::measurement);

    // In measurement a configuration is refused: the host must go to config first.
    frames = ask(device, framer, xbus::setOutputConfiguration(asked));
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kError);
    CHECK(frames[0].payload == std::vector<std::uint8_t>{xbus::error_code::kInvalidMessage});

    // Reset: ack, then the device restarts and says WakeUp.
    frames = ask(device, framer, xbus::reset());
    REQUIRE(frames.size() == 2);
    CHECK(frames[0].mid == xbus::mid::kResetAck);
    CHECK(frames[1].mid == xbus::mid::kWakeUp);
    CHECK(device.mode() == DeviceMode::waking_up);
    CHECK(device.outputConfiguration() == asked);  // stored across the reset

    // A message it does not know.
    frames = ask(device, framer, xbus::makeFrame(0x7A));
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].mid == xbus::mid::kError);
    CHECK(frames[0].payload == std::vector<std::uint8_t>{xbus::error_code::kInvalidMessage});
}

TEST_CASE("the emulated device rejects output configurations it cannot stream", "[sim][device]") {
    SimParams params;  // 100 Hz inertial, 100 Hz magnetometer
    EmulatedDevice device(params);
    xbus::Framer framer;
    drain(device, framer);
    ask(device, framer, xbus::goToConfig());
    struct Case {
        const char* what;
        xbus::OutputSetting setting;
        std::uint8_t error;
    };
    const Case cases[] = {
        {"magnetometer above its rate",
         {xbus::makeDataId(xbus::DataId::MagneticField), 200},
         xbus::error_code::kPeriodOutOfRange},
        {"a rate that does not divide the inertial rate",
         {xbus::makeDataId(xbus::DataId::RateOfTurn), 30},
         xbus::error_code::kPeriodOutOfRange},
        {"an item the emulator does not have",
         {xbus::makeDataId(xbus::DataId::GnssSatInfo), 4},
         xbus::error_code::kInvalidParameter},
    };
    for (const Case& c : cases) {
        INFO(c.what);
        const xbus::OutputSetting settings[1] = {c.setting};
        const auto frames = ask(device, framer, xbus::setOutputConfiguration(settings));
        REQUIRE(frames.size() == 1);
        CHECK(frames[0].mid == xbus::mid::kError);
        CHECK(frames[0].payload == std::vector<std::uint8_t>{c.error});
        CHECK(device.outputConfiguration() == defaultOutputConfiguration(params));  // unchanged
    }
}

TEST_CASE("our host session configures the emulated device and the stream decodes to the truth",
          "[sim][device]") {
    SimParams params = shortDrive();
    params.rate_hz = 200;
    xbus::SessionOptions options;
    options.output_configuration = hostConfiguration(200);
    Link link(params, DeviceParams{}, options);
    link.run(60.0);
    REQUIRE(link.session.measuring());
    CHECK(link.session.identity().device_id_text == "037003F8");
    CHECK(link.session.identity().product_code == std::optional<std::string>("MTi-G-710-2A8G4"));
    REQUIRE(link.data.size() > 200 * 50);

    std::size_t with_mag = 0, with_gnss = 0, with_quaternion = 0, without_filter_warmup = 0;
    double worst_orientation = 0.0;
    for (std::size_t i = 0; i < link.data.size(); ++i) {
        const xbus::MtData2& m = link.data[i];
        const Frame& f = link.frames_at_data[i];
        const ImuOutput& imu = f.imu[0];
        REQUIRE(m.malformed_packets == 0);
        REQUIRE(m.acceleration);
        REQUIRE(m.rate_of_turn);
        // Float64 carries the simulated values exactly; the noise is in them already.
        for (int axis = 0; axis < 3; ++axis) {
            REQUIRE((*m.acceleration)[axis] == imu.sample.acc[axis]);
            REQUIRE((*m.rate_of_turn)[axis] == imu.sample.gyr[axis]);
        }
        // Truth plus noise: at 200 Hz the gyro noise is 0.01 deg/s/sqrt(Hz) * sqrt(200) = 0.14 deg/s.
        const Eigen::Vector3d truth_rate = imu.q_ns.conjugate() * (f.truth.q_nb * f.truth.omega_b);
        const Eigen::Vector3d gyro(m.rate_of_turn->values[0], m.rate_of_turn->values[1],
                                   m.rate_of_turn->values[2]);
        REQUIRE((gyro - imu.gyro_bias - truth_rate).norm() < maghead::degToRad(1.0));
        if (m.magnetic_field) {
            ++with_mag;
            REQUIRE(imu.sample.has_mag);
            REQUIRE((*m.magnetic_field)[2] == imu.sample.mag.z());
        }
        if (m.lat_lon) {
            ++with_gnss;
            REQUIRE(std::abs((*m.lat_lon)[0] - f.truth.latitude_deg) < 1e-4);  // about 10 m
        }
        if (f.truth.t_s >= DeviceParams{}.filter_valid_after_s) ++without_filter_warmup;
        if (m.quaternion) {
            ++with_quaternion;
            const auto& q = m.quaternion->values;
            worst_orientation = std::max(worst_orientation,
                                         angleBetween(Eigen::Quaterniond(q[0], q[1], q[2], q[3]), imu.q_ns));
        }
        REQUIRE(m.packet_counter);
        if (i > 0)
            REQUIRE(*m.packet_counter == static_cast<std::uint16_t>(*link.data[i - 1].packet_counter + 1));
    }
    INFO("packets " << link.data.size() << ", with mag " << with_mag << ", with LatLon " << with_gnss
                    << ", worst device orientation error " << maghead::radToDeg(worst_orientation) << " deg");
    const auto packets = static_cast<double>(link.data.size());
    CHECK(static_cast<double>(with_mag) == Approx(packets / 2.0).margin(2));    // 100 Hz of 200
    CHECK(static_cast<double>(with_gnss) == Approx(packets / 50.0).margin(2));  // 4 Hz of 200
    CHECK(with_quaternion == without_filter_warmup);     // every packet once the device's filter is valid
    CHECK(worst_orientation > maghead::degToRad(0.05));  // the device's filter is not the truth
    CHECK(worst_orientation < maghead::degToRad(4.0));   // but it is close to it
}

TEST_CASE("the same seed gives the same bytes on the wire", "[sim][device]") {
    auto bytes = [](std::uint64_t seed) {
        SimParams params = shortDrive();
        params.seed = seed;
        xbus::SessionOptions options;
        options.output_configuration = hostConfiguration(100);
        Link link(params, DeviceParams{}, options);
        link.run(20.0);
        return link.all_bytes;
    };
    const auto a = bytes(3), b = bytes(3), c = bytes(4);
    CHECK(a.size() > 10000);
    CHECK(a == b);
    CHECK(a != c);
}

TEST_CASE("misbehaviour: refusing the output configuration fails the host's session with a reason",
          "[sim][device]") {
    DeviceParams device;
    device.misbehaviour.refuse_output_configuration = true;
    xbus::SessionOptions options;
    options.output_configuration = hostConfiguration(100);
    Link link(shortDrive(), device, options);
    link.run(5.0);
    CHECK(link.session.failed());
    CHECK_THAT(link.session.failure(), Catch::Contains("rejected the output configuration"));
}

TEST_CASE("misbehaviour: streaming on after GoToConfig, the host still gets through", "[sim][device]") {
    DeviceParams device;
    device.misbehaviour.stream_during_config_s = 0.3;
    // The host arrives when the device is already streaming (after the 0.5 s wake-up window).
    SimParams params = shortDrive();
    Simulator sim(params);
    EmulatedDevice emulated(params, device);
    Frame frame;
    xbus::Framer framer;
    for (int i = 0; i < 100 && sim.next(frame); ++i) emulated.onSample(frame);
    REQUIRE(emulated.mode() == DeviceMode::measurement);
    drain(emulated, framer);
    emulated.receive(xbus::goToConfig().bytes());
    int data_before_ack = 0;
    bool acked = false;
    while (!acked && sim.next(frame)) {
        emulated.onSample(frame);
        for (const Received& r : drain(emulated, framer)) {
            if (r.mid == xbus::mid::kMtData2) ++data_before_ack;
            if (r.mid == xbus::mid::kGoToConfigAck) acked = true;
        }
    }
    CHECK(acked);
    CHECK(data_before_ack == 30);  // 0.3 s at 100 Hz
    CHECK(emulated.mode() == DeviceMode::config);

    xbus::SessionOptions options;
    options.output_configuration = hostConfiguration(100);
    Link link(params, device, options);
    link.run(10.0);
    CHECK(link.session.measuring());
}

TEST_CASE("misbehaviour: dropped bytes and flipped bits cost frames, rarely wrong values", "[sim][device]") {
    DeviceParams device;
    device.misbehaviour.drop_byte_probability = 1e-3;
    device.misbehaviour.flip_bit_probability = 1e-3;
    xbus::SessionOptions options;
    options.output_configuration = hostConfiguration(100);
    options.attempts = 10;
    options.go_to_config_attempts = 10;
    options.reply_timeout_us = 200'000;
    Link link(shortDrive(), device, options);
    link.run(40.0);
    REQUIRE(link.session.measuring());
    CHECK(link.device.stats().bytes_dropped > 10);
    CHECK(link.device.stats().bits_flipped > 10);
    CHECK(link.host_framer.stats().checksum_errors > 0);
    std::size_t lost = 0, wrong = 0;
    for (std::size_t i = 0; i < link.data.size(); ++i) {
        const xbus::MtData2& m = link.data[i];
        // A frame can be decoded samples after it was sent (the framer waits for a length that
        // a lost byte made up): find what was sent by its counter.
        if (!m.packet_counter || *m.packet_counter >= link.frames_sent.size()) {
            ++wrong;
            continue;
        }
        const Frame& sent = link.frames_sent[*m.packet_counter];
        if (m.acceleration && (*m.acceleration)[0] != sent.imu[0].sample.acc.x()) ++wrong;
        if (i > 0 && m.packet_counter && link.data[i - 1].packet_counter)
            lost += static_cast<std::uint16_t>(*m.packet_counter - *link.data[i - 1].packet_counter - 1);
    }
    // Xbus has an 8-bit checksum: about 1 corrupted frame in 256 passes it. No more than that.
    const auto corrupted = link.host_framer.stats().checksum_errors;
    INFO("frames lost " << lost << " of " << link.data.size() + lost << ", " << corrupted
                        << " checksum errors, " << wrong << " frames passed with wrong values");
    CHECK(wrong <= 1 + corrupted / 64);
    CHECK(lost > 0);
    CHECK(lost < (link.data.size() + lost) / 2);
}

TEST_CASE("misbehaviour: a stall leaves a gap in the counters", "[sim][device]") {
    DeviceParams device;
    device.misbehaviour.stall_at_s = 10.0;
    device.misbehaviour.stall_s = 2.0;
    xbus::SessionOptions options;
    options.output_configuration = hostConfiguration(100);
    Link link(shortDrive(), device, options);
    link.run(20.0);
    REQUIRE(link.session.measuring());
    int gaps = 0;
    for (std::size_t i = 1; i < link.data.size(); ++i) {
        const double dt = link.frames_at_data[i].truth.t_s - link.frames_at_data[i - 1].truth.t_s;
        if (dt > 0.5) {
            ++gaps;
            CHECK(dt == Approx(2.01).margin(0.005));
        }
    }
    CHECK(gaps == 1);
    CHECK(link.device.stats().packets_lost_to_stall == 200);
}

TEST_CASE("a power cycle restarts the counters and the host session recovers", "[sim][device]") {
    SimParams params = shortDrive();
    Simulator sim(params);
    EmulatedDevice device(params);
    xbus::DeviceSession session([] {
        xbus::SessionOptions options;
        options.output_configuration = hostConfiguration(100);
        return options;
    }());
    xbus::Framer framer;
    Frame frame;
    session.start(0);
    bool unplugged = false;
    std::vector<std::uint32_t> ticks_after_restart;
    while (sim.next(frame) && frame.truth.t_s < 30.0) {
        const auto now_us = static_cast<std::int64_t>(std::llround(frame.truth.t_s * 1e6));
        if (!unplugged && frame.truth.t_s >= 10.0) {
            unplugged = true;
            device.powerUp(frame.truth.t_s);
        }
        device.onSample(frame);
        framer.feed(device.output(), [&](const xbus::Frame& f) {
            session.onFrame(f, now_us);
            if (unplugged && f.mid == xbus::mid::kMtData2 && session.measuring()) {
                const auto m = xbus::decodeMtData2(f.payload);
                if (m.sample_time_fine && ticks_after_restart.size() < 3)
                    ticks_after_restart.push_back(*m.sample_time_fine);
            }
        });
        device.clearOutput();
        session.onTime(now_us);
        device.receive(session.output());
        session.clearOutput();
    }
    CHECK(session.measuring());
    CHECK(session.stats().device_restarts == 2);  // the WakeUp at the start, and the one after the cycle
    REQUIRE(ticks_after_restart.size() == 3);
    CHECK(ticks_after_restart[0] < 10000 * 2);  // SampleTimeFine restarted with the power
}
