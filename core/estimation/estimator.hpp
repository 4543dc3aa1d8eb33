#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>

#include "common/imu_sample.hpp"
#include "estimation/calibration.hpp"
#include "estimation/calibration_procedure.hpp"
#include "estimation/heading_filter.hpp"
#include "estimation/online_hard_iron.hpp"
#include "estimation/static_detector.hpp"
#include "estimation/vehicle_calibration.hpp"
#include "estimation/vehicle_learning.hpp"

namespace maghead::estimation {

/// Where the heading filter's reference field comes from.
struct ReferenceParams {
    /// F in mag units; <= 0: from the calibration if there is one, else learnt at the first rest.
    double intensity = 0.0;
    /// I, rad; NaN: as the intensity.
    double inclination = std::numeric_limits<double>::quiet_NaN();
    double declination = 0.0;      ///< D, rad (true heading = magnetic + D). Default 0
    double learn_rest_s = 1.0;     ///< s of rest averaged to learn the field. Default 1
    double learn_give_up_s = 5.0;  ///< s without rest after which the first learn_rest_s are used. Default 5
};

/// When the online hard-iron filter runs and feeds the heading filter's calibration.
enum class OnlineHardIronUse : std::uint8_t {
    kOff = 0,
    kFreeModeOnly = 1,  ///< in MotionMode::kFree (3-D motion turns the field); Default
    kAlways = 2,
};

struct OnlineHardIronWiring {
    OnlineHardIronUse use = OnlineHardIronUse::kFreeModeOnly;  ///< Default kFreeModeOnly
    /// A converged estimate farther than this fraction of the field from the last calibration's
    /// hard iron (zero without one) replaces it; one nearer restores that calibration. So an
    /// attached magnet (BROAD 32: 1.3 F) is taken and its removal undone, while the filter's own
    /// error on an undisturbed sensor (up to ~0.05 F on BROAD) changes nothing. Default 0.1
    double apply_rel = 0.1;
    /// An estimate in use is updated when the filter's has moved by this fraction of F. Default 0.01
    double refine_rel = 0.01;
    OnlineHardIronParams filter;
};

/// How the calibration's own uncertainty enters the published heading std: a hard-iron error
/// db turns the heading by about |db| / H (H the horizontal field), whatever the filter's
/// statistics say, so heading_std = hypot(filter std, atan(sigma_b / H)).
struct CalibrationUncertaintyParams {
    /// sigma_b without any calibration, as a fraction of F: the hard iron of an IMU near motors
    /// and batteries is easily of the order of the field itself. Default 0.5
    double uncalibrated_hard_iron_rel = 0.5;
    /// The field's dip in the filter's attitude minus the reference's, averaged over the used
    /// readings of about this long (s), is taken as a heading uncertainty of the same angle: a
    /// distortion the calibration left shows in the dip as well as across it, where it turns the
    /// heading, and the filter, which takes each reading's error as independent, cannot see it.
    /// 0: off. Default 5
    double dip_mismatch_time_s = 5.0;
};

/// When the heading is said to come from the gyro alone.
struct MagHealthParams {
    /// s without a magnetometer reading used (all rejected, or none came) after which the heading
    /// is labelled gyro-only. Default 3
    double gyro_only_after_s = 3.0;
};

struct EstimatorParams {
    StaticDetectorParams detector;
    HardIronFilterParams stage1;
    CalibrationProcedureParams procedure;
    HeadingFilterParams heading;  ///< stage 2, the heading filter
    ReferenceParams reference;
    bool calibrate_first = false;  ///< run the calibration procedure until done, then stage 2
    OnlineHardIronWiring online_hard_iron;
    CalibrationUncertaintyParams calibration_uncertainty;
    MagHealthParams mag_health;
    VehicleCalibrationParams vehicle_calibration;  ///< the in-vehicle procedure (run beside the estimator)
    VehicleLearningParams vehicle_learning;        ///< learning while driving (vehicle mode)
};

/// The field the in-vehicle procedure fits to: the configured one where set, else the one the
/// sensor calibration (stage 1) measured.
VehicleReference vehicleCalibrationReference(const EstimatorParams& params, const Calibration& sensor);

/// The estimator's phases. Every change goes through Estimator::enterPhase():
///
///   kLearningReference --reference known--> kHeading
///   any phase --startCalibration()--> kCalibrating
///   kCalibrating --procedure done--> kHeading (on the new calibration)
///   kCalibrating --procedure failed, abortCalibration()--> kLearningReference (on the calibration
///                                                          in use before: the heading goes on)
///   any phase --reset()--> kLearningReference (on the stored calibration)
enum class EstimatorPhase : std::uint8_t {
    kCalibrating = 0,        ///< the procedure runs; the attitude is stage 1's
    kLearningReference = 1,  ///< waiting for a rest to learn the field; no attitude yet
    kHeading = 2,            ///< stage 2 runs
};
const char* toString(EstimatorPhase phase);

/// One estimate per input sample.
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct EstimatorOutput {
    std::int64_t device_time_us = 0;
    EstimatorPhase phase = EstimatorPhase::kLearningReference;
    bool valid = false;                 ///< an attitude exists
    Quat q_nb_true = Quat::Identity();  ///< body to NED, true north
    Quat q_ns_true = Quat::Identity();  ///< sensor to NED, true north
    double heading_true = 0.0;          ///< rad, (-pi, pi]
    double heading_magnetic = 0.0;      ///< rad
    double heading_std = 0.0;           ///< rad: the filter's and the calibration's uncertainty together
    /// rad: the calibration's part alone: its own uncertainty, the distortion it left (the
    /// recent mean dip mismatch, CalibrationUncertaintyParams::dip_mismatch_time_s), in vehicle
    /// mode the car's iron until a vehicle correction is in use, and what a replaced one left
    double calibration_heading_std = 0.0;
    /// rad: the heading filter's own part of heading_std (the rest is calibration_heading_std)
    double filterHeadingStd() const {
        return std::sqrt(
            std::max(0.0, heading_std * heading_std - calibration_heading_std * calibration_heading_std));
    }
    double roll = 0.0, pitch = 0.0;  ///< rad
    double roll_std = 0.0, pitch_std = 0.0;
    bool is_static = false;
    MagStatus mag_status = MagStatus::kNoSample;
    // What the heading filter applied and measured on this sample, as it decided with it.
    bool calibrated = false;        ///< a calibration (stored, procedure or online) is applied
    Vec3 hard_iron = Vec3::Zero();  ///< the hard iron removed, mag units, sensor frame
    Vec3 gyr_bias = Vec3::Zero();   ///< the whole gyro bias estimate, rad/s, sensor frame
    double mag_norm_ratio = kNaN;   ///< |m - b| / F, NaN without a magnetometer reading in kHeading
    double mag_dip_error = kNaN;    ///< the field's dip in the filter's attitude minus I, rad
    double mag_nis = kNaN;          ///< NIS of the reading, NaN when not computed
    /// In kHeading: no magnetometer reading (nor GNSS course) used for more than
    /// mag_health.gyro_only_after_s, so the heading comes from the gyro alone since
    /// gyro_only_since_us (the device time of the last one used, or of the filter's start), for
    /// gyro_only_reason: the last rejection's reason (kWithheld while the course leads), kNoSample
    /// when no reading came.
    bool gyro_only = false;
    std::int64_t gyro_only_since_us = 0;
    MagStatus gyro_only_reason = MagStatus::kNoSample;
    /// Where the calibration procedure stands (the last one run; unchanged outside kCalibrating).
    CalibrationProgress calibration;
    /// The procedure ended on this sample (calibration.step says how: kDone or kFailed).
    bool calibration_finished = false;
    /// The online hard-iron filter's state (kNotInitialized when it does not run).
    OnlineHardIronQuality online_hard_iron = OnlineHardIronQuality::kNotInitialized;
    /// Learning while driving (vehicle mode): its estimate, whether its correction is the one
    /// applied, and whether the heading is turned by its misalignment (apply_misalignment).
    VehicleLearningEstimate learning;
    bool learning_applied = false;
    bool misalignment_applied = false;
};

/// The whole estimation chain for one IMU, as the daemon and maghead-offline run it:
/// detector -> (calibration procedure, stage 1) -> reference -> heading filter (stage 2).
/// No I/O, no clocks, no allocation per sample.
class Estimator {
public:
    explicit Estimator(const EstimatorParams& params);

