#include "estimator_pipeline.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>

#include "common/angles.hpp"
#include "geomag/wmm.hpp"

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

// The configuration's estimator parameters with the reference field its geomagnetic section gives.
estimation::EstimatorParams pipelineParams(const Config& config) {
    estimation::EstimatorParams params = settings::estimatorParams(config);
    // The pipeline sets the declination (fixed, or the WMM's at the configured place and then at
    // the device's position) with Estimator::setDeclination, which leaves the filter alone.
    params.reference.declination = 0.0;
    params.reference.intensity = config.geomagnetic.intensity_units;  // 0: learn it
    if (config.geomagnetic.source == settings::GeomagneticSource::kFixed)
        params.reference.inclination = degToRad(config.geomagnetic.inclination_deg);
    return params;
}

}  // namespace

EstimatorPipeline::EstimatorPipeline(const Config& config)
    : config_(config),
      params_(pipelineParams(config)),
      estimator_(params_),
      vehicle_calibration_(params_.vehicle_calibration) {
    if (config_.geomagnetic.source == settings::GeomagneticSource::kFixed) {
        declination_rad_ = degToRad(config_.geomagnetic.declination_deg);
    } else {
        QueuedSample at_configured_place;
        at_configured_place.has_position = true;
        at_configured_place.latitude_deg = config_.geomagnetic.latitude_deg;
        at_configured_place.longitude_deg = config_.geomagnetic.longitude_deg;
        updateDeclination(at_configured_place);
    }
    estimator_.setDeclination(declination_rad_);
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
    estimator_.setDeclination(declination_rad_);
    // Debug level: this runs on the estimator thread (once per km of travel at most).
    spdlog::debug("declination {:.2f} deg from WMM2025 at {:.4f}, {:.4f}", field->declination_deg,
                  sample.latitude_deg, sample.longitude_deg);
}

void EstimatorPipeline::applyCalibration(const CalibrationRecord& record) {
    estimator_.setCalibration(settings::toEstimatorCalibration(record));
    kept_learnt_std_ = std::numeric_limits<double>::infinity();
}

bool EstimatorPipeline::keepLearnt(double factor, std::int64_t utime) {
    const estimation::EstimatorOutput& out = estimator_.output();
    if (!config_.calibration.save_learnt || device_id_ == 0 || !out.learning_applied) return false;
    const estimation::VehicleCorrection& stored = estimator_.storedCalibration().vehicle;
    const double kept = std::min(kept_learnt_std_, stored.valid && stored.madeWith(params_.heading.mounting)
                                                       ? stored.predicted_heading_std
                                                       : std::numeric_limits<double>::infinity());
    const double learnt_std = out.learning.predicted_heading_std;
    if (!(learnt_std < factor * kept)) return false;
    const std::optional<estimation::Calibration> learnt = estimator_.learntCalibration();
    if (!learnt) return false;
    kept_learnt_std_ = learnt_std;
    learnt_record_ = settings::toRecord(*learnt, device_id_, settings::isoUtc(utime));
    return true;
}

std::optional<CalibrationRecord> EstimatorPipeline::finalLearntRecord(std::int64_t utime) {
    if (!keepLearnt(1.0, utime)) return std::nullopt;
    return learnt_record_;
}

void EstimatorPipeline::startVehicleCalibration() {
    const estimation::Calibration& sensor = estimator_.storedCalibration();
    vehicle_calibration_.start(sensor, params_.heading.mounting,
                               estimation::vehicleCalibrationReference(params_, sensor));
    last_reported_sectors_ = -1;
    last_report_us_ = 0;
}

