// The device session against a scripted MTi: a device that speaks Xbus through the real framer
// and real frames, with the behaviours that break drivers in the wild (streaming during
// GoToConfig, lost requests, rejected configurations, silence, restarts).
#include <catch2/catch.hpp>

#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "xbus/framer.hpp"
#include "xbus/messages.hpp"
#include "xbus/mtdata2_builder.hpp"
#include "xbus/session.hpp"

using namespace maghead::xbus;
using Bytes = std::vector<std::uint8_t>;

namespace {

struct DeviceBehaviour {
    bool measuring_at_start = true;  ///< streams MTData2 from the start
    int ignore_go_to_config = 0;     ///< the first N GoToConfig are lost
    bool silent = false;             ///< never answers, never streams
    bool answer_product_code = true;
    std::optional<std::uint8_t> output_configuration_error;  ///< reply Error with this code
    bool change_rates = false;                               ///< echo a different configuration
    bool wake_up_at_start = false;                           ///< sends WakeUp first (just powered)
};

// The device side: parses what the host sends and answers after a latency, streams at 100 Hz.
class ScriptedDevice {
public:
    explicit ScriptedDevice(DeviceBehaviour behaviour)
        : b_(behaviour), measuring_(behaviour.measuring_at_start) {}

    void receive(std::span<const std::uint8_t> bytes, std::int64_t now_us) {
        framer_.feed(bytes, [&](const Frame& frame) { handle(frame, now_us); });
    }

    // Bytes the device sends up to now.
    Bytes transmit(std::int64_t now_us) {
        Bytes out;
        if (b_.silent) return out;
        if (b_.wake_up_at_start && !woke_) {
            woke_ = true;
            append(out, makeFrame(mid::kWakeUp));
        }
        while (!replies_.empty() && replies_.front().first <= now_us) {
            append(out, replies_.front().second);
            replies_.pop_front();
        }
        if (measuring_ && now_us >= next_sample_us_) {
            next_sample_us_ = now_us + 10'000;
            MtData2Builder builder;
            builder.addPacketCounter(counter_++).addSampleTimeFine(static_cast<std::uint32_t>(now_us / 100));
            builder.addReals(DataId::Acceleration, {0.0, 0.0, 9.81});
            append(out, builder.frame());
        }
        return out;
    }

