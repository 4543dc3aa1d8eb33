#include "estimator_pipeline.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>

#include "common/angles.hpp"
#include "geomag/wmm.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/heading_t.hpp"

namespace maghead::daemon {
namespace {

// Recompute the declination when the vehicle has moved this far (deg of latitude, ~1 km): the
// model changes by far less than the heading's uncertainty over that distance.
constexpr double kWmmRefreshDeg = 0.01;
constexpr std::int64_t kCalibrationReportPeriodUs = 100'000;  // progress at 10 Hz

double todayDecimalYear() {
    const std::time_t now = std::time(nullptr);
    std::tm utc{};
    ::gmtime_r(&now, &utc);
    geomag::CalendarDate date;
    date.year = utc.tm_year + 1900;
    date.month = utc.tm_mon + 1;
    date.day = utc.tm_mday;
    date.hour = utc.tm_hour;
    return geomag::decimalYear(date).value_or(2025.0);
}

std::int8_t lcmMagStatus(estimation::MagStatus status) {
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
    }
    return maghead::heading_t::MAG_ABSENT;
}

std::int8_t lcmStage(estimation::EstimatorPhase phase) {
    switch (phase) {
        case estimation::EstimatorPhase::kCalibrating:
            return maghead::heading_t::STAGE_CALIBRATING;
        case estimation::EstimatorPhase::kHeading:
            return maghead::heading_t::STAGE_HEADING;
        default:
            return maghead::heading_t::STAGE_ALIGNING;
    }
}

std::int8_t lcmCalibrationState(estimation::CalibrationStep step) {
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

void copyVector(const Eigen::Vector3d& from, double (&to)[3]) {
    for (int i = 0; i < 3; ++i) to[i] = from[i];
}

}  // namespace

estimation::EstimatorParams estimatorParams(const Config& config) {
    estimation::EstimatorParams params = config.estimation;
    // The filter runs against magnetic north; the declination is added when publishing, so that a
    // new GNSS position changes the true heading without touching the filter.
    params.reference.declination = 0.0;
    params.reference.intensity = config.geomagnetic.intensity_units;  // 0: learn it
    if (config.geomagnetic.source == "fixed")
        params.reference.inclination = degToRad(config.geomagnetic.inclination_deg);
    return params;
}

EstimatorPipeline::EstimatorPipeline(const Config& config)
    : config_(config), params_(estimatorParams(config)), estimator_(params_) {
    if (config_.geomagnetic.source == "fixed") {
        declination_rad_ = degToRad(config_.geomagnetic.declination_deg);
    } else {
        QueuedSample at_configured_place;
        at_configured_place.has_position = true;
        at_configured_place.latitude_deg = config_.geomagnetic.latitude_deg;
        at_configured_place.longitude_deg = config_.geomagnetic.longitude_deg;
        updateDeclination(at_configured_place);
    }
}

void EstimatorPipeline::updateDeclination(const QueuedSample& sample) {
    if (have_position_ && std::abs(sample.latitude_deg - wmm_latitude_deg_) < kWmmRefreshDeg &&
        std::abs(sample.longitude_deg - wmm_longitude_deg_) < kWmmRefreshDeg)
        return;
    const double year =
        config_.geomagnetic.decimal_year > 0.0 ? config_.geomagnetic.decimal_year : todayDecimalYear();
    const auto field = geomag::MagneticModel::wmm2025().field(
        {sample.latitude_deg, sample.longitude_deg, config_.geomagnetic.height_m / 1000.0}, year);
    have_position_ = true;
    wmm_latitude_deg_ = sample.latitude_deg;
    wmm_longitude_deg_ = sample.longitude_deg;
    if (!field) {
        spdlog::warn("World Magnetic Model at {:.4f}, {:.4f} in {:.2f}: {}; keeping declination {:.2f} deg",
                     sample.latitude_deg, sample.longitude_deg, year, geomag::describe(field.error),
                     radToDeg(declination_rad_));
        return;
    }
    declination_rad_ = degToRad(field->declination_deg);
    // Debug level: this runs on the estimator thread (once per km of travel at most).
    spdlog::debug("declination {:.2f} deg from WMM2025 at {:.4f}, {:.4f}", field->declination_deg,
                  sample.latitude_deg, sample.longitude_deg);
}

void EstimatorPipeline::applyCalibration(const CalibrationRecord& record) {
    estimator_.setCalibration(settings::toEstimatorCalibration(record));
}

void EstimatorPipeline::startCalibration() {
    estimator_.startCalibration();
    last_reported_state_ = -1;
    rest_samples_ = 0.0;
    rest_mag_sum_.setZero();
    rest_mag_sq_sum_ = 0.0;
}

bool EstimatorPipeline::abortCalibration() {
    return estimator_.abortCalibration();
}

void EstimatorPipeline::resetFilter() {
    estimator_.reset();
}

bool EstimatorPipeline::fillCalibration(const QueuedSample& sample, const estimation::EstimatorOutput& out,
                                        maghead::calibration_t& report) {
    const bool at_rest = out.is_static;
    // While the procedure runs, and once on the sample where it ends.
    if (estimator_.phase() != estimation::EstimatorPhase::kCalibrating && !out.calibration_finished)
        return false;
    const auto& procedure = estimator_.procedure();
    if (at_rest && sample.imu.has_mag) {
        rest_samples_ += 1.0;
        rest_mag_sum_ += sample.imu.mag;
        rest_mag_sq_sum_ += sample.imu.mag.squaredNorm();
    }
    const int state = lcmCalibrationState(procedure.step());
    const int axis = procedure.requestedAxis() + 1;
    const bool changed = state != last_reported_state_ || axis != last_reported_axis_;
    if (!changed && !out.calibration_finished &&
        sample.imu.device_time_us - last_report_us_ < kCalibrationReportPeriodUs)
        return false;
    last_report_us_ = sample.imu.device_time_us;

    const estimation::Calibration result = procedure.result();
    const auto& filter = procedure.filter();
    const double intensity = filter.fieldIntensity();
    const Eigen::Vector3d hard_iron_std = filter.hardIronStd();
    report.utime = sample.host_utime;
    report.device_id = static_cast<std::int64_t>(device_id_);
    report.state = static_cast<std::int8_t>(state);
    report.axis_up = static_cast<std::int8_t>(axis);
    for (int i = 0; i < 3; ++i) {
        const double target = params_.procedure.good_enough_rel * intensity;
        report.axis_progress[i] = hard_iron_std[i] > 0.0 ? std::min(1.0, target / hard_iron_std[i]) : 0.0;
    }
    copyVector(result.hard_iron, report.hard_iron);
    copyVector(hard_iron_std, report.hard_iron_std);
    copyVector(result.acc_bias, report.accel_bias);
    copyVector(result.gyr_bias, report.gyro_bias);
    if (rest_samples_ > 0.0) {
        // RMS of |m| and of |m - b| over the samples at rest: exact from the running sums.
        const double mean_sq = rest_mag_sq_sum_ / rest_samples_;
        const Eigen::Vector3d mean = rest_mag_sum_ / rest_samples_;
        report.field_norm_before = std::sqrt(mean_sq);
        report.field_norm_after = std::sqrt(
            std::max(0.0, mean_sq - 2.0 * result.hard_iron.dot(mean) + result.hard_iron.squaredNorm()));
    }
    report.field_norm_reference = intensity;
    report.poses_done = static_cast<std::int8_t>(std::min(procedure.posesCounted(), 127));
    report.poses_required = static_cast<std::int8_t>(std::min(procedure.params().min_poses, 127));
    report.hold_elapsed_s = procedure.holdTime();
    report.hold_required_s = procedure.params().hold_s;
    report.interrupted_holds = procedure.interruptedHolds();
    if (changed) report.message = procedure.instruction();  // allocates, but only on a change
    last_reported_state_ = state;
    last_reported_axis_ = axis;
    return true;
}

EstimatorPipeline::Step EstimatorPipeline::process(const QueuedSample& sample, maghead::heading_t& heading,
                                                   maghead::calibration_t& calibration) {
    Step step;
    if (sample.has_position && config_.geomagnetic.source == "wmm" && config_.geomagnetic.use_device_position)
        updateDeclination(sample);

    const estimation::EstimatorOutput& out = estimator_.update(sample.imu);
    step.calibration = fillCalibration(sample, out, calibration);
    if (out.calibration_finished && out.calibration_step == estimation::CalibrationStep::kDone) {
        step.calibration_succeeded = true;
        result_ = settings::toRecord(estimator_.storedCalibration(), device_id_,
                                     settings::isoUtc(sample.host_utime));
    }
    if (!out.valid) return step;

    const Eigen::Quaterniond to_true(Eigen::AngleAxisd(declination_rad_, Eigen::Vector3d::UnitZ()));
    const Eigen::Quaterniond q_nb_true = (to_true * out.q_nb_true).normalized();
    heading.utime = sample.host_utime;
    heading.device_time_us = sample.imu.device_time_us;
    heading.device_id = static_cast<std::int64_t>(device_id_);
    heading.heading_magnetic_deg = wrapDeg360(radToDeg(out.heading_magnetic));
    heading.heading_true_deg = wrapDeg360(radToDeg(out.heading_magnetic + declination_rad_));
    heading.declination_deg = radToDeg(declination_rad_);
    heading.heading_std_deg = radToDeg(out.heading_std);
    step.calibration_heading_std_deg = radToDeg(out.calibration_heading_std);
    heading.roll_deg = radToDeg(out.roll);
    heading.pitch_deg = radToDeg(out.pitch);
    heading.roll_std_deg = radToDeg(out.roll_std);
    heading.pitch_std_deg = radToDeg(out.pitch_std);
    heading.q_nb[0] = q_nb_true.w();
    heading.q_nb[1] = q_nb_true.x();
    heading.q_nb[2] = q_nb_true.y();
    heading.q_nb[3] = q_nb_true.z();
    copyVector(out.gyr_bias, heading.gyro_bias);
    copyVector(out.hard_iron, heading.hard_iron);
    heading.is_static = out.is_static;
    heading.calibrated = out.calibrated;
    heading.stage = lcmStage(out.phase);
    heading.mag_status = lcmMagStatus(out.mag_status);
    heading.mag_norm_ratio = out.mag_norm_ratio;
    heading.mag_dip_error_deg = radToDeg(out.mag_dip_error);
    heading.mag_nis = out.mag_nis;
    step.heading = true;
    return step;
}

}  // namespace maghead::daemon