    /// Use a stored calibration (instead of, or before, running the procedure). Its vehicle
    /// correction applies to every magnetometer sample before stage 2 when it was made with
    /// heading.mounting, and is dropped otherwise (vehicleCorrectionApplied() says which). While
    /// the heading runs on a field learnt from the data, the calibration's field replaces it.
    void setCalibration(const Calibration& calibration);
    bool vehicleCorrectionApplied() const { return vehicle_applied_; }
    /// Starts (or restarts) the calibration procedure; stage 2 resumes once it is done.
    void startCalibration();
    /// Stops a running procedure; the previous calibration stays; stage 2 restarts. False when no
    /// procedure was running.
    bool abortCalibration();
    /// A new reference field (e.g. the WMM at a new GNSS position). Fields <= 0 / NaN keep
    /// learning from the data as in ReferenceParams. A changed intensity or inclination starts
    /// the fit of the turns and the learning while driving again on it.
    void setReference(const ReferenceParams& reference);
    /// A new declination (rad): turns the true heading and attitude from the next sample on and
    /// changes nothing else (the filter runs against magnetic north).
    void setDeclination(double declination);
    /// Back to the state after construction, on the stored calibration (the last one given or
    /// produced by the procedure; an online hard-iron estimate is dropped). A running procedure
    /// is stopped.
    void reset();