bool EstimatorPipeline::updateVehicleCalibration(const QueuedSample& sample, CalibrationReport& report,
                                                 bool& succeeded) {
    using estimation::VehicleCalibrationStep;
    if (vehicle_calibration_.progress().step != VehicleCalibrationStep::kCollecting) return false;
    vehicle_calibration_.update(sample.imu);
    const estimation::VehicleCalibrationProgress& progress = vehicle_calibration_.progress();
    const bool finished = progress.step != VehicleCalibrationStep::kCollecting;
    const bool changed = finished || progress.sectors_covered != last_reported_sectors_;
    if (!changed && sample.imu.device_time_us - last_report_us_ < kCalibrationReportPeriodUs) return false;
    last_report_us_ = sample.imu.device_time_us;
    report.utime = sample.host_utime;
    report.device_id = device_id_;
    report.procedure = Procedure::kVehicle;
    report.vehicle = progress;
    // At the rate of turning so far (the samples kept are store_step_rad apart).
    const double turned = progress.samples * vehicle_calibration_.params().store_step_rad;
    report.vehicle_remaining_s = turned > 0.0 ? progress.remaining_turn_rad * progress.elapsed_s / turned
                                              : std::numeric_limits<double>::quiet_NaN();
    report.residual_rel = vehicle_calibration_.quality().residual_rel;
    report.predicted_heading_std_deg = radToDeg(vehicle_calibration_.quality().predicted_heading_std);
    const estimation::Calibration& result = vehicle_calibration_.result();
    report.hard_iron = result.hard_iron;
    report.hard_iron_std = result.hard_iron_std;
    char text[256];
    if (progress.step == VehicleCalibrationStep::kDone) {
        report.step = estimation::CalibrationStep::kDone;
        estimator_.setCalibration(result);
        kept_learnt_std_ = std::numeric_limits<double>::infinity();
        result_ = settings::toRecord(result, device_id_, settings::isoUtc(sample.host_utime));
        succeeded = true;
        std::snprintf(
            text, sizeof text,
            "vehicle calibration done: residual %.2f %% of the field, predicted heading error %.2f deg",
            100.0 * report.residual_rel, report.predicted_heading_std_deg);
    } else if (progress.step == VehicleCalibrationStep::kFailed) {
        report.step = estimation::CalibrationStep::kFailed;
        std::snprintf(text, sizeof text, "vehicle calibration failed: %s (%s)",
                      estimation::toString(progress.failure), vehicle_calibration_.failureDetail());
    } else {
        report.step = estimation::CalibrationStep::kTurn;
        if (std::isfinite(report.vehicle_remaining_s))
            std::snprintf(text, sizeof text,
                          "keep turning, left and right: %d of 8 sectors, about %.0f s more",
                          progress.sectors_covered, report.vehicle_remaining_s);
        else
            std::snprintf(text, sizeof text,
                          "drive circles, two to the left and two to the right: %d of 8 sectors",
                          progress.sectors_covered);
    }
    // Allocates, but only when the sectors covered or the step change.
    if (changed) report.message = text;
    last_reported_sectors_ = progress.sectors_covered;
    return true;
}

void EstimatorPipeline::startCalibration() {
    vehicle_calibration_.stop();
    estimator_.startCalibration();
    last_reported_step_.reset();
    rest_samples_ = 0.0;
    rest_mag_sum_.setZero();
    rest_mag_sq_sum_ = 0.0;
}

bool EstimatorPipeline::abortCalibration() {
    const bool vehicle =
        vehicle_calibration_.progress().step == estimation::VehicleCalibrationStep::kCollecting;
    vehicle_calibration_.stop();
    return estimator_.abortCalibration() || vehicle;
}

void EstimatorPipeline::resetFilter() {
    estimator_.reset();
}

