#pragma once

#include <cstdint>
#include <string>

#include "common/imu_sample.hpp"
#include "estimation/calibration.hpp"
#include "estimation/hard_iron_filter.hpp"
#include "estimation/hold_detector.hpp"

namespace maghead::estimation {

/// What the person calibrating should do now, and how a run ended.
enum class CalibrationStep : std::uint8_t {
    kHoldStill = 0,  ///< put the device down (or hold it) still, with axis `requestedAxis()` up
    kHolding = 1,    ///< a hold is running: keep still
    kTurn = 2,       ///< the hold is done: turn the device so that `requestedAxis()` points up
    kDone = 3,       ///< result() is valid
    kFailed = 4,     ///< see failure()
};

enum class CalibrationFailure : std::uint8_t {
    kNone = 0,
    kTimeout = 1,           ///< not good enough within timeout_s
    kHardIronTooLarge = 3,  ///< |b_hi| above max_hard_iron_rel of the field
    kFieldOutOfBounds = 4,  ///< learnt intensity too far from the expected one
    kAccBiasTooLarge = 5,   ///< |b_a| above max_acc_bias
    kGyrBiasTooLarge = 6,   ///< |b_g| above max_gyr_bias
};
const char* toString(CalibrationStep step);
const char* toString(CalibrationFailure failure);
/// The failure in plain words for the person, with what to do.
const char* describe(CalibrationFailure failure);
/// The up direction of a pose in the sensor frame: 0, 1, 2 for x, y, z up; 3, 4, 5 for them down.
Vec3 upDirection(int pose);

/// Where a procedure stands: what the person is asked to do and how far it got. A value, so the
/// estimator can hand it out with every sample (no allocation).
struct CalibrationProgress {
    CalibrationStep step = CalibrationStep::kHoldStill;
    CalibrationFailure failure = CalibrationFailure::kNone;
    int requested_axis = 2;  ///< the pose to take next (upDirection())
    int poses_counted = 0;
    int poses_required = 0;             ///< CalibrationProcedureParams::min_poses
    double hold_s = 0.0;                ///< time in the current hold
    double hold_required_s = 0.0;       ///< CalibrationProcedureParams::hold_s
    int interrupted_holds = 0;          ///< holds the device's motion started over
    double elapsed_s = 0.0;             ///< since the procedure's first sample
    Vec3 hard_iron_std = Vec3::Zero();  ///< stage 1's, mag units (zero before it starts)
    Vec3 axis_progress = Vec3::Zero();  ///< per axis, good_enough_rel F / std, at most 1
    double field_intensity = 0.0;       ///< stage 1's learnt F, mag units
};

/// The calibration procedure on top of stage 1: one explicit state machine (ArduPilot's
/// lesson), one function (setStep / fail) that changes the status, each failure named.
/// A pose counts when the device has been static for hold_s with its up direction at least
/// min_pose_separation away from every pose counted before. After each pose the procedure asks
/// for the sensor axis whose hard iron is the least known (the paper's order x, y, z falls out
/// of it). It is done when at least min_poses poses are counted and every hard-iron std is
/// below good_enough_rel of the field; then the result is checked against sane bounds.
struct CalibrationProcedureParams {
    double hold_s = 30.0;  ///< s, static time per pose. Default 30 (the paper: 120)
    double max_interruption_s =
        1.0;            ///< s, a motion this short pauses a hold; longer starts the pose over. Default 1
    int min_poses = 3;  ///< Default 3
    double min_pose_separation = 0.7;      ///< rad (40 deg) between up directions. Default 0.7
    double timeout_s = 900.0;              ///< s, from the first sample. Default 900
    double good_enough_rel = 0.001;        ///< hard-iron std per axis, fraction of F. Default 0.001
    double max_hard_iron_rel = 10.0;       ///< |b_hi| / F at most. Default 10
    double expected_intensity = 0.0;       ///< mag units; <= 0: not checked. Default 0
    double intensity_tolerance_rel = 0.3;  ///< |F_learnt / F_expected - 1| at most. Default 0.3
    double max_acc_bias = 0.5;             ///< m/s^2. Default 0.5
    double max_gyr_bias = 0.1;             ///< rad/s. Default 0.1
    HoldDetectorParams hand;               ///< to tell a trembling hand from motion
    double trembling_s = 3.0;              ///< s still by hand and never static before saying so. Default 3
};

class CalibrationProcedure {
public:
    explicit CalibrationProcedure(const CalibrationProcedureParams& params = {},
                                  const HardIronFilterParams& filter_params = {});

    /// One sample and the static detector's verdict; returns the step after it.
    CalibrationStep update(const ImuSample& sample, bool at_rest);

    CalibrationStep step() const { return step_; }
    CalibrationFailure failure() const { return failure_; }
    /// The pose to take next for kHoldStill / kTurn: 0, 1, 2 for the x, y, z axis up, 3, 4, 5 for
    /// it down (upDirection()). Always a direction not yet held.
    int requestedAxis() const { return requested_axis_; }
    int posesCounted() const { return pose_count_; }
    /// The up direction (sensor frame, unit) of counted pose i, 0 <= i < posesCounted().
    const Vec3& countedPoseUp(int i) const { return poses_[i]; }
    /// Holds that the device's motion interrupted for longer than max_interruption_s.
    int interruptedHolds() const { return interrupted_holds_; }
    /// No hold starts because the device, still by hand, trembles more than the static detector
    /// allows (for trembling_s at least).
    bool trembling() const { return trembling_s_ >= params_.trembling_s; }
    const CalibrationProcedureParams& params() const { return params_; }
    double holdTime() const { return hold_time_; }
    double elapsed() const { return elapsed_; }
    /// A sentence for the person (allocates: not for the per-sample path).
    std::string instruction() const;
    CalibrationProgress progress() const;

    /// Valid once step() == kDone (and readable before, for progress displays).
    Calibration result() const;
    /// Attitude q_ns against magnetic north at the last sample (for stage 2 to start from).
    Quat attitudeMagnetic() const { return filter_.attitudeMagnetic(); }
    const HardIronFilter& filter() const { return filter_; }

    void reset();

private:
    void setStep(CalibrationStep step);
    void fail(CalibrationFailure failure);
    bool poseIsNew(const Vec3& up) const;
    void finishPose(const Vec3& up);
    void checkResult();
    int nextPose() const;

    static constexpr int kMaxPoses = 16;
    CalibrationProcedureParams params_;
    HardIronFilter filter_;
    HoldDetector hand_;
    double trembling_s_ = 0.0;  // still by hand (HoldDetector) and not static, this long
    CalibrationStep step_ = CalibrationStep::kHoldStill;
    CalibrationFailure failure_ = CalibrationFailure::kNone;
    int requested_axis_ = 2;
    Vec3 poses_[kMaxPoses];
    int pose_count_ = 0;
    int interrupted_holds_ = 0;
    Vec3 hold_up_ = Vec3::UnitZ();
    double hold_time_ = 0.0;
    double interruption_ = 0.0;
    double elapsed_ = 0.0;
    std::int64_t last_time_us_ = 0;
    bool started_ = false;
};

}  // namespace maghead::estimation
