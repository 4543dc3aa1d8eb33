#include "lcm_codec.hpp"

#include <algorithm>
#include <cmath>

namespace maghead::daemon {
namespace {

void copyVector(const Eigen::Vector3d& from, double (&to)[3]) {
    for (int i = 0; i < 3; ++i) to[i] = from[i];
}

std::int8_t clampInt8(int value) {
    return static_cast<std::int8_t>(std::clamp(value, -128, 127));
}

}  // namespace

std::int8_t toLcm(estimation::MagStatus status) {
    using estimation::MagStatus;
    switch (status) {
        case MagStatus::kUsed:
            return maghead::heading_t::MAG_USED;
        case MagStatus::kNoSample:
            return maghead::heading_t::MAG_ABSENT;
        case MagStatus::kRejectedNorm:
            return maghead::heading_t::MAG_REJECTED_NORM;
        case MagStatus::kRejectedDip:
            return maghead::heading_t::MAG_REJECTED_DIP;
        case MagStatus::kRejectedInnovation:
            return maghead::heading_t::MAG_REJECTED_INNOVATION;
        case MagStatus::kNotInitialized:
            return maghead::heading_t::MAG_USED;  // it set the initial heading
        case MagStatus::kWithheld:
            return maghead::heading_t::MAG_WITHHELD;
    }
    return maghead::heading_t::MAG_ABSENT;
}

std::int8_t toLcm(estimation::EstimatorPhase phase) {
    switch (phase) {
        case estimation::EstimatorPhase::kCalibrating:
            return maghead::heading_t::STAGE_CALIBRATING;
        case estimation::EstimatorPhase::kHeading:
            return maghead::heading_t::STAGE_HEADING;
        default:
            return maghead::heading_t::STAGE_ALIGNING;
    }
}

std::int8_t toLcm(estimation::CalibrationStep step) {
    using estimation::CalibrationStep;
    switch (step) {
        case CalibrationStep::kHoldStill:
            return maghead::calibration_t::STATE_WAIT_STATIC;
        case CalibrationStep::kHolding:
            return maghead::calibration_t::STATE_HOLDING;
        case CalibrationStep::kTurn:
            return maghead::calibration_t::STATE_MOVE;
        case CalibrationStep::kDone:
            return maghead::calibration_t::STATE_DONE;
        case CalibrationStep::kFailed:
            return maghead::calibration_t::STATE_FAILED;
    }
    return maghead::calibration_t::STATE_IDLE;
}

void toMessage(const HeadingReport& report, maghead::heading_t& msg) {
    msg.utime = report.utime;
    msg.device_time_us = report.device_time_us;
    msg.device_id = static_cast<std::int64_t>(report.device_id);
    msg.heading_magnetic_deg = report.heading_magnetic_deg;
    msg.heading_true_deg = report.heading_true_deg;
    msg.declination_deg = report.declination_deg;
    msg.heading_std_deg = report.heading_std_deg;
    msg.roll_deg = report.roll_deg;
    msg.pitch_deg = report.pitch_deg;
    msg.roll_std_deg = report.roll_std_deg;
    msg.pitch_std_deg = report.pitch_std_deg;
    msg.q_nb[0] = report.q_nb_true.w();
    msg.q_nb[1] = report.q_nb_true.x();
    msg.q_nb[2] = report.q_nb_true.y();
    msg.q_nb[3] = report.q_nb_true.z();
    copyVector(report.gyr_bias, msg.gyro_bias);
    copyVector(report.hard_iron, msg.hard_iron);
    msg.is_static = report.is_static;
    msg.calibrated = report.calibrated;
    msg.stage = toLcm(report.phase);
    msg.mag_status = toLcm(report.mag_status);
    msg.mag_norm_ratio = report.mag_norm_ratio;
    msg.mag_dip_error_deg = report.mag_dip_error_deg;
    msg.mag_nis = report.mag_nis;
    msg.gyro_only = report.gyro_only;
    msg.gyro_only_since_us = report.gyro_only_since_us;
    msg.gyro_only_reason = toLcm(report.gyro_only_reason);
}

void toMessage(const CalibrationReport& report, maghead::calibration_t& msg) {
    msg.utime = report.utime;
    msg.device_id = static_cast<std::int64_t>(report.device_id);
    msg.state = toLcm(report.step);
    msg.axis_up = clampInt8(report.requested_pose + 1);  // AXIS_X = 1 ... AXIS_Z_DOWN = 6
    copyVector(report.axis_progress, msg.axis_progress);
    copyVector(report.hard_iron, msg.hard_iron);
    copyVector(report.hard_iron_std, msg.hard_iron_std);
    copyVector(report.acc_bias, msg.accel_bias);
    copyVector(report.gyr_bias, msg.gyro_bias);
    msg.field_norm_before = report.field_norm_before;
    msg.field_norm_after = report.field_norm_after;
    msg.field_norm_reference = report.field_norm_reference;
    msg.poses_done = clampInt8(report.poses_done);
    msg.poses_required = clampInt8(report.poses_required);
    msg.hold_elapsed_s = report.hold_elapsed_s;
    msg.hold_required_s = report.hold_required_s;
    msg.interrupted_holds = report.interrupted_holds;
    msg.refused_command_utime = 0;
    msg.message = report.message;  // within the capacity it had: no allocation once it has grown
    msg.procedure = report.procedure == Procedure::kVehicle ? maghead::calibration_t::PROCEDURE_VEHICLE
                                                            : maghead::calibration_t::PROCEDURE_THREE_AXIS;
    msg.sectors_covered = clampInt8(report.vehicle.sectors_covered);
    for (int i = 0; i < 8; ++i)
        msg.sector_samples[i] = static_cast<std::int16_t>(
            std::clamp(report.vehicle.sector_samples[static_cast<std::size_t>(i)], 0, 32767));
    msg.coverage = report.vehicle.coverage;
    msg.remaining_s = report.vehicle_remaining_s;
    msg.residual_rel = report.residual_rel;
    msg.predicted_heading_std_deg = report.predicted_heading_std_deg;
}

void toMessage(const QueuedSample& sample, std::uint64_t device_id, maghead::imu_sample_t& msg) {
    msg.utime = sample.host_utime;
    msg.device_time_us = sample.imu.device_time_us;
    msg.device_id = device_id;
    msg.packet_counter = sample.packet_counter;
    msg.lost_samples = sample.lost_samples;
    msg.has_device_time = sample.has_device_time;
    msg.has_acc = sample.imu.has_acc;
    msg.has_gyr = sample.imu.has_gyr;
    msg.has_mag = sample.imu.has_mag;
    msg.has_status = sample.has_status;
    msg.has_orientation = sample.has_orientation;
    for (int i = 0; i < 3; ++i) {
        msg.acc[i] = sample.imu.acc[i];
        msg.gyr[i] = sample.imu.gyr[i];
        msg.mag[i] = sample.imu.mag[i];
    }
    msg.status_word = sample.status_word;
    for (int i = 0; i < 4; ++i) msg.device_q[i] = sample.device_q[static_cast<std::size_t>(i)];
    msg.device_frame = sample.device_frame;
    msg.has_position = sample.has_position;
    msg.latitude_deg = sample.latitude_deg;
    msg.longitude_deg = sample.longitude_deg;
    msg.time_gap_us = sample.imu.time_gap_us;
    msg.has_gnss_velocity = sample.imu.has_gnss_velocity;
    msg.gnss_velocity_ne[0] = sample.imu.gnss_velocity_ne.x();
    msg.gnss_velocity_ne[1] = sample.imu.gnss_velocity_ne.y();
    msg.arrival_utime = sample.arrival_utime;
}

QueuedSample fromMessage(const maghead::imu_sample_t& msg, long long arrival_steady_ns) {
    QueuedSample sample;
    sample.host_utime = msg.utime;
    sample.arrival_steady_ns = arrival_steady_ns;
    sample.imu.device_time_us = msg.device_time_us;
    sample.packet_counter = msg.packet_counter;
    sample.lost_samples = msg.lost_samples;
    sample.has_device_time = msg.has_device_time;
    sample.imu.has_acc = msg.has_acc;
    sample.imu.has_gyr = msg.has_gyr;
    sample.imu.has_mag = msg.has_mag;
    sample.has_status = msg.has_status;
    sample.has_orientation = msg.has_orientation;
    for (int i = 0; i < 3; ++i) {
        sample.imu.acc[i] = msg.acc[i];
        sample.imu.gyr[i] = msg.gyr[i];
        sample.imu.mag[i] = msg.mag[i];
    }
    sample.status_word = static_cast<std::uint32_t>(msg.status_word);
    for (int i = 0; i < 4; ++i) sample.device_q[static_cast<std::size_t>(i)] = msg.device_q[i];
    sample.device_frame = msg.device_frame;
    sample.has_position = msg.has_position;
    sample.latitude_deg = msg.latitude_deg;
    sample.longitude_deg = msg.longitude_deg;
    sample.imu.time_gap_us = msg.time_gap_us;
    sample.imu.has_gnss_velocity = msg.has_gnss_velocity;
    sample.imu.gnss_velocity_ne = {msg.gnss_velocity_ne[0], msg.gnss_velocity_ne[1]};
    sample.arrival_utime = msg.arrival_utime;
    return sample;
}

bool plausible(const maghead::imu_sample_t& msg) {
    const auto within = [](const double(&v)[3], double limit) {
        for (const double x : v)
            if (!std::isfinite(x) || std::abs(x) > limit) return false;
        return true;
    };
    constexpr double kMaxAcc = 2000.0;  // m/s^2, about 200 g
    constexpr double kMaxGyr = 200.0;   // rad/s
    constexpr double kMaxMag = 1e4;     // a.u. (the Earth's field is about 1)
    if (msg.has_acc && !within(msg.acc, kMaxAcc)) return false;
    if (msg.has_gyr && !within(msg.gyr, kMaxGyr)) return false;
    if (msg.has_mag && !within(msg.mag, kMaxMag)) return false;
    if (msg.has_orientation)
        for (const double x : msg.device_q)
            if (!std::isfinite(x) || std::abs(x) > 1.5) return false;
    if (msg.has_position && !(std::abs(msg.latitude_deg) <= 90.0 && std::abs(msg.longitude_deg) <= 180.0))
        return false;
    constexpr double kMaxSpeed = 500.0;  // m/s, beyond any ground vehicle
    if (msg.has_gnss_velocity &&
        !(std::abs(msg.gnss_velocity_ne[0]) <= kMaxSpeed && std::abs(msg.gnss_velocity_ne[1]) <= kMaxSpeed))
        return false;
    constexpr std::int64_t kMaxLost = 1'000'000'000;
    constexpr std::int64_t kMaxGapUs = 86'400'000'000;  // a day
    return msg.lost_samples >= 0 && msg.lost_samples <= kMaxLost && msg.device_time_us >= 0 &&
           msg.time_gap_us >= 0 && (msg.time_gap_us <= kMaxGapUs || msg.time_gap_us == kUnknownTimeGapUs);
}

}  // namespace maghead::daemon