bool EstimatorPipeline::fillCalibration(const QueuedSample& sample, const estimation::EstimatorOutput& out,
                                        CalibrationReport& report) {
    const bool at_rest = out.is_static;
    // While the procedure runs, and once on the sample where it ends.
    if (estimator_.phase() != estimation::EstimatorPhase::kCalibrating && !out.calibration_finished)
        return false;
    const estimation::CalibrationProgress& progress = out.calibration;
    if (at_rest && sample.imu.has_mag) {
        rest_samples_ += 1.0;
        rest_mag_sum_ += sample.imu.mag;
        rest_mag_sq_sum_ += sample.imu.mag.squaredNorm();
    }
    const estimation::CalibrationStep step = progress.step;
    const int pose = progress.requested_axis;
    const bool changed = step != last_reported_step_ || pose != last_reported_pose_;
    if (!changed && !out.calibration_finished &&
        sample.imu.device_time_us - last_report_us_ < kCalibrationReportPeriodUs)
        return false;
    last_report_us_ = sample.imu.device_time_us;

    const estimation::Calibration result = estimator_.calibrationResult();
    report.utime = sample.host_utime;
    report.device_id = device_id_;
    report.procedure = Procedure::kThreeAxis;
    report.vehicle = {};
    report.vehicle_remaining_s = report.residual_rel = report.predicted_heading_std_deg = 0.0;
    report.step = step;
    report.requested_pose = pose;
    report.hard_iron_std = progress.hard_iron_std;
    report.axis_progress = progress.axis_progress;
    report.hard_iron = result.hard_iron;
    report.acc_bias = result.acc_bias;
    report.gyr_bias = result.gyr_bias;
    if (rest_samples_ > 0.0) {
        // RMS of |m| and of |m - b| over the samples at rest: exact from the running sums.
        const double mean_sq = rest_mag_sq_sum_ / rest_samples_;
        const Eigen::Vector3d mean = rest_mag_sum_ / rest_samples_;
        report.field_norm_before = std::sqrt(mean_sq);
        report.field_norm_after = std::sqrt(
            std::max(0.0, mean_sq - 2.0 * result.hard_iron.dot(mean) + result.hard_iron.squaredNorm()));
    }
    report.field_norm_reference = progress.field_intensity;
    report.poses_done = progress.poses_counted;
    report.poses_required = progress.poses_required;
    report.hold_elapsed_s = progress.hold_s;
    report.hold_required_s = progress.hold_required_s;
    report.interrupted_holds = progress.interrupted_holds;
    if (changed) report.message = estimator_.calibrationInstruction();  // allocates, but only on a change
    last_reported_step_ = step;
    last_reported_pose_ = pose;
    return true;
}

EstimatorPipeline::Step EstimatorPipeline::process(const QueuedSample& sample, HeadingReport& heading,
                                                   CalibrationReport& calibration) {
    Step step;
    if (sample.has_position && config_.geomagnetic.source == settings::GeomagneticSource::kWmm &&
        config_.geomagnetic.use_device_position)
        updateDeclination(sample);

    const estimation::EstimatorOutput& out = estimator_.update(sample.imu);
    step.calibration = fillCalibration(sample, out, calibration) ||
                       updateVehicleCalibration(sample, calibration, step.calibration_succeeded);
    if (out.calibration_finished && out.calibration.step == estimation::CalibrationStep::kDone) {
        step.calibration_succeeded = true;
        kept_learnt_std_ = std::numeric_limits<double>::infinity();
        result_ = settings::toRecord(estimator_.storedCalibration(), device_id_,
                                     settings::isoUtc(sample.host_utime));
    }
    if (!out.valid) return step;

    heading.utime = sample.host_utime;
    heading.device_time_us = sample.imu.device_time_us;
    heading.device_id = device_id_;
    heading.heading_magnetic_deg = wrapDeg360(radToDeg(out.heading_magnetic));
    heading.heading_true_deg = wrapDeg360(radToDeg(out.heading_true));
    heading.declination_deg = radToDeg(declination_rad_);
    heading.heading_std_deg = radToDeg(out.heading_std);
    step.calibration_heading_std_deg = radToDeg(out.calibration_heading_std);
    heading.roll_deg = radToDeg(out.roll);
    heading.pitch_deg = radToDeg(out.pitch);
    heading.roll_std_deg = radToDeg(out.roll_std);
    heading.pitch_std_deg = radToDeg(out.pitch_std);
    heading.q_nb_true = out.q_nb_true;
    heading.gyr_bias = out.gyr_bias;
    heading.hard_iron = out.hard_iron;
    heading.is_static = out.is_static;
    heading.calibrated = out.calibrated;
    heading.phase = out.phase;
    heading.mag_status = out.mag_status;
    heading.mag_norm_ratio = out.mag_norm_ratio;
    heading.mag_dip_error_deg = radToDeg(out.mag_dip_error);
    heading.mag_nis = out.mag_nis;
    heading.gyro_only = out.gyro_only;
    heading.gyro_only_since_us = out.gyro_only_since_us;
    heading.gyro_only_reason = out.gyro_only_reason;
    heading.learning = out.learning;
    heading.learning_applied = out.learning_applied;
    heading.misalignment_applied = out.misalignment_applied;
    step.heading = true;
    // Kept when it comes into use and each time its predicted error halves: a few saves a drive.
    step.learnt_to_save = keepLearnt(0.5, sample.host_utime);
    return step;
}

}  // namespace maghead::daemon
