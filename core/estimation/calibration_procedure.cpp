#include "estimation/calibration_procedure.hpp"

#include <algorithm>
#include <cmath>

namespace maghead::estimation {

const char* toString(CalibrationStep step) {
    switch (step) {
        case CalibrationStep::kHoldStill:
            return "hold_still";
        case CalibrationStep::kHolding:
            return "holding";
        case CalibrationStep::kTurn:
            return "turn";
        case CalibrationStep::kDone:
            return "done";
        case CalibrationStep::kFailed:
            return "failed";
    }
    return "unknown";
}

const char* toString(CalibrationFailure failure) {
    switch (failure) {
        case CalibrationFailure::kNone:
            return "none";
        case CalibrationFailure::kTimeout:
            return "timeout";
        case CalibrationFailure::kHardIronTooLarge:
            return "hard_iron_too_large";
        case CalibrationFailure::kFieldOutOfBounds:
            return "field_out_of_bounds";
        case CalibrationFailure::kAccBiasTooLarge:
            return "acc_bias_too_large";
        case CalibrationFailure::kGyrBiasTooLarge:
            return "gyr_bias_too_large";
    }
    return "unknown";
}

CalibrationProcedure::CalibrationProcedure(const CalibrationProcedureParams& params,
                                           const HardIronFilterParams& filter_params)
    : params_(params), filter_(filter_params), hand_(params.hand) {
    reset();
}

void CalibrationProcedure::reset() {
    filter_.reset();
    hand_.reset();
    trembling_s_ = 0.0;
    step_ = CalibrationStep::kHoldStill;
    failure_ = CalibrationFailure::kNone;
    requested_axis_ = 2;
    pose_count_ = 0;
    interrupted_holds_ = 0;
    hold_time_ = 0.0;
    elapsed_ = 0.0;
    last_time_us_ = 0;
    started_ = false;
}

void CalibrationProcedure::setStep(CalibrationStep step) {
    step_ = step;
    if (step != CalibrationStep::kHolding) hold_time_ = 0.0;
    interruption_ = 0.0;
}

void CalibrationProcedure::fail(CalibrationFailure failure) {
    failure_ = failure;
    setStep(CalibrationStep::kFailed);
}

bool CalibrationProcedure::poseIsNew(const Vec3& up) const {
    const double min_cos = std::cos(params_.min_pose_separation);
    for (int i = 0; i < pose_count_; ++i) {
        if (poses_[i].dot(up) > min_cos) return false;
    }
    return true;
}

const char* describe(CalibrationFailure failure) {
    switch (failure) {
        case CalibrationFailure::kNone:
            return "no failure";
        case CalibrationFailure::kTimeout:
            return "not done in time: hold each pose still for the whole hold, then turn to the pose named";
        case CalibrationFailure::kHardIronTooLarge:
            return "the hard iron found is larger than the field allows: move the IMU away from magnets and "
                   "steel, or check the magnetometer";
        case CalibrationFailure::kFieldOutOfBounds:
            return "the field measured is far from the expected one: a disturbance nearby, or a wrong "
                   "geomagnetic setting";
        case CalibrationFailure::kAccBiasTooLarge:
            return "the accelerometer bias found is too large: was the device really still and level?";
        case CalibrationFailure::kGyrBiasTooLarge:
            return "the gyro bias found is too large: was the device really still?";
    }
    return "unknown failure";
}

Vec3 upDirection(int pose) {
    Vec3 up = Vec3::Zero();
    up[pose % 3] = pose < 3 ? 1.0 : -1.0;
    return up;
}

std::string CalibrationProcedure::instruction() const {
    const int pose = requested_axis_;
    const std::string axis = std::string(pose % 3 == 0   ? "x"
                                         : pose % 3 == 1 ? "y"
                                                         : "z") +
                             " axis" + (pose < 3 ? " up" : " down");
    const std::string count = " (pose " + std::to_string(pose_count_ + 1) + " of at least " +
                              std::to_string(params_.min_poses) + ")";
    switch (step_) {
        case CalibrationStep::kHoldStill:
            if (trembling())
                return "the device trembles too much to count as still (held by hand?): rest it on something "
                       "steady with its " +
                       axis + count;
            return (interrupted_holds_ > 0 ? "the device moved: " : "") +
                   std::string("hold the device still with its ") + axis + count;
        case CalibrationStep::kHolding:
            return "keep still for " + std::to_string(static_cast<int>(std::ceil(params_.hold_s))) + " s" +
                   count;
        case CalibrationStep::kTurn:
            return "pose done: turn the device so that its " + axis + count;
        case CalibrationStep::kDone:
            return "calibration done";
        case CalibrationStep::kFailed:
            return describe(failure_);
    }
    return "";
}

Calibration CalibrationProcedure::result() const {
    Calibration c;
    c.valid = step_ == CalibrationStep::kDone;
    c.hard_iron = filter_.hardIron();
    c.hard_iron_std = filter_.hardIronStd();
    c.gyr_bias = filter_.gyrBias();
    c.acc_bias = filter_.accBias();
    c.field_intensity = filter_.fieldIntensity();
    c.field_inclination = filter_.inclination();
    return c;
}

CalibrationProgress CalibrationProcedure::progress() const {
    CalibrationProgress p;
    p.step = step_;
    p.failure = failure_;
    p.requested_axis = requested_axis_;
    p.poses_counted = pose_count_;
    p.poses_required = params_.min_poses;
    p.hold_s = hold_time_;
    p.hold_required_s = params_.hold_s;
    p.interrupted_holds = interrupted_holds_;
    p.elapsed_s = elapsed_;
    if (filter_.initialized()) {
        p.hard_iron_std = filter_.hardIronStd();
        p.field_intensity = filter_.fieldIntensity();
        const double target = params_.good_enough_rel * p.field_intensity;
        for (int i = 0; i < 3; ++i)
            p.axis_progress[i] = p.hard_iron_std[i] > 0.0 ? std::min(1.0, target / p.hard_iron_std[i]) : 0.0;
    }
    return p;
}

void CalibrationProcedure::checkResult() {
    const double F = filter_.fieldIntensity();
    if (filter_.hardIron().norm() > params_.max_hard_iron_rel * F) {
        fail(CalibrationFailure::kHardIronTooLarge);
    } else if (params_.expected_intensity > 0.0 &&
               std::abs(F / params_.expected_intensity - 1.0) > params_.intensity_tolerance_rel) {
        fail(CalibrationFailure::kFieldOutOfBounds);
    } else if (filter_.accBias().norm() > params_.max_acc_bias) {
        fail(CalibrationFailure::kAccBiasTooLarge);
    } else if (filter_.gyrBias().norm() > params_.max_gyr_bias) {
        fail(CalibrationFailure::kGyrBiasTooLarge);
    } else {
        setStep(CalibrationStep::kDone);
    }
}

void CalibrationProcedure::finishPose(const Vec3& up) {
    if (pose_count_ < kMaxPoses) poses_[pose_count_++] = up;
    const double F = std::max(filter_.fieldIntensity(), 1e-12);
    const bool precise = filter_.hardIronStd().maxCoeff() < params_.good_enough_rel * F;
    if (pose_count_ >= params_.min_poses && precise) {
        checkResult();
        return;
    }
    requested_axis_ = nextPose();
    setStep(CalibrationStep::kTurn);
}

int CalibrationProcedure::nextPose() const {
    // The axis whose hard iron is least known first, pointing up, then the others; a direction
    // already held is no new pose (it would never count), so then the same axes pointing down.
    const int weakest = filter_.weakestAxis();
    const int order[6] = {weakest,     (weakest + 1) % 3,     (weakest + 2) % 3,
                          weakest + 3, (weakest + 1) % 3 + 3, (weakest + 2) % 3 + 3};
    for (const int pose : order)
        if (poseIsNew(upDirection(pose))) return pose;
    return weakest;
}

CalibrationStep CalibrationProcedure::update(const ImuSample& sample, bool at_rest) {
    if (step_ == CalibrationStep::kDone || step_ == CalibrationStep::kFailed) return step_;
    double dt = 0.0;
    if (started_) dt = std::max(0.0, static_cast<double>(sample.device_time_us - last_time_us_) * 1e-6);
    started_ = true;
    last_time_us_ = sample.device_time_us;
    elapsed_ += dt;
    // Still by hand but never static: a hand's tremor is more than the static detector allows
    // (its noise scales are a fixture's), and the person should know why no hold starts.
    const bool held = sample.has_acc && sample.has_gyr && hand_.update(sample.acc, sample.gyr, dt);
    trembling_s_ = held && !at_rest ? trembling_s_ + dt : 0.0;

    filter_.update(sample, at_rest);
    if (elapsed_ > params_.timeout_s) {
        fail(CalibrationFailure::kTimeout);
        return step_;
    }
    if (!filter_.initialized() || !sample.has_acc) return step_;

    const Vec3 up = (sample.acc - filter_.accBias()).normalized();
    switch (step_) {
        case CalibrationStep::kHoldStill:
        case CalibrationStep::kTurn:
            if (at_rest && poseIsNew(up)) {
                hold_up_ = up;
                setStep(CalibrationStep::kHolding);
            }
            break;
        case CalibrationStep::kHolding:
            if (!at_rest) {
                // A bump pauses the hold; more than max_interruption_s of motion starts this pose
                // over (only the timeout ends the run).
                interruption_ += dt;
                if (interruption_ > params_.max_interruption_s) {
                    ++interrupted_holds_;
                    setStep(CalibrationStep::kHoldStill);
                }
                break;
            }
            interruption_ = 0.0;
            hold_time_ += dt;
            if (hold_time_ >= params_.hold_s) finishPose(hold_up_);
            break;
        case CalibrationStep::kDone:
        case CalibrationStep::kFailed:
            break;
    }
    return step_;
}

}  // namespace maghead::estimation
