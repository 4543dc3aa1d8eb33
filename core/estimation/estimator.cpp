#include "estimation/estimator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/angles.hpp"

namespace maghead::estimation {

namespace {

// sqrt(a^2 + b^2) of two angles: std::hypot's guard against overflow costs per sample, and
// angles cannot overflow.
double rootSumSquare(double a, double b) {
    return std::sqrt(a * a + b * b);
}

}  // namespace

const char* toString(EstimatorPhase phase) {
    switch (phase) {
        case EstimatorPhase::kCalibrating:
            return "calibrating";
        case EstimatorPhase::kLearningReference:
            return "learning_reference";
        case EstimatorPhase::kHeading:
            return "heading";
    }
    return "unknown";
}

VehicleReference vehicleCalibrationReference(const EstimatorParams& params, const Calibration& sensor) {
    VehicleReference reference;
    reference.intensity =
        params.reference.intensity > 0.0 ? params.reference.intensity : sensor.field_intensity;
    reference.inclination =
        std::isfinite(params.reference.inclination) ? params.reference.inclination : sensor.field_inclination;
    return reference;
}

Estimator::Estimator(const EstimatorParams& params)
    : params_(params),
      detector_(params.detector),
      procedure_(params.procedure, params.stage1),
      heading_(params.heading),
      learning_(params.vehicle_learning),
      turn_calibration_(params.vehicle_calibration),
      online_hard_iron_(params.online_hard_iron.filter) {
    calibration_progress_ = procedure_.progress();
    enterPhase(params_.calibrate_first ? EstimatorPhase::kCalibrating : EstimatorPhase::kLearningReference);
}

bool Estimator::onlineHardIronEnabled() const {
    switch (params_.online_hard_iron.use) {
        case OnlineHardIronUse::kOff:
            return false;
        case OnlineHardIronUse::kFreeModeOnly:
            return params_.heading.mode == MotionMode::kFree;
        case OnlineHardIronUse::kAlways:
            return true;
    }
    return false;
}

void Estimator::updateOnlineHardIron(const ImuSample& sample, bool at_rest) {
    online_hard_iron_.update(sample, at_rest);
    // While the procedure runs it owns the calibration; the estimate only moves at the filter's
    // updates (at most every update_interval_s).
    if (!online_hard_iron_.updated() || phase_ == EstimatorPhase::kCalibrating ||
        !online_hard_iron_.converged())
        return;
    // The hard iron of the last calibration (procedure or stored; zero without one) is the base:
    // an estimate near it restores it (a magnet was taken off), one far from it replaces it (a
    // magnet fixed to the board). Small differences are the filter's own error, not news.
    const Vec3 estimate = online_hard_iron_.hardIron();
    const double tolerance = params_.online_hard_iron.apply_rel * online_hard_iron_.fieldIntensity();
    const bool near_base = (estimate - stored_calibration_.hard_iron).norm() <= tolerance;
    const Vec3 wanted = near_base ? stored_calibration_.hard_iron : estimate;
    // Once an estimate is in use it follows the filter as it refines (steps of refine_rel F).
    const bool estimate_in_use = (calibration_.hard_iron - stored_calibration_.hard_iron).norm() > tolerance;
    const double step =
        near_base
            ? 0.0
            : (estimate_in_use ? params_.online_hard_iron.refine_rel * online_hard_iron_.fieldIntensity()
                               : tolerance);
    if ((wanted - calibration_.hard_iron).norm() <= step) return;
    calibration_.hard_iron = wanted;
    calibration_.hard_iron_std =
        near_base ? stored_calibration_.hard_iron_std : online_hard_iron_.hardIronStd();
    heading_.setCalibration(calibration_);
    ++online_hard_iron_applied_;
}

void Estimator::trackDipMismatch(double dt) {
    const double time_s = params_.calibration_uncertainty.dip_mismatch_time_s;
    const double dip_error = heading_.lastMagDipError();
    if (!(time_s > 0.0) || !std::isfinite(dip_error)) return;
    mean_dip_mismatch_ += std::min(1.0, dt / time_s) * (dip_error - mean_dip_mismatch_);
}

double Estimator::calibrationHeadingStd() const {
    const double horizontal = heading_.horizontalIntensity();
    if (!(horizontal > 0.0)) return std::numbers::pi / 2.0;
    if (vehicle_applied_ || learning_.running()) {
        // The car's iron: what the vehicle fit in use leaves or, until there is one, what the
        // iron the learning sees does to the uncorrected heading and what it does not yet know of
        // it (a car's iron can pass the norm gate and turn the heading by degrees the filter's own
        // std knows nothing of). Either takes all of the hard iron without stage 1.
        const double stage1 =
            calibration_.valid ? std::atan(calibration_.hard_iron_std.maxCoeff() / horizontal) : 0.0;
        const VehicleLearningEstimate& learnt = learning_.estimate();
        const double vehicle =
            vehicle_applied_ ? calibration_.vehicle.predicted_heading_std
                             : rootSumSquare(learnt.uncorrected_heading_error, learnt.predicted_heading_std);
        return std::min(rootSumSquare(stage1, vehicle), std::numbers::pi / 2.0);
    }
    double sigma_b = calibration_.valid ? calibration_.hard_iron_std.maxCoeff()
                                        : params_.calibration_uncertainty.uncalibrated_hard_iron_rel *
                                              heading_.reference().intensity;
    // A converged online estimate measures the hard iron actually there: the applied one is off by
    // at most the distance to it and its own std.
    if (onlineHardIronEnabled() && online_hard_iron_.converged()) {
        const double measured = (online_hard_iron_.hardIron() - calibration_.hard_iron).norm() +
                                online_hard_iron_.maxHardIronStd();
        sigma_b = std::min(sigma_b, measured);
    }
    const double ratio = sigma_b / horizontal;  // horizontal > 0: atan2's quadrants are not needed
    if (ratio != calibration_ratio_) {
        calibration_ratio_ = ratio;
        calibration_angle_ = std::atan(ratio);
    }
    return calibration_angle_;
}

void Estimator::carryCalibrationError() {
    if (heading_.magnetometerWithheld()) return;  // the heading holds none of the magnetometer's error
    const double part = calibrationHeadingStd();
    heading_.carryHeadingError(part * part);
}

void Estimator::setCalibration(const Calibration& calibration) {
    if (phase_ == EstimatorPhase::kHeading) carryCalibrationError();
    // A field learnt from the data before any calibration was learnt from uncorrected readings (a
    // car's iron in them): the calibration's field replaces what the configuration did not give.
    if (phase_ == EstimatorPhase::kHeading && reference_from_data_ && calibration.field_intensity > 0.0) {
        HeadingReference reference = heading_.reference();
        if (!(params_.reference.intensity > 0.0)) reference.intensity = calibration.field_intensity;
        if (!std::isfinite(params_.reference.inclination))
            reference.inclination = calibration.field_inclination;
        heading_.setReference(reference);
        reference_from_data_ = false;
    }
    calibration_ = calibration;
    // Also the online hard iron's base: an estimate near it restores it (updateOnlineHardIron).
    stored_calibration_ = calibration;
    heading_.setCalibration(calibration);
    applyVehicleCorrection(calibration.vehicle);
    // A new calibration is a new prior: the learning starts again from it.
    learning_.stop();
    learning_applied_ = false;
    turn_calibration_.stop();
}

void Estimator::applyVehicleCorrection(const VehicleCorrection& vehicle) {
    vehicle_applied_ = vehicle.valid && vehicle.madeWith(params_.heading.mounting);
    vehicle_soft_iron_s_ = vehicle_applied_ ? vehicle.softIronSensor() : Mat3::Identity();
    vehicle_offset_s_ = vehicle_applied_ ? vehicle.offsetSensor() : Vec3::Zero();
}

void Estimator::useVehicleCorrection(const VehicleCorrection& vehicle) {
    // The learnt correction is used anew on every sample, most often refined in its uncertainty
    // alone (the learning's walk): the sensor-frame correction is formed again only when it moved.
    const VehicleCorrection& in_use = calibration_.vehicle;
    const bool moved = !vehicle_applied_ || vehicle.valid != in_use.valid ||
                       vehicle.soft_iron_b != in_use.soft_iron_b || vehicle.offset_b != in_use.offset_b ||
                       vehicle.mounting != in_use.mounting;
    calibration_.vehicle = vehicle;
    if (moved) applyVehicleCorrection(vehicle);
    heading_.setCalibration(calibration_);
}

void Estimator::updateLearning(const ImuSample& raw) {
    if (!learningEnabled() || phase_ != EstimatorPhase::kHeading || !heading_.initialized()) return;
    calibrateFromTurns(raw);
    const HeadingReference& reference = heading_.reference();
    if (!learning_.running()) {
        VehicleCorrection prior;
        if (vehicle_applied_) prior = calibration_.vehicle;
        learning_.start(prior, reference.intensity, reference.inclination, verticalKnown());
    }
    const Mat3& mounting = params_.heading.mounting;
    const Mat3& c_nb = heading_.attitudeMatrix();
    const double heading = heading_.headingMagnetic();
    const Mat3 c_level = withoutHeading(c_nb);
    const Vec3 mag_b = mounting * (raw.mag - calibration_.hard_iron);
    double yaw_rate = 0.0;
    if (raw.has_gyr)
        yaw_rate = (c_nb * (mounting * (raw.gyr - calibration_.gyr_bias) - heading_.residualGyrBias())).z();
    const Vec3 acc_b = raw.has_acc ? Vec3(mounting * (raw.acc - calibration_.acc_bias)) : Vec3::Zero();
    const bool course = learning_.update(raw, mag_b, raw.has_mag, acc_b, c_level, heading, yaw_rate,
                                         output_.is_static, last_dt_, reference.declination);
    const VehicleLearningEstimate& learnt = learning_.estimate();
    bool course_used = false;
    if (course &&
        learnt.misalignment_std <= params_.vehicle_learning.heading_observation_max_misalignment_std) {
        // The vehicle's course is the IMU's heading plus the misalignment, as far as it is known;
        // gated as the magnetometer is: a course that disagrees with a heading the filter is
        // sure of says that the misalignment is wrong, not the heading.
        course_used = heading_.updateHeading(
            learning_.lastCourse() - reference.declination - learnt.misalignment,
            learning_.lastCourseVariance() + learnt.misalignment_std * learnt.misalignment_std,
            params_.heading.gate_nis_threshold);
    } else if (course && !vehicle_applied_) {
        course_used = leadByCourse();
    }
    if (course_used) {  // the heading is not the gyro's alone
        last_heading_observation_us_ = raw.device_time_us;
        last_mag_rejection_ = MagStatus::kNoSample;
    }
    releaseCourseLead();
    // The learnt correction is used once it predicts a better heading than the one in use; when
    // the learning starts again (a wrong estimate), the stored calibration is back meanwhile.
    if (learning_applied_ && !learning_.converged()) {
        carryCalibrationError();
        useVehicleCorrection(stored_calibration_.vehicle);
        learning_applied_ = false;
    }
    const double in_use = vehicle_applied_ ? calibration_.vehicle.predicted_heading_std : 1e9;
    if (learning_.converged() && (learning_applied_ || learnt.predicted_heading_std < in_use)) {
        const bool refining = learning_applied_ && !heading_.magnetometerWithheld();
        const double before = refining ? calibrationHeadingStd() : 0.0;
        if (!learning_applied_) carryCalibrationError();
        heading_.withholdMagnetometer(false);
        useVehicleCorrection(learning_.correction(mounting));
        learning_applied_ = true;
        // The heading still holds the error the correction before this one gave until the
        // updates move it; the refined one shares part of it (the learning's estimates are
        // nested), the rest is carried, or the published std would fall with the learning's
        // prediction (by degrees in seconds) while the heading lags.
        const double after = refining ? calibrationHeadingStd() : 0.0;
        if (before > after) heading_.carryHeadingError(before * before - after * after);
    }
}

void Estimator::calibrateFromTurns(const ImuSample& raw) {
    if (!params_.vehicle_learning.calibrate_from_turns || vehicle_applied_) {
        if (turn_calibration_.progress().step != VehicleCalibrationStep::kIdle) turn_calibration_.stop();
        return;
    }
    const HeadingReference& reference = heading_.reference();
    if (turn_calibration_.progress().step != VehicleCalibrationStep::kCollecting) {
        // Not started, or failed (too few turns in its time, too much tilt, a disturbance, a fit
        // out of bounds): the drive's next turns are another try.
        Calibration sensor = calibration_;
        sensor.vehicle = VehicleCorrection{};
        turn_calibration_.start(sensor, params_.heading.mounting,
                                {reference.intensity, reference.inclination});
    }
    turn_calibration_.update(raw);
    if (turn_calibration_.progress().step != VehicleCalibrationStep::kDone) return;
    const VehicleCorrection& found = turn_calibration_.result().vehicle;
    if (!(found.predicted_heading_std < params_.vehicle_learning.apply_heading_std)) return;
    // The heading may be off by all the uncorrected iron gave it (tens of deg): it says so until
    // the first reading corrected (past the gates' hold-off) sets it.
    carryCalibrationError();
    heading_.withholdMagnetometer(false);
    heading_.realignHeading();
    useVehicleCorrection(found);
    learning_.start(found, reference.intensity, reference.inclination, verticalKnown());
    learning_applied_ = true;
    turn_calibration_.stop();
}

double Estimator::magnetometerHeadingVariance() const {
    const double calibration = calibrationHeadingStd();
    return calibration * calibration + mean_dip_mismatch_ * mean_dip_mismatch_;
}

bool Estimator::leadByCourse() {
    // The misalignment as nobody has measured it yet: it is the same in every course.
    const double misalignment_std = params_.vehicle_learning.initial_misalignment_std;
    const double shared = misalignment_std * misalignment_std;
    const double course_variance = learning_.lastCourseVariance();
    if (!heading_.magnetometerWithheld()) {
        const double mag_variance = magnetometerHeadingVariance();
        if (mag_variance + heading_.carriedHeadingVariance() <= course_variance + shared) return false;
        // The magnetometer's calibration error becomes the filter's, so that the course can
        // replace the heading it gave.
        heading_.absorbHeadingError(mag_variance);
        heading_.withholdMagnetometer(true);
    }
    return heading_.updateHeading(learning_.lastCourse() - heading_.reference().declination, course_variance,
                                  params_.heading.gate_nis_threshold, shared);
}

void Estimator::releaseCourseLead() {
    if (!heading_.magnetometerWithheld()) return;
    // Without courses (no fix, no straight road) the gyro's drift grows the filter's own std
    // until the magnetometer, iron and all, is the better of the two. The misalignment's prior,
    // carried, is a bound the course and the heading share, not an error that grows.
    if (vehicle_applied_ || magnetometerHeadingVariance() < heading_.headingVariance())
        heading_.withholdMagnetometer(false);
}

void Estimator::applyMisalignment(EstimatorOutput& out) const {
    const VehicleLearningEstimate& learnt = learning_.estimate();
    const double delta = learnt.misalignment;
    out.heading_magnetic = wrapRadPi(out.heading_magnetic + delta);
    out.heading_true = wrapRadPi(out.heading_true + delta);
    // The vehicle's axes are the IMU's turned by delta about down.
    const Quat turn(rotationAboutDown(delta));
    out.q_nb_true = (out.q_nb_true * turn).normalized();
    out.heading_std = rootSumSquare(out.heading_std, learnt.misalignment_std);
    out.misalignment_applied = true;
}

void Estimator::enterPhase(EstimatorPhase next) {
    switch (next) {
        case EstimatorPhase::kCalibrating:
            procedure_.reset();
            calibration_progress_ = procedure_.progress();
            break;
        case EstimatorPhase::kLearningReference:
            // From the start: the reference is learnt (or taken from the calibration) again, and
            // stage 2 starts afresh on the calibration in use.
            heading_.reset();
            learn_count_ = 0;
            learn_rest_time_ = 0.0;
            learn_elapsed_ = 0.0;
            learn_acc_sum_.setZero();
            learn_mag_sum_.setZero();
            break;
        case EstimatorPhase::kHeading:
            break;  // startHeading() has set the filter up
    }
    phase_ = next;
}

void Estimator::startCalibration() {
    enterPhase(EstimatorPhase::kCalibrating);
}

bool Estimator::abortCalibration() {
    if (phase_ != EstimatorPhase::kCalibrating) return false;
    procedure_.reset();
    calibration_progress_ = procedure_.progress();
    enterPhase(EstimatorPhase::kLearningReference);
    return true;
}

void Estimator::setReference(const ReferenceParams& reference) {
    params_.reference = reference;
    if (phase_ != EstimatorPhase::kHeading) return;
    HeadingReference r = heading_.reference();
    if (reference.intensity > 0.0) r.intensity = reference.intensity;
    if (std::isfinite(reference.inclination)) r.inclination = reference.inclination;
    r.declination = reference.declination;
    // A fit of the turns collected against another field, and a learning that models it, would
    // correct onto that field: the next sample starts both again (calibrateFromTurns,
    // updateLearning), the learning from the correction in use.
    const HeadingReference& before = heading_.reference();
    if (r.intensity != before.intensity || r.inclination != before.inclination) {
        turn_calibration_.stop();
        learning_.stop();
    }
    heading_.setReference(r);
}

void Estimator::setDeclination(double declination) {
    params_.reference.declination = declination;
    if (phase_ != EstimatorPhase::kHeading) return;
    HeadingReference r = heading_.reference();
    r.declination = declination;
    heading_.setReference(r);
}

void Estimator::reset() {
    const Calibration kept = stored_calibration_;
    EstimatorParams params = params_;
    params.calibrate_first = false;  // a reset restarts the heading, never a procedure
    *this = Estimator(params);
    if (kept.valid || kept.vehicle.valid) setCalibration(kept);
}

void Estimator::startHeading(const HeadingReference& reference, const ImuSample& sample,
                             const Quat* q_ns_magnetic) {
    heading_.setCalibration(calibration_);
    heading_.setReference(reference);
    heading_.reset();
    last_heading_observation_us_ = sample.device_time_us;
    last_mag_rejection_ = MagStatus::kNoSample;
    mean_dip_mismatch_ = 0.0;
    if (q_ns_magnetic != nullptr) {
        const Quat q_bs(params_.heading.mounting);
        heading_.initialize((*q_ns_magnetic * q_bs.conjugate()).normalized(), sample.device_time_us);
    }
    enterPhase(EstimatorPhase::kHeading);
}

bool Estimator::learnReference(const ImuSample& sample, bool at_rest, double dt) {
    learn_elapsed_ += dt;
    const bool give_up = learn_elapsed_ > params_.reference.learn_give_up_s;
    if (!at_rest && !give_up) {  // a rest was interrupted: start again
        learn_acc_sum_.setZero();
        learn_mag_sum_.setZero();
        learn_count_ = 0;
        learn_rest_time_ = 0.0;
        return false;
    }
    // Rest time counts on every sample; the sums take the samples that carry both readings
    // (the magnetometer may run slower than the inertial sensors).
    learn_rest_time_ += dt;
    if (sample.has_acc && sample.has_mag) {
        learn_acc_sum_ += sample.acc - calibration_.acc_bias;
        learn_mag_sum_ += sample.mag - calibration_.hard_iron;
        ++learn_count_;
    }
    return learn_count_ > 0 && learn_rest_time_ >= params_.reference.learn_rest_s;
}

const EstimatorOutput& Estimator::update(const ImuSample& sample) {
    const bool procedure_ran = phase_ == EstimatorPhase::kCalibrating;
    if (vehicle_applied_ && sample.has_mag && phase_ != EstimatorPhase::kCalibrating) {
        ImuSample corrected = sample;
        const Vec3& b = calibration_.hard_iron;
        corrected.mag = vehicle_soft_iron_s_ * (sample.mag - b - vehicle_offset_s_) + b;
        computeOutput(corrected);
    } else {
        computeOutput(sample);
    }
    if (procedure_ran) calibration_progress_ = procedure_.progress();
    output_.calibration = calibration_progress_;
    updateLearning(sample);
    if (learningEnabled()) output_.learning = learning_.estimate();  // else never started: the default
    output_.learning_applied = learning_applied_;
    if (output_.valid && params_.vehicle_learning.apply_misalignment && learning_.running() &&
        phase_ == EstimatorPhase::kHeading)
        applyMisalignment(output_);
    return output_;
}

void Estimator::computeOutput(const ImuSample& sample) {
    double dt = 0.0;
    if (started_) dt = std::max(0.0, static_cast<double>(sample.device_time_us - last_time_us_) * 1e-6);
    if (sample.time_gap_us > 0) {
        // The stream broke: no timer runs across the gap and no rest spans it (the heading filter
        // grows its uncertainty by the gap itself).
        dt = 0.0;
        detector_.reset();
    }
    started_ = true;
    last_time_us_ = sample.device_time_us;
    last_dt_ = dt;

    // The detector sees the gyro with the best bias known so far.
    Vec3 gyr_bias = calibration_.gyr_bias;
    if (phase_ == EstimatorPhase::kCalibrating && procedure_.filter().initialized()) {
        gyr_bias = procedure_.filter().gyrBias();
    } else if (phase_ == EstimatorPhase::kHeading) {
        gyr_bias += params_.heading.mounting.transpose() * heading_.residualGyrBias();
    }
    const bool heading_bias_known = phase_ == EstimatorPhase::kHeading && heading_.initialized() &&
                                    heading_.state().P.block<3, 3>(3, 3).diagonal().maxCoeff() < 1e-6;
    detector_.setGyroBiasKnown(calibration_.valid || heading_bias_known ||
                               (phase_ == EstimatorPhase::kCalibrating && procedure_.filter().initialized() &&
                                procedure_.filter().gyrBiasStd().maxCoeff() < 1e-3));
    bool at_rest = detector_.isStatic();
    if (sample.has_acc && sample.has_gyr) at_rest = detector_.update(sample.acc, sample.gyr - gyr_bias, dt);

    EstimatorOutput& out = output_;
    out = EstimatorOutput{};
    out.device_time_us = sample.device_time_us;
    out.is_static = at_rest;
    if (onlineHardIronEnabled()) {
        updateOnlineHardIron(sample, at_rest);
        out.online_hard_iron = online_hard_iron_.quality();
    }

    if (phase_ == EstimatorPhase::kCalibrating) {
        const CalibrationStep step = procedure_.update(sample, at_rest);
        if (step == CalibrationStep::kDone) {
            out.calibration_finished = true;
            setCalibration(procedure_.result());
            HeadingReference reference;
            reference.intensity = params_.reference.intensity > 0.0 ? params_.reference.intensity
                                                                    : calibration_.field_intensity;
            reference.inclination = std::isfinite(params_.reference.inclination)
                                        ? params_.reference.inclination
                                        : calibration_.field_inclination;
            reference.declination = params_.reference.declination;
            const Quat q_ns = procedure_.attitudeMagnetic();
            startHeading(reference, sample, &q_ns);
        } else if (step == CalibrationStep::kFailed) {
            // The procedure keeps its failure for the report; the heading goes on without it.
            out.calibration_finished = true;
            enterPhase(EstimatorPhase::kLearningReference);
        } else {
            const HardIronFilter& f = procedure_.filter();
            if (f.initialized()) {
                const Quat q_bs(params_.heading.mounting);
                const Quat q_ns = f.attitudeMagnetic();
                const Quat q_nb = (q_ns * q_bs.conjugate()).normalized();
                const Quat rot(rotationAboutDown(params_.reference.declination));
                out.valid = true;
                out.q_nb_true = (rot * q_nb).normalized();
                out.q_ns_true = (rot * q_ns).normalized();
                const Mat3 C = q_nb.toRotationMatrix();
                out.heading_magnetic = headingOf(C);
                out.heading_true = std::remainder(out.heading_magnetic + params_.reference.declination,
                                                  2.0 * std::numbers::pi);
                out.heading_std = std::numeric_limits<double>::quiet_NaN();
                out.roll = rollOf(C);
                out.pitch = pitchOf(C);
            }
            out.phase = phase_;
            out.mag_status = sample.has_mag ? MagStatus::kNotInitialized : MagStatus::kNoSample;
            return;
        }
    }

    if (phase_ == EstimatorPhase::kLearningReference) {
        HeadingReference reference;
        reference.declination = params_.reference.declination;
        if (verticalKnown()) {
            reference.intensity = params_.reference.intensity;
            reference.inclination = params_.reference.inclination;
            startHeading(reference, sample, nullptr);
        } else if (anyCalibration() && calibration_.field_intensity > 0.0) {
            reference.intensity = params_.reference.intensity > 0.0 ? params_.reference.intensity
                                                                    : calibration_.field_intensity;
            reference.inclination = std::isfinite(params_.reference.inclination)
                                        ? params_.reference.inclination
                                        : calibration_.field_inclination;
            startHeading(reference, sample, nullptr);
        } else if (learnReference(sample, at_rest, dt)) {
            const double n = static_cast<double>(learn_count_);
            const Vec3 up = (learn_acc_sum_ / n).normalized();
            const Vec3 m = learn_mag_sum_ / n;
            reference.intensity = params_.reference.intensity > 0.0 ? params_.reference.intensity : m.norm();
            reference.inclination = std::isfinite(params_.reference.inclination)
                                        ? params_.reference.inclination
                                        : std::asin(std::clamp(-m.dot(up) / m.norm(), -1.0, 1.0));
            startHeading(reference, sample, nullptr);
            reference_from_data_ = true;
        }
    }

    if (phase_ == EstimatorPhase::kHeading) {
        out.mag_status = heading_.update(sample, at_rest);
        switch (out.mag_status) {
            case MagStatus::kUsed:
                trackDipMismatch(dt);
                [[fallthrough]];
            case MagStatus::kNotInitialized:
                last_heading_observation_us_ = sample.device_time_us;
                last_mag_rejection_ = MagStatus::kNoSample;
                break;
            case MagStatus::kNoSample:
                break;
            default:
                last_mag_rejection_ = out.mag_status;
        }
        out.gyro_only = static_cast<double>(sample.device_time_us - last_heading_observation_us_) * 1e-6 >
                        params_.mag_health.gyro_only_after_s;
        if (out.gyro_only) {
            out.gyro_only_since_us = last_heading_observation_us_;
            out.gyro_only_reason = last_mag_rejection_;
        }
        if (heading_.initialized()) {
            out.valid = true;
            out.q_nb_true = heading_.attitudeTrue();
            out.q_ns_true = heading_.sensorAttitudeFrom(out.q_nb_true);
            out.heading_magnetic = heading_.headingMagnetic();
            // headingTrue() without a second atan2
            out.heading_true = wrapRadPi(out.heading_magnetic + heading_.reference().declination);
            // The calibration's part: the one in use, the distortion it left, and what a replaced
            // one left in the heading. While the course leads, the heading holds none of the
            // magnetometer's errors. Summed as variances: one square root each, neither waiting
            // for the other.
            const double calibration_variance =
                heading_.carriedHeadingVariance() +
                (heading_.magnetometerWithheld() ? 0.0 : magnetometerHeadingVariance());
            out.calibration_heading_std = std::sqrt(calibration_variance);
            out.heading_std = std::sqrt(heading_.headingVariance() + calibration_variance);
            out.roll = heading_.roll();
            out.pitch = heading_.pitch();
            out.roll_std = heading_.rollStd();
            out.pitch_std = heading_.pitchStd();
            out.gyr_bias =
                calibration_.gyr_bias + params_.heading.mounting.transpose() * heading_.residualGyrBias();
            if (sample.has_mag) {
                out.mag_norm_ratio = heading_.lastMagNormRatio();
                out.mag_dip_error = heading_.lastMagDipError();
                out.mag_nis = heading_.lastMagNis();
            }
        }
    }
    out.calibrated = anyCalibration();
    out.hard_iron = calibration_.hard_iron;
    if (phase_ != EstimatorPhase::kHeading) out.gyr_bias = calibration_.gyr_bias;
    out.phase = phase_;
}

}  // namespace maghead::estimation
