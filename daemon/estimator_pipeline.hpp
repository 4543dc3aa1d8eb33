#pragma once

// The estimator thread's work for one sample: the core's Estimator (detector, calibration
// procedure, heading filter) fed from the configuration, and its output as the reports the daemon
// publishes (lcm_codec.hpp turns them into messages). The reference field follows the World
// Magnetic Model at the device's position when it reports one.

#include <cstdint>
#include <limits>
#include <optional>
#include <string>

#include "calibration_store.hpp"
#include "config.hpp"
#include "estimation/estimator.hpp"
#include "estimation/vehicle_calibration.hpp"
#include "queued_sample.hpp"

namespace maghead::daemon {

using settings::CalibrationRecord;
using settings::Config;

/// One estimate, as published: angles in degrees, true north from the declination in use.
struct HeadingReport {
    std::int64_t utime = 0;  ///< the sample's host time, us since the Unix epoch
    std::int64_t device_time_us = 0;
    std::uint64_t device_id = 0;
    double heading_magnetic_deg = 0.0, heading_true_deg = 0.0, declination_deg = 0.0;
    double heading_std_deg = 0.0;
    double roll_deg = 0.0, pitch_deg = 0.0, roll_std_deg = 0.0, pitch_std_deg = 0.0;
    Eigen::Quaterniond q_nb_true = Eigen::Quaterniond::Identity();
    Eigen::Vector3d gyr_bias = Eigen::Vector3d::Zero();   ///< rad/s, sensor frame
    Eigen::Vector3d hard_iron = Eigen::Vector3d::Zero();  ///< a.u., sensor frame
    bool is_static = false;
    bool calibrated = false;
    estimation::EstimatorPhase phase = estimation::EstimatorPhase::kLearningReference;
    estimation::MagStatus mag_status = estimation::MagStatus::kNoSample;
    double mag_norm_ratio = 0.0, mag_dip_error_deg = 0.0, mag_nis = 0.0;
    bool gyro_only = false;  ///< estimation::EstimatorOutput::gyro_only, since and why
    std::int64_t gyro_only_since_us = 0;
    estimation::MagStatus gyro_only_reason = estimation::MagStatus::kNoSample;
    estimation::VehicleLearningEstimate learning;  ///< estimation::EstimatorOutput::learning
    bool learning_applied = false;
    bool misalignment_applied = false;  ///< the heading is turned by learning.misalignment
};

enum class Procedure : std::uint8_t { kThreeAxis, kVehicle };

/// The calibration procedure's progress, as published while it runs and when it ends.
struct CalibrationReport {
    std::int64_t utime = 0;
    std::uint64_t device_id = 0;
    Procedure procedure = Procedure::kThreeAxis;
    /// Three-axis: the procedure's step. Vehicle: kTurn while collecting, kDone or kFailed.
    estimation::CalibrationStep step = estimation::CalibrationStep::kHoldStill;
    int requested_pose = 0;  ///< estimation::upDirection's pose: 0-2 x, y, z up; 3-5 down
    Eigen::Vector3d axis_progress = Eigen::Vector3d::Zero();  ///< 0..1 per hard-iron axis
    Eigen::Vector3d hard_iron = Eigen::Vector3d::Zero(), hard_iron_std = Eigen::Vector3d::Zero();
    Eigen::Vector3d acc_bias = Eigen::Vector3d::Zero(), gyr_bias = Eigen::Vector3d::Zero();
    double field_norm_before = 0.0, field_norm_after = 0.0, field_norm_reference = 0.0;
    int poses_done = 0, poses_required = 0;
    double hold_elapsed_s = 0.0, hold_required_s = 0.0;
    int interrupted_holds = 0;
    std::string message;  ///< the instruction; rewritten only when the step or the pose changes
    // Vehicle procedure only.
    estimation::VehicleCalibrationProgress vehicle;
    double vehicle_remaining_s = 0.0;  ///< NaN: no turning seen yet
    double residual_rel = 0.0, predicted_heading_std_deg = 0.0;
};

class EstimatorPipeline {
public:
    explicit EstimatorPipeline(const Config& config);

