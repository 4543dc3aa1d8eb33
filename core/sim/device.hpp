#pragma once
// The emulated MTi-G710: the device's side of Xbus, I/O-free. The caller feeds it what the host
// sent (receive), the simulator's frames as the device's sensors sample them (onSample), and
// sends what it hands out (output). A pty, a file or a test connects it to a host.
//
// It behaves as an MTi does: WakeUp at power-up, then measurement mode with the stored output
// configuration unless the host acknowledges within 500 ms or sends GoToConfig; acks to
// GoToConfig, GoToMeasurement, Reset (then a restart), ReqDID, ReqProductCode, ReqFWRev,
// Req/SetOutputConfiguration, Req/SetBaudrate; an Error (0x42) for what it cannot do. On request
// it misbehaves: drops bytes, flips bits, stalls, keeps streaming after GoToConfig, refuses an
// output configuration.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sim/params.hpp"
#include "sim/random.hpp"
#include "sim/simulator.hpp"
#include "xbus/framer.hpp"
#include "xbus/messages.hpp"
#include "xbus/mtdata2_builder.hpp"

namespace maghead::sim {

/// Faults to inject, for tests of the host. Times are device time (s since the scenario start).
struct Misbehaviour {
    double drop_byte_probability = 0.0;  ///< each byte sent is lost with this probability
    double flip_bit_probability = 0.0;   ///< each byte sent has one random bit flipped with this probability
    /// After GoToConfig, keep streaming MTData2 this long before the ack (a busy link).
    double stream_during_config_s = 0.0;
    bool refuse_output_configuration = false;  ///< answer SetOutputConfiguration with Error 0x21
    /// The device goes silent (sends nothing, hears nothing) from stall_at_s for stall_s.
    double stall_at_s = -1.0;
    double stall_s = 0.0;
    /// An unplug: the transport is closed at unplug_at_s and comes back unplug_s later, when the
    /// device powers up again. The tool does the closing; the device only restarts (powerUp).
    double unplug_at_s = -1.0;
    double unplug_s = 0.0;
};

/// What the emulated device says it is, and how it starts.
struct DeviceParams {
    std::uint32_t device_id = 0x037003F8;  ///< an MTi-G-710 class id
    std::string product_code = "MTi-G-710-2A8G4";
    std::uint8_t firmware[3] = {1, 8, 2};
    std::uint32_t baudrate_bps = 115200;
    /// The stored output configuration it streams at power-up. Empty: defaultOutputConfiguration().
    xbus::OutputConfiguration output_configuration;
    Misbehaviour misbehaviour;
    double filter_valid_after_s = 1.0;  ///< StatusWord "filter valid" and the quaternion from then on
    /// Start streaming at once, without WakeUp (a capture of a configured device, for files).
    bool power_up_in_measurement = false;
};

/// The configuration the emulator ships with: PacketCounter, SampleTimeFine, Quaternion (NED),
/// Acceleration, RateOfTurn (all at the inertial rate), MagneticField (at the magnetometer rate),
/// StatusWord, and for drives LatLon (float64) and VelocityXYZ (NED) at the GNSS rate.
xbus::OutputConfiguration defaultOutputConfiguration(const SimParams& sim);

struct DeviceStats {
    std::uint64_t packets = 0;      ///< MTData2 messages sent
    std::uint64_t commands = 0;     ///< frames received from the host
    std::uint64_t errors_sent = 0;  ///< Error replies
    std::uint64_t bytes_sent = 0;   ///< bytes handed out (after drops)
    std::uint64_t bytes_dropped = 0;
    std::uint64_t bits_flipped = 0;
    std::uint64_t power_ups = 0;
    std::uint64_t packets_lost_to_stall = 0;
};

enum class DeviceMode { waking_up, config, measurement };
const char* modeName(DeviceMode mode);

class EmulatedDevice {
public:
    /// imu_index: which of the simulator's IMUs this device is (0, or 1 for the second of two).
    /// Throws std::invalid_argument if the stored output configuration is not valid for it.
    EmulatedDevice(const SimParams& sim, DeviceParams params = {}, int imu_index = 0);

    /// Bytes from the host; replies go to output() at once.
    void receive(std::span<const std::uint8_t> bytes);
    /// The sensors sampled: the device's clock is the frame's time. Streams if measuring.
    void onSample(const Frame& frame);
    /// Power comes back (after an unplug): counters restart, WakeUp is sent. `t_s` device time.
    void powerUp(double t_s);
    /// UtcTime: UTC (us since 1970) at device time 0, and the device clock's rate against it
    /// (ppm fast). Until this is called (or with 0) UtcTime is left out of the packets.
    void setUtcClock(std::int64_t utc_at_start_us, double drift_ppm) {
        utc_at_start_us_ = utc_at_start_us;
        utc_drift_ppm_ = drift_ppm;
    }

    std::span<const std::uint8_t> output() const { return outbox_; }
    void clearOutput() { outbox_.clear(); }

    DeviceMode mode() const { return mode_; }
    /// Inside the configured stall window at time t (the tool also stops reading then).
    bool stalled(double t_s) const;
    const xbus::OutputConfiguration& outputConfiguration() const { return config_; }
    const DeviceParams& params() const { return params_; }
    const DeviceStats& stats() const { return stats_; }
    std::uint32_t baudrate() const { return baudrate_bps_; }

private:
    void handle(const xbus::Frame& frame);
    void reply(std::uint8_t mid, std::span<const std::uint8_t> payload = {});
    void sendError(std::uint8_t code);
    void send(std::span<const std::uint8_t> bytes);
    /// 0 if the configuration is fine, else the Error code to send.
    std::uint8_t validate(const xbus::OutputConfiguration& config) const;
    void enterMeasurement();
    void enterConfig();
    void emitPacket(const Frame& frame);
    bool due(std::uint16_t rate_hz) const;

    SimParams sim_;
    DeviceParams params_;
    int imu_index_ = 0;
    xbus::OutputConfiguration config_;
    std::uint32_t baudrate_bps_ = 115200;
    DeviceMode mode_ = DeviceMode::waking_up;
    xbus::Framer framer_;
    std::vector<std::uint8_t> outbox_;
    xbus::MtData2Builder builder_;
    Rng fault_rng_;
    DeviceStats stats_;

    double now_s_ = 0.0;
    double power_up_s_ = 0.0;
    double config_ack_due_s_ = -1.0;   ///< a GoToConfig ack held back (stream_during_config_s)
    std::int64_t sample_index_ = -1;   ///< of the last sample seen
    std::int64_t power_up_index_ = 0;  ///< sample index at power-up (counters restart there)
    std::uint16_t packet_counter_ = 0;
    std::uint32_t power_up_ticks_ = 0;  ///< the simulator's SampleTimeFine at power-up
    bool quaternion_ready_ = false;     ///< the first packet after measurement starts has none
    int packet_rate_hz_ = 100;
    // Means since the item was last sent (an item at a lower rate is the mean of its interval).
    Eigen::Vector3d acc_sum_ = Eigen::Vector3d::Zero(), gyr_sum_ = Eigen::Vector3d::Zero();
    int acc_count_ = 0, gyr_count_ = 0;
    Eigen::Vector3d last_mag_ = Eigen::Vector3d::Zero();
    bool mag_fresh_ = false;
    GnssOutput last_gnss_;
    std::int64_t utc_at_start_us_ = 0;
    double utc_drift_ppm_ = 0.0;
};

}  // namespace maghead::sim