    bool measuring() const { return measuring_; }
    int goToConfigSeen() const { return go_to_config_seen_; }
    std::optional<OutputConfiguration> stored_configuration;

private:
    static void append(Bytes& out, const FrameBytes& frame) {
        out.insert(out.end(), frame.bytes().begin(), frame.bytes().end());
    }
    void reply(std::int64_t now_us, const FrameBytes& frame) { replies_.emplace_back(now_us + 5'000, frame); }

    void handle(const Frame& frame, std::int64_t now_us) {
        switch (frame.mid) {
            case mid::kGoToConfig:
                ++go_to_config_seen_;
                if (go_to_config_seen_ <= b_.ignore_go_to_config) return;
                measuring_ = false;
                reply(now_us, makeFrame(mid::kGoToConfigAck));
                return;
            case mid::kWakeUpAck:
                measuring_ = false;
                return;
            case mid::kReqDid: {
                const std::uint8_t id[] = {0x03, 0x70, 0x03, 0xF8};
                reply(now_us, makeFrame(mid::kDeviceId, id));
                return;
            }
            case mid::kReqProductCode: {
                if (!b_.answer_product_code) {
                    const std::uint8_t invalid[] = {error_code::kInvalidMessage};
                    reply(now_us, makeFrame(mid::kError, invalid));
                    return;
                }
                const std::string code = "MTi-G-710-2A8G4";
                reply(now_us, makeFrame(mid::kProductCode, Bytes(code.begin(), code.end())));
                return;
            }
            case mid::kReqFwRev: {
                const std::uint8_t fw[] = {1, 8, 2};
                reply(now_us, makeFrame(mid::kFirmwareRev, fw));
                return;
            }
            case mid::kSetOutputConfiguration: {
                if (b_.output_configuration_error) {
                    const std::uint8_t code[] = {*b_.output_configuration_error};
                    reply(now_us, makeFrame(mid::kError, code));
                    return;
                }
                auto config = decodeOutputConfiguration(frame.payload);
                REQUIRE(config);
                if (b_.change_rates) config->settings[0].rate_hz = 50;
                stored_configuration = config;
                reply(now_us, setOutputConfigurationReply(*config));
                return;
            }
            case mid::kGoToMeasurement:
                measuring_ = true;
                reply(now_us, makeFrame(mid::kGoToMeasurementAck));
                return;
            default:
                return;
        }
    }

    static FrameBytes setOutputConfigurationReply(const OutputConfiguration& config) {
        FrameBytes request = setOutputConfiguration(config);
        request.data[2] = mid::kOutputConfiguration;
        // The MID went up by one: the checksum goes down by one.
        request.data[request.size - 1] = static_cast<std::uint8_t>(request.data[request.size - 1] - 1);
        return request;
    }

    DeviceBehaviour b_;
    bool measuring_;
    bool woke_ = false;
    Framer framer_;
    std::deque<std::pair<std::int64_t, FrameBytes>> replies_;
    std::uint16_t counter_ = 0;
    std::int64_t next_sample_us_ = 0;
    int go_to_config_seen_ = 0;
};

// Runs host and device in 1 ms steps until the session settles or `limit_us` passes.
struct Run {
    std::int64_t end_us = 0;
    std::uint64_t data_frames_after_measuring = 0;
};

Run run(DeviceSession& session, ScriptedDevice& device, std::int64_t limit_us = 30'000'000) {
    Framer host_framer;
    Run result;
    session.start(0);
    for (std::int64_t now = 0; now <= limit_us; now += 1'000) {
        device.receive(session.output(), now);
        session.clearOutput();
        const Bytes from_device = device.transmit(now);
        host_framer.feed(from_device, [&](const Frame& frame) {
            if (session.measuring() && frame.mid == mid::kMtData2) ++result.data_frames_after_measuring;
            session.onFrame(frame, now);
        });
        session.onTime(now);
        result.end_us = now;
        if (session.failed()) break;
        if (session.measuring() && result.data_frames_after_measuring >= 3) break;
        if (session.state() == SessionState::Configured) break;
    }
    return result;
}

OutputConfiguration wanted() {
    OutputConfiguration config;
    config.add({makeDataId(DataId::PacketCounter), OutputSetting::kEveryPacket});
    config.add({makeDataId(DataId::SampleTimeFine), OutputSetting::kEveryPacket});
    config.add({makeDataId(DataId::Acceleration, Precision::Float64), 400});
    config.add({makeDataId(DataId::RateOfTurn, Precision::Float64), 400});
    config.add({makeDataId(DataId::MagneticField, Precision::Float64), 100});
    return config;
}

}  // namespace

TEST_CASE("a streaming device is configured and measures", "[xbus][session]") {
    ScriptedDevice device({});
    SessionOptions options;
    options.output_configuration = wanted();
    DeviceSession session(options);
    const Run r = run(session, device);
    REQUIRE(session.state() == SessionState::Measuring);
    CHECK(session.failure().empty());
    CHECK(session.identity().device_id == 0x037003F8u);
    CHECK(session.identity().device_id_text == "037003F8");
    CHECK(session.identity().product_code == std::string("MTi-G-710-2A8G4"));
    REQUIRE(session.identity().firmware);
    CHECK(session.identity().firmware->text() == "1.8.2");
    REQUIRE(session.identity().output_configuration);
    CHECK(*session.identity().output_configuration == wanted());
    REQUIRE(device.stored_configuration);
    CHECK(*device.stored_configuration == wanted());
    CHECK(device.measuring());
    CHECK(session.stats().retries == 0);
    CHECK(r.data_frames_after_measuring >= 3);
    CHECK_FALSE(session.nextDeadlineUs());
}

TEST_CASE("lost GoToConfig requests are retried through the data stream", "[xbus][session]") {
    DeviceBehaviour behaviour;
    behaviour.ignore_go_to_config = 2;
    ScriptedDevice device(behaviour);
    DeviceSession session;
    const Run r = run(session, device);
    REQUIRE(session.measuring());
    CHECK(device.goToConfigSeen() == 3);
    CHECK(session.stats().retries == 2);
    // The device streamed at 100 Hz for two timeouts of 1 s: about 200 frames were skipped.
    CHECK(session.stats().data_frames_during_config >= 190);
    // Two timeouts of 1 s before the third attempt got through.
    CHECK(r.end_us >= 2'000'000);
    CHECK_FALSE(session.identity().output_configuration);  // none asked for: the device's own kept
}

TEST_CASE("a device that streams but never acknowledges fails with a reason", "[xbus][session]") {
    DeviceBehaviour behaviour;
    behaviour.ignore_go_to_config = 1000;
    ScriptedDevice device(behaviour);
    SessionOptions options;
    options.go_to_config_attempts = 4;
    options.reply_timeout_us = 500'000;
    DeviceSession session(options);
    const Run r = run(session, device);
    REQUIRE(session.failed());
    CHECK(device.goToConfigSeen() == 4);
    CHECK(r.end_us == 2'000'000);
    CHECK(
        session.failure() ==
        "the device sends data but did not acknowledge GoToConfig (4 attempts of 0.5 s): is another program "
        "talking to it, or is the host's transmit line not connected?");
}

TEST_CASE("a silent device fails pointing at port, baud rate and cable", "[xbus][session]") {
    DeviceBehaviour behaviour;
    behaviour.silent = true;
    ScriptedDevice device(behaviour);
    DeviceSession session;
    run(session, device);
    REQUIRE(session.failed());
    CHECK(session.failure().find("no reply from the device to GoToConfig (5 attempts of 1.0 s)") == 0);
    CHECK(session.failure().find("baud rate") != std::string::npos);
}

TEST_CASE("a rejected output configuration is reported with the device's reason", "[xbus][session]") {
    DeviceBehaviour behaviour;
    behaviour.output_configuration_error = error_code::kPeriodOutOfRange;
    ScriptedDevice device(behaviour);
    SessionOptions options;
    options.output_configuration = wanted();
    DeviceSession session(options);
    run(session, device);
    REQUIRE(session.failed());
    CHECK(session.failure() == "device rejected the output configuration: period out of range (error 0x03)");
    CHECK_FALSE(device.measuring());
}

TEST_CASE("a configuration the device changed is reported, item by item", "[xbus][session]") {
    DeviceBehaviour behaviour;
    behaviour.change_rates = true;
    ScriptedDevice device(behaviour);
    SessionOptions options;
    options.output_configuration = wanted();
    DeviceSession session(options);
    run(session, device);
    REQUIRE(session.failed());
    CHECK(session.failure().find("device changed the output configuration: asked for PacketCounter every "
                                 "packet, SampleTimeFine every packet, Acceleration Float64 at 400 Hz") == 0);
    CHECK(session.failure().find("the device set PacketCounter at 50 Hz") != std::string::npos);
}

TEST_CASE("an old firmware without a product code still measures, with a note", "[xbus][session]") {
    DeviceBehaviour behaviour;
    behaviour.answer_product_code = false;
    ScriptedDevice device(behaviour);
    DeviceSession session;
    run(session, device);
    REQUIRE(session.measuring());
    CHECK_FALSE(session.identity().product_code);
    REQUIRE(session.notes().size() == 1);
    CHECK(session.notes()[0] == "device rejected ReqProductCode: invalid message (error 0x04)");
}

TEST_CASE("a device that has just powered up is held in config mode by WakeUpAck", "[xbus][session]") {
    DeviceBehaviour behaviour;
    behaviour.measuring_at_start = false;
    behaviour.wake_up_at_start = true;
    ScriptedDevice device(behaviour);
    DeviceSession session;
    run(session, device);
    REQUIRE(session.measuring());
    CHECK(session.stats().device_restarts == 1);
    CHECK(session.identity().device_id == 0x037003F8u);
}

TEST_CASE("go_to_measurement false stops in config mode after identification", "[xbus][session]") {
    ScriptedDevice device({});
    SessionOptions options;
    options.go_to_measurement = false;
    DeviceSession session(options);
    run(session, device);
    CHECK(session.state() == SessionState::Configured);
    CHECK_FALSE(device.measuring());
    CHECK(session.identity().firmware.has_value());
}

TEST_CASE("errors while measuring are kept for the caller", "[xbus][session]") {
    ScriptedDevice device({});
    DeviceSession session;
    run(session, device);
    REQUIRE(session.measuring());
    const std::uint8_t overflow[] = {error_code::kTimerOverflow};
    const FrameBytes error = makeFrame(mid::kError, overflow);
    session.onFrame({kMasterBid, mid::kError, std::span<const std::uint8_t>(error.data.data() + 4, 1)},
                    40'000'000);
    CHECK(session.measuring());
    REQUIRE(session.lastDeviceError());
    CHECK(session.lastDeviceError()->code == error_code::kTimerOverflow);
}