    struct Step {
        bool heading = false;                      ///< `heading` holds an estimate to publish
        bool calibration = false;                  ///< `calibration` holds a report to publish
        bool calibration_succeeded = false;        ///< the procedure finished well on this sample
        double calibration_heading_std_deg = 0.0;  ///< the calibration's part of the heading std
        /// learntRecord() holds a learnt vehicle correction worth keeping (calibration.save_learnt)
        bool learnt_to_save = false;
    };
    /// One sample. Writes only fixed-size fields of the reports (no allocation) except the
    /// calibration report's text, which changes only when the procedure's state does, and the
    /// learnt record, made only when it is to be saved.
    Step process(const QueuedSample& sample, HeadingReport& heading, CalibrationReport& calibration);

    void setDeviceId(std::uint64_t device_id) { device_id_ = device_id; }
    void applyCalibration(const CalibrationRecord& record);
    /// A calibration (stored or from a procedure of this run) is in use.
    bool calibrated() const { return estimator_.calibration().valid; }
    void startCalibration();
    /// The in-vehicle calibration, on top of the sensor's calibration in use; the heading goes on
    /// meanwhile, and takes its result when it is done.
    void startVehicleCalibration();
    /// False when no procedure was running.
    bool abortCalibration();
    void resetFilter();
    /// The last successful calibration of this run, as the file stores it.
    std::optional<CalibrationRecord> calibrationResult() const { return result_; }
    /// The calibration in use with the vehicle correction learnt while driving, as the file
    /// stores it: made when process() says learnt_to_save. The learnt correction in use is kept
    /// once it predicts half the heading error of the one kept (the stored vehicle correction, or
    /// the one last kept in this run; at once when there is none); a calibration applied or made
    /// starts this again.
    const std::optional<CalibrationRecord>& learntRecord() const { return learnt_record_; }
    /// At the end of a run: the learnt correction in use when it predicts a smaller heading error
    /// than the one kept; nothing otherwise.
    std::optional<CalibrationRecord> finalLearntRecord(std::int64_t utime);

private:
    void updateDeclination(const QueuedSample& sample);
    bool fillCalibration(const QueuedSample& sample, const estimation::EstimatorOutput& out,
                         CalibrationReport& calibration);
    /// The vehicle procedure's sample; true when `calibration` holds a report to publish.
    bool updateVehicleCalibration(const QueuedSample& sample, CalibrationReport& calibration,
                                  bool& succeeded);
    /// Makes learntRecord() when the learnt correction in use predicts a heading error below
    /// `factor` times the kept one's.
    bool keepLearnt(double factor, std::int64_t utime);

    Config config_;
    estimation::EstimatorParams params_;
    estimation::Estimator estimator_;
    std::uint64_t device_id_ = 0;
    double declination_rad_ = 0.0;
    bool have_position_ = false;
    double wmm_latitude_deg_ = 0.0;
    double wmm_longitude_deg_ = 0.0;

    // The procedure as the person sees it.
    std::optional<estimation::CalibrationStep> last_reported_step_;
    int last_reported_pose_ = -1;
    std::int64_t last_report_us_ = 0;
    // Field norm before and after, over the samples at rest during the procedure.
    double rest_samples_ = 0.0;
    Eigen::Vector3d rest_mag_sum_ = Eigen::Vector3d::Zero();
    double rest_mag_sq_sum_ = 0.0;
    std::optional<CalibrationRecord> result_;
    std::optional<CalibrationRecord> learnt_record_;
    double kept_learnt_std_ = std::numeric_limits<double>::infinity();  // rad, kept in this run
    estimation::VehicleCalibration vehicle_calibration_;
    int last_reported_sectors_ = -1;
};

}  // namespace maghead::daemon
