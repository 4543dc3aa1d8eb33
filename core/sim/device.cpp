#include "sim/device.hpp"

#include <cmath>
#include <stdexcept>

#include "common/rotation.hpp"
#include "xbus/bytes.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/sample_stream.hpp"

namespace maghead::sim {

using xbus::CoordinateFrame;
using xbus::DataId;
using xbus::OutputSetting;
using xbus::Precision;

namespace {

constexpr double kWakeUpWindow_s = 0.5;  // a host has 500 ms to answer WakeUp
constexpr std::uint64_t kFaultStreamBase = 200;
// The MTi-G-710's ranges, for the clipping bits of the StatusWord.
constexpr double kGyroRange_radps = 450.0 * kRadPerDeg;
constexpr double kAccelRange_mps2 = 80.0;
constexpr double kMagRange_nT = 800000.0;  // 8 G

bool isEveryPacket(std::uint16_t rate_hz) {
    return rate_hz == 0 || rate_hz == OutputSetting::kEveryPacket;
}

DataId baseId(std::uint16_t data_id) {
    return static_cast<DataId>(data_id & ~xbus::kFormatMask);
}
Precision precisionOf(std::uint16_t data_id) {
    return static_cast<Precision>(data_id & xbus::kPrecisionMask);
}
CoordinateFrame frameOf(std::uint16_t data_id) {
    return static_cast<CoordinateFrame>((data_id & xbus::kFrameMask) >> 2);
}

/// The rotation from NED into the output frame an MTData2 data id asks for.
Eigen::Matrix3d nedTo(CoordinateFrame frame) {
    Eigen::Matrix3d r;
    switch (frame) {
        case CoordinateFrame::Enu:
            r << 0, 1, 0, 1, 0, 0, 0, 0, -1;
            return r;
        case CoordinateFrame::Nwu:
            r << 1, 0, 0, 0, -1, 0, 0, 0, -1;
            return r;
        case CoordinateFrame::Ned:
            break;
    }
    return Eigen::Matrix3d::Identity();
}

constexpr std::uint8_t kUtcValid = 0x04;  // UtcTime flags: UTC is valid

bool supported(DataId id) {
    switch (id) {
        case DataId::PacketCounter:
        case DataId::SampleTimeFine:
        case DataId::SampleTimeCoarse:
        case DataId::Temperature:
        case DataId::Quaternion:
        case DataId::EulerAngles:
        case DataId::Acceleration:
        case DataId::RateOfTurn:
        case DataId::MagneticField:
        case DataId::StatusByte:
        case DataId::StatusWord:
        case DataId::LatLon:
        case DataId::AltitudeEllipsoid:
        case DataId::VelocityXYZ:
        case DataId::UtcTime:
            return true;
        default:
            return false;
    }
}

}  // namespace

const char* modeName(DeviceMode mode) {
    switch (mode) {
        case DeviceMode::waking_up:
            return "waking up";
        case DeviceMode::config:
            return "config";
        case DeviceMode::measurement:
            return "measurement";
    }
    return "?";
}

xbus::OutputConfiguration defaultOutputConfiguration(const SimParams& sim) {
    xbus::OutputConfiguration config;
    const auto rate = static_cast<std::uint16_t>(sim.rate_hz);
    config.add({xbus::makeDataId(DataId::PacketCounter), OutputSetting::kEveryPacket});
    config.add({xbus::makeDataId(DataId::SampleTimeFine), OutputSetting::kEveryPacket});
    config.add({xbus::makeDataId(DataId::Quaternion, Precision::Float32, CoordinateFrame::Ned), rate});
    config.add({xbus::makeDataId(DataId::Acceleration), rate});
    config.add({xbus::makeDataId(DataId::RateOfTurn), rate});
    config.add({xbus::makeDataId(DataId::MagneticField), static_cast<std::uint16_t>(sim.mag_rate_hz)});
    config.add({xbus::makeDataId(DataId::StatusWord), OutputSetting::kEveryPacket});
    if (sim.scenario != Scenario::calibration || sim.vehicle.with_calibration) {
        const auto gnss = static_cast<std::uint16_t>(sim.gnss_rate_hz);
        config.add({xbus::makeDataId(DataId::LatLon, Precision::Float64), gnss});
        config.add({xbus::makeDataId(DataId::VelocityXYZ, Precision::Float32, CoordinateFrame::Ned), gnss});
    }
    return config;
}

EmulatedDevice::EmulatedDevice(const SimParams& sim, DeviceParams params, int imu_index)
    : sim_(sim),
      params_(std::move(params)),
      imu_index_(imu_index),
      baudrate_bps_(params_.baudrate_bps),
      fault_rng_(sim.seed, kFaultStreamBase + static_cast<std::uint64_t>(imu_index)) {
    if (imu_index < 0 || imu_index >= sim.imuCount())
        throw std::invalid_argument("emulated device: imu_index " + std::to_string(imu_index) +
                                    " but the scenario has " + std::to_string(sim.imuCount()) + " IMU(s)");
    config_ = params_.output_configuration.count > 0 ? params_.output_configuration
                                                     : defaultOutputConfiguration(sim);
    if (const std::uint8_t code = validate(config_); code != 0)
        throw std::invalid_argument("emulated device: the stored output configuration is not valid (error " +
                                    std::to_string(code) + ")");
    outbox_.reserve(1 << 16);
    powerUp(0.0);
}

void EmulatedDevice::powerUp(double t_s) {
    ++stats_.power_ups;
    now_s_ = t_s;
    power_up_s_ = t_s;
    power_up_index_ = std::llround(t_s * sim_.rate_hz);
    power_up_ticks_ = static_cast<std::uint32_t>(
        (static_cast<std::int64_t>(sim_.first_sample_time_fine) + std::llround(t_s * kSampleTimeFineHz)) %
        static_cast<std::int64_t>(kSampleTimeFineWrap));
    packet_counter_ = 0;
    config_ack_due_s_ = -1.0;
    framer_.reset();
    if (params_.power_up_in_measurement) {
        enterMeasurement();
        return;
    }
    mode_ = DeviceMode::waking_up;
    reply(xbus::mid::kWakeUp);
}

bool EmulatedDevice::stalled(double t_s) const {
    const Misbehaviour& m = params_.misbehaviour;
    return m.stall_at_s >= 0.0 && t_s >= m.stall_at_s && t_s < m.stall_at_s + m.stall_s;
}

void EmulatedDevice::send(std::span<const std::uint8_t> bytes) {
    const Misbehaviour& m = params_.misbehaviour;
    if (m.drop_byte_probability <= 0.0 && m.flip_bit_probability <= 0.0) {
        outbox_.insert(outbox_.end(), bytes.begin(), bytes.end());
        stats_.bytes_sent += bytes.size();
        return;
    }
    for (std::uint8_t byte : bytes) {
        if (m.drop_byte_probability > 0.0 && fault_rng_.uniform() < m.drop_byte_probability) {
            ++stats_.bytes_dropped;
            continue;
        }
        if (m.flip_bit_probability > 0.0 && fault_rng_.uniform() < m.flip_bit_probability) {
            byte = static_cast<std::uint8_t>(byte ^ (1u << (fault_rng_.nextU64() % 8)));
            ++stats_.bits_flipped;
        }
        outbox_.push_back(byte);
        ++stats_.bytes_sent;
    }
}

void EmulatedDevice::reply(std::uint8_t mid, std::span<const std::uint8_t> payload) {
    const xbus::FrameBytes frame = xbus::makeFrame(mid, payload);
    send(frame.bytes());
}

void EmulatedDevice::sendError(std::uint8_t code) {
    ++stats_.errors_sent;
    const std::uint8_t payload[1] = {code};
    reply(xbus::mid::kError, payload);
}

void EmulatedDevice::receive(std::span<const std::uint8_t> bytes) {
    if (stalled(now_s_)) return;  // a stalled device hears nothing
    framer_.feed(bytes, [this](const xbus::Frame& frame) { handle(frame); });
}

std::uint8_t EmulatedDevice::validate(const xbus::OutputConfiguration& config) const {
    for (std::size_t i = 0; i < config.count; ++i) {
        const OutputSetting& setting = config.settings[i];
        const DataId id = baseId(setting.data_id);
        if (!supported(id)) return xbus::error_code::kInvalidParameter;
        for (std::size_t j = 0; j < i; ++j)
            if (baseId(config.settings[j].data_id) == id) return xbus::error_code::kInvalidParameter;
        if (isEveryPacket(setting.rate_hz)) continue;
        const int max_rate = id == DataId::MagneticField ? sim_.mag_rate_hz : sim_.rate_hz;
        const int rate = setting.rate_hz;
        if (rate > max_rate || max_rate % rate != 0) return xbus::error_code::kPeriodOutOfRange;
    }
    return 0;
}

void EmulatedDevice::enterMeasurement() {
    mode_ = DeviceMode::measurement;
    quaternion_ready_ = false;
    acc_sum_.setZero();
    gyr_sum_.setZero();
    acc_count_ = gyr_count_ = 0;
    mag_fresh_ = false;
    // Packets go at the highest rate asked for; items at "every packet" ride along.
    packet_rate_hz_ = 0;
    for (const OutputSetting& setting : config_.items())
        if (!isEveryPacket(setting.rate_hz))
            packet_rate_hz_ = std::max(packet_rate_hz_, int{setting.rate_hz});
    if (packet_rate_hz_ == 0) packet_rate_hz_ = sim_.rate_hz;
}

void EmulatedDevice::enterConfig() {
    mode_ = DeviceMode::config;
    config_ack_due_s_ = -1.0;
}

void EmulatedDevice::handle(const xbus::Frame& frame) {
    ++stats_.commands;
    namespace mid = xbus::mid;
    const bool in_config = mode_ != DeviceMode::measurement;
    switch (frame.mid) {
        case mid::kWakeUpAck:
            if (mode_ == DeviceMode::waking_up) enterConfig();
            return;
        case mid::kGoToConfig:
            if (mode_ == DeviceMode::measurement && params_.misbehaviour.stream_during_config_s > 0.0) {
                config_ack_due_s_ = now_s_ + params_.misbehaviour.stream_during_config_s;  // ack later
                return;
            }
            enterConfig();
            reply(mid::kGoToConfigAck);
            return;
        case mid::kGoToMeasurement:
            reply(mid::kGoToMeasurementAck);
            if (mode_ != DeviceMode::measurement) enterMeasurement();
            return;
        case mid::kReset:
            reply(mid::kResetAck);
            powerUp(now_s_);
            return;
        case mid::kReqDid: {
            std::uint8_t id[4];
            xbus::bytes::writeU32(id, params_.device_id);
            reply(mid::kDeviceId, id);
            return;
        }
        case mid::kReqProductCode: {
            const auto* text = reinterpret_cast<const std::uint8_t*>(params_.product_code.data());
            reply(mid::kProductCode, {text, params_.product_code.size()});
            return;
        }
        case mid::kReqFwRev:
            reply(mid::kFirmwareRev, params_.firmware);
            return;
        case mid::kSetOutputConfiguration: {
            if (frame.payload.empty()) {
                const xbus::FrameBytes request = xbus::setOutputConfiguration(config_);
                // The reply carries the same items as a set request would: reuse its payload.
                reply(mid::kOutputConfiguration, {request.data.data() + 4, request.size - 5});
                return;
            }
            if (!in_config) return sendError(xbus::error_code::kInvalidMessage);
            const auto asked = xbus::decodeOutputConfiguration(frame.payload);
            if (!asked || asked->count == 0) return sendError(xbus::error_code::kInvalidMessage);
            if (params_.misbehaviour.refuse_output_configuration)
                return sendError(xbus::error_code::kInvalidParameter);
            if (const std::uint8_t code = validate(*asked); code != 0) return sendError(code);
            config_ = *asked;
            reply(mid::kOutputConfiguration, frame.payload);
            return;
        }
        case mid::kSetBaudrate: {
            if (frame.payload.empty()) {
                const std::uint8_t code[1] = {*xbus::baudrateCode(baudrate_bps_)};
                reply(mid::kBaudrateAck, code);
                return;
            }
            if (!in_config) return sendError(xbus::error_code::kInvalidMessage);
            const auto bps =
                frame.payload.size() == 1 ? xbus::baudrateFromCode(frame.payload[0]) : std::nullopt;
            if (!bps) return sendError(xbus::error_code::kBaudrateOutOfRange);
            baudrate_bps_ = *bps;  // stored; a pty has no baud rate to switch
            reply(mid::kBaudrateAck);
            return;
        }
        case mid::kRestoreFactoryDefaults:
            if (!in_config) return sendError(xbus::error_code::kInvalidMessage);
            config_ = defaultOutputConfiguration(sim_);
            baudrate_bps_ = 115200;
            reply(mid::kRestoreFactoryDefaultsAck);
            return;
        default:
            sendError(xbus::error_code::kInvalidMessage);
            return;
    }
}

bool EmulatedDevice::due(std::uint16_t rate_hz) const {
    if (isEveryPacket(rate_hz)) return true;
    const std::int64_t k = sample_index_ - power_up_index_;
    return (k * rate_hz) % sim_.rate_hz < rate_hz;
}

void EmulatedDevice::onSample(const Frame& frame) {
    now_s_ = frame.truth.t_s;
    sample_index_ = frame.truth.index;
    if (mode_ == DeviceMode::waking_up && now_s_ - power_up_s_ >= kWakeUpWindow_s) enterMeasurement();
    const ImuOutput& imu = frame.imu[imu_index_];
    acc_sum_ += imu.sample.acc;
    ++acc_count_;
    gyr_sum_ += imu.sample.gyr;
    ++gyr_count_;
    if (imu.sample.has_mag) {
        last_mag_ = imu.sample.mag;
        mag_fresh_ = true;
    }
    if (frame.gnss.valid) last_gnss_ = frame.gnss;

    const bool streaming = mode_ == DeviceMode::measurement;
    if (streaming && due(static_cast<std::uint16_t>(packet_rate_hz_))) {
        if (stalled(now_s_)) {
            ++stats_.packets_lost_to_stall;
        } else {
            emitPacket(frame);
        }
    }
    if (config_ack_due_s_ >= 0.0 && now_s_ >= config_ack_due_s_) {
        enterConfig();
        reply(xbus::mid::kGoToConfigAck);
    }
}

void EmulatedDevice::emitPacket(const Frame& frame) {
    const ImuOutput& imu = frame.imu[imu_index_];
    const double since_power_up = now_s_ - power_up_s_;
    const bool orientation_valid = quaternion_ready_ && since_power_up >= params_.filter_valid_after_s;
    const bool has_fix = last_gnss_.valid;  // drives have GNSS from the first fix on
    std::uint32_t status = xbus::status::kSelfTest;
    if (orientation_valid) status |= xbus::status::kFilterValid;
    if (has_fix) status |= xbus::status::kGnssFix;
    for (int axis = 0; axis < 3; ++axis) {
        if (std::abs(imu.sample.acc[axis]) > kAccelRange_mps2) status |= xbus::status::kClipAccX << axis;
        if (std::abs(imu.sample.gyr[axis]) > kGyroRange_radps)
            status |= xbus::status::kClipAccX << (3 + axis);
        if (std::abs(last_mag_[axis]) * sim_.mag_unit_nT > kMagRange_nT)
            status |= xbus::status::kClipAccX << (6 + axis);
    }
    if (status & xbus::status::kClipMask) status |= xbus::status::kClippingIndication;
    const std::uint32_t ticks = static_cast<std::uint32_t>(
        (static_cast<std::int64_t>(imu.sample_time_fine) - power_up_ticks_ + kSampleTimeFineWrap) %
        static_cast<std::int64_t>(kSampleTimeFineWrap));

    builder_.clear();
    for (const OutputSetting& setting : config_.items()) {
        if (!due(setting.rate_hz)) continue;
        const Precision precision = precisionOf(setting.data_id);
        const CoordinateFrame out_frame = frameOf(setting.data_id);
        switch (baseId(setting.data_id)) {
            case DataId::PacketCounter:
                builder_.addPacketCounter(packet_counter_);
                break;
            case DataId::SampleTimeFine:
                builder_.addSampleTimeFine(ticks);
                break;
            case DataId::SampleTimeCoarse:
                builder_.addSampleTimeCoarse(ticks / kSampleTimeFineHz);
                break;
            case DataId::Temperature:
                builder_.addReals(DataId::Temperature, {30.0}, precision);
                break;
            case DataId::Quaternion:
            case DataId::EulerAngles: {
                if (!orientation_valid) break;
                const Eigen::Quaterniond q_fs =
                    (Eigen::Quaterniond(nedTo(out_frame)) * imu.device_q_ns).normalized();
                if (baseId(setting.data_id) == DataId::Quaternion) {
                    builder_.addReals(DataId::Quaternion, {q_fs.w(), q_fs.x(), q_fs.y(), q_fs.z()}, precision,
                                      out_frame);
                } else {
                    builder_.addReals(
                        DataId::EulerAngles,
                        {radToDeg(rollOf(q_fs)), radToDeg(pitchOf(q_fs)), radToDeg(headingOf(q_fs))},
                        precision, out_frame);
                }
                break;
            }
            case DataId::Acceleration: {
                const Eigen::Vector3d mean = acc_sum_ / std::max(acc_count_, 1);
                builder_.addReals(DataId::Acceleration, {mean.x(), mean.y(), mean.z()}, precision);
                acc_sum_.setZero();
                acc_count_ = 0;
                break;
            }
            case DataId::RateOfTurn: {
                const Eigen::Vector3d mean = gyr_sum_ / std::max(gyr_count_, 1);
                builder_.addReals(DataId::RateOfTurn, {mean.x(), mean.y(), mean.z()}, precision);
                gyr_sum_.setZero();
                gyr_count_ = 0;
                break;
            }
            case DataId::MagneticField:
                if (!mag_fresh_) break;
                builder_.addReals(DataId::MagneticField, {last_mag_.x(), last_mag_.y(), last_mag_.z()},
                                  precision);
                mag_fresh_ = false;
                break;
            case DataId::StatusByte:
                builder_.addStatusByte(static_cast<std::uint8_t>(status & 0xFF));
                break;
            case DataId::StatusWord:
                builder_.addStatusWord(status);
                break;
            case DataId::LatLon:
                if (has_fix)
                    builder_.addReals(DataId::LatLon, {last_gnss_.latitude_deg, last_gnss_.longitude_deg},
                                      precision);
                break;
            case DataId::AltitudeEllipsoid:
                if (has_fix) builder_.addReals(DataId::AltitudeEllipsoid, {last_gnss_.altitude_m}, precision);
                break;
            case DataId::UtcTime:
                // Valid with a fix: the receiver's time pulse disciplines the device's UTC clock.
                if (utc_at_start_us_ > 0) {
                    const double host_s = now_s_ / (1.0 + utc_drift_ppm_ * 1e-6);
                    builder_.addUtcTime(xbus::utcTimeOf(utc_at_start_us_ + std::llround(host_s * 1e6),
                                                        has_fix ? kUtcValid : std::uint8_t{0}));
                }
                break;
            case DataId::VelocityXYZ:
                if (has_fix) {
                    const Eigen::Vector3d v = nedTo(out_frame) * last_gnss_.vel_ned_mps;
                    builder_.addReals(DataId::VelocityXYZ, {v.x(), v.y(), v.z()}, precision, out_frame);
                }
                break;
            default:
                break;
        }
    }
    quaternion_ready_ = true;
    if (builder_.payload().empty()) return;
    const xbus::FrameBytes bytes = builder_.frame();
    send(bytes.bytes());
    ++packet_counter_;
    ++stats_.packets;
}

}  // namespace maghead::sim