    /// One estimate per sample; the reference stays valid until the next call.
    const EstimatorOutput& update(const ImuSample& sample);
    const EstimatorOutput& output() const { return output_; }
    /// The procedure's result so far (valid once its step is kDone).
    Calibration calibrationResult() const { return procedure_.result(); }
    /// What the procedure asks of the person now, in a sentence (allocates: on a change only).
    std::string calibrationInstruction() const { return procedure_.instruction(); }

    EstimatorPhase phase() const { return phase_; }
    /// The calibration applied now (the stored one, or an online hard-iron estimate on top).
    const Calibration& calibration() const { return calibration_; }
    /// The last calibration given or produced by the procedure: what reset() returns to.
    const Calibration& storedCalibration() const { return stored_calibration_; }
    /// While the learnt vehicle correction is the one applied: the stored calibration with it in
    /// place of the stored vehicle correction, what the next start should begin from.
    std::optional<Calibration> learntCalibration() const {
        if (!learning_applied_) return std::nullopt;
        Calibration learnt = stored_calibration_;
        learnt.vehicle = calibration_.vehicle;
        return learnt;
    }
    bool onlineHardIronEnabled() const;
    /// Times the online hard-iron estimate changed the calibration.
    int onlineHardIronApplied() const { return online_hard_iron_applied_; }
    /// The reference the heading filter runs against (valid in kHeading).
    const HeadingReference& reference() const { return heading_.reference(); }

private:
    /// The one place the phase changes, with what entering each phase does.
    void enterPhase(EstimatorPhase next);
    bool learnReference(const ImuSample& sample, bool at_rest, double dt);
    /// The heading std that the hard iron's uncertainty alone gives (CalibrationUncertaintyParams).
    double calibrationHeadingStd() const;
    /// Before the correction in use is replaced: its error stays in the heading for a while.
    void carryCalibrationError();
    /// What the magnetometer's heading may be off by, rad^2: its calibration's error and the
    /// distortion the used readings' dip shows.
    double magnetometerHeadingVariance() const;
    /// A GNSS course while no vehicle correction is in use: when the magnetometer's calibration
    /// (the car's iron not yet learnt) is worse than the course with the misalignment's prior,
    /// the course leads the heading and the magnetometer is withheld, until a vehicle correction
    /// is in use or the gyro's drift makes the magnetometer the better (releaseCourseLead).
    /// True when the course was used.
    bool leadByCourse();
    void releaseCourseLead();
    /// Follows the used readings' dip mismatch (dip_mismatch_time_s).
    void trackDipMismatch(double dt);
    void updateOnlineHardIron(const ImuSample& sample, bool at_rest);
    void startHeading(const HeadingReference& reference, const ImuSample& sample, const Quat* q_ns_magnetic);

    /// This sample's estimate into output_: the detector, both stages, what they say.
    void computeOutput(const ImuSample& sample);
    bool anyCalibration() const { return calibration_.valid || vehicle_applied_; }
    /// The reference's vertical part is given (configured or the WMM), not learnt from the data.
    bool verticalKnown() const {
        return params_.reference.intensity > 0.0 && std::isfinite(params_.reference.inclination);
    }
    bool learningEnabled() const {
        return params_.vehicle_learning.enabled && params_.heading.mode == MotionMode::kVehicle;
    }
    /// Learning while driving on this sample (raw: before the vehicle correction), after stage 2.
    void updateLearning(const ImuSample& raw);
    /// While no vehicle correction is in use: the in-vehicle calibration's fit on the drive's own
    /// turns (vehicle_learning.calibrate_from_turns); once done, the learning starts again from
    /// it and it is the correction in use, as a learnt one.
    void calibrateFromTurns(const ImuSample& raw);
    /// The applied vehicle correction, in the sensor frame as update() uses it.
    void applyVehicleCorrection(const VehicleCorrection& vehicle);
    /// `vehicle` becomes the correction in use, the heading filter's too.
    void useVehicleCorrection(const VehicleCorrection& vehicle);
    /// The output turned by the learnt misalignment (apply_misalignment).
    void applyMisalignment(EstimatorOutput& out) const;

    EstimatorParams params_;
    EstimatorOutput output_;
    StaticDetector detector_;
    CalibrationProcedure procedure_;
    CalibrationProgress calibration_progress_;  // the procedure's, as of its last sample
    HeadingFilter heading_;
    Calibration calibration_;
    Calibration stored_calibration_;
    EstimatorPhase phase_ = EstimatorPhase::kLearningReference;
    std::int64_t last_time_us_ = 0;
    bool started_ = false;
    bool reference_from_data_ = false;  // the heading's field was learnt from uncalibrated readings
    // Learning the field: sums over the current rest (sensor frame, corrected).
    Vec3 learn_acc_sum_ = Vec3::Zero();
    Vec3 learn_mag_sum_ = Vec3::Zero();
    int learn_count_ = 0;
    double learn_rest_time_ = 0.0;
    double learn_elapsed_ = 0.0;
    // The vehicle correction in the sensor frame: m <- K (m - b - o) + b (b: stage 1's hard iron,
    // which the filters subtract themselves).
    bool vehicle_applied_ = false;
    Mat3 vehicle_soft_iron_s_ = Mat3::Identity();
    Vec3 vehicle_offset_s_ = Vec3::Zero();
    // The magnetometer's health in kHeading.
    std::int64_t last_heading_observation_us_ = 0;  // the last magnetometer reading or GNSS course used
    MagStatus last_mag_rejection_ = MagStatus::kNoSample;
    double mean_dip_mismatch_ = 0.0;  // rad, over the used readings (dip_mismatch_time_s)
    // calibrationHeadingStd()'s last hard iron over horizontal field and its atan: the ratio moves
    // with the online hard iron's updates, a few times a second, and is read on every sample.
    mutable double calibration_ratio_ = std::numeric_limits<double>::quiet_NaN();
    mutable double calibration_angle_ = std::numeric_limits<double>::quiet_NaN();
    // Learning while driving.
    VehicleLearning learning_;
    bool learning_applied_ = false;
    VehicleCalibration turn_calibration_;
    double last_dt_ = 0.0;
    // Online hard iron.
    OnlineHardIron online_hard_iron_;
    int online_hard_iron_applied_ = 0;
};

}  // namespace maghead::estimation
