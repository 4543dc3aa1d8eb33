// The estimator's phase machine: every transition (start, done, failure, abort, reset) and what
// the heading runs on after it. A failed or aborted calibration must leave the heading running on
// the calibration in use, and a reset must return to the stored calibration, not to an online
// estimate. The magnetometer diagnostics in the output are the ones the filter's gates judged.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "common/angles.hpp"

#include "estimation/estimator.hpp"
#include "synthetic.hpp"

using namespace maghead::estimation;
using maghead::ImuSample;
using maghead::radToDeg;
using maghead::wrapRadPi;
using maghead::testing::SyntheticRun;
using maghead::testing::SyntheticSensor;

namespace {

Calibration storedCalibration() {
    Calibration calibration;
    calibration.valid = true;
    calibration.hard_iron = Vec3(0.2, -0.1, 0.3);
    calibration.hard_iron_std = Vec3::Constant(0.001);
    calibration.field_intensity = Vec3(0.35, 0.0, 0.94).norm();
    calibration.field_inclination = std::atan2(0.94, 0.35);
    return calibration;
}

SyntheticSensor sensorWith(const Calibration& calibration) {
    SyntheticSensor sensor;
    sensor.hard_iron = calibration.hard_iron;
    return sensor;
}

// Feeds every sample of `run` from index `from`; returns the last output.
EstimatorOutput feed(Estimator& estimator, const SyntheticRun& run, std::size_t from = 0) {
    EstimatorOutput out;
    for (std::size_t i = from; i < run.samples().size(); ++i) out = estimator.update(run.samples()[i].sample);
    return out;
}

}  // namespace

TEST_CASE("a calibration that fails leaves the heading running on the calibration in use",
          "[estimator][phases]") {
    EstimatorParams params;
    params.procedure.timeout_s = 5.0;  // the vehicle never holds a pose: it keeps turning
    Estimator estimator(params);
    const Calibration stored = storedCalibration();
    estimator.setCalibration(stored);
    SyntheticRun run(sensorWith(stored), Quat::Identity(), 1);
    run.hold(2.0);
    feed(estimator, run);
    REQUIRE(estimator.phase() == EstimatorPhase::kHeading);

    estimator.startCalibration();
    CHECK(estimator.phase() == EstimatorPhase::kCalibrating);
    const std::size_t before = run.samples().size();
    run.rotate(Vec3(0.0, 0.0, 0.3), 8.0);
    bool finished_once = false;
    int finished = 0;
    for (std::size_t i = before; i < run.samples().size(); ++i) {
        const EstimatorOutput& out = estimator.update(run.samples()[i].sample);
        if (out.calibration_finished) {
            ++finished;
            finished_once = true;
            CHECK(out.calibration.step == CalibrationStep::kFailed);
            CHECK(out.calibration.failure == CalibrationFailure::kTimeout);
        }
    }
    CHECK(finished_once);
    CHECK(finished == 1);  // the end is reported on one sample only
    // Heading again, on the stored calibration, with an attitude on every sample.
    CHECK(estimator.phase() == EstimatorPhase::kHeading);
    const EstimatorOutput out = estimator.output();
    CHECK(out.valid);
    CHECK(out.calibrated);
    CHECK((out.hard_iron - stored.hard_iron).norm() < 1e-12);
    CHECK(out.calibration.step == CalibrationStep::kFailed);  // kept for the report
}

TEST_CASE("abortCalibration stops a running procedure and only that", "[estimator][phases]") {
    Estimator estimator(EstimatorParams{});
    const Calibration stored = storedCalibration();
    estimator.setCalibration(stored);
    SyntheticRun run(sensorWith(stored), Quat::Identity(), 2);
    run.hold(2.0);
    feed(estimator, run);
    REQUIRE(estimator.phase() == EstimatorPhase::kHeading);
    CHECK_FALSE(estimator.abortCalibration());  // nothing to abort: the heading is untouched
    CHECK(estimator.phase() == EstimatorPhase::kHeading);
    CHECK(estimator.output().valid);

    estimator.startCalibration();
    const std::size_t before = run.samples().size();
    run.hold(1.0);
    const EstimatorOutput calibrating = feed(estimator, run, before);
    CHECK(calibrating.phase == EstimatorPhase::kCalibrating);
    CHECK(estimator.abortCalibration());
    CHECK(estimator.phase() == EstimatorPhase::kLearningReference);
    const std::size_t after_abort = run.samples().size();
    run.hold(0.5);
    const EstimatorOutput out = feed(estimator, run, after_abort);
    CHECK(out.phase == EstimatorPhase::kHeading);
    CHECK(out.valid);
    CHECK((out.hard_iron - stored.hard_iron).norm() < 1e-12);
    CHECK_FALSE(out.calibration_finished);
}

TEST_CASE("reset returns to the stored calibration, not to an online hard-iron estimate",
          "[estimator][phases]") {
    EstimatorParams params;
    params.online_hard_iron.use = OnlineHardIronUse::kAlways;
    Estimator estimator(params);
    const Calibration stored = storedCalibration();
    estimator.setCalibration(stored);
    // A magnet arrives: the sensor's hard iron is 0.5 of the field away from the stored one.
    SyntheticSensor magnet = sensorWith(stored);
    magnet.hard_iron += Vec3(0.5, 0.0, 0.0);
    SyntheticRun run(magnet, Quat::Identity(), 3);
    run.hold(2.0);
    for (int i = 0; i < 12; ++i) {
        run.turn(Vec3(1.0, 0.3 * (i % 3), 0.5), 1.5, 1.5);
        run.turn(Vec3(0.2, 1.0, -0.4 * (i % 2)), -1.2, 1.5);
        run.hold(0.5);
    }
    feed(estimator, run);
    REQUIRE(estimator.onlineHardIronApplied() > 0);
    REQUIRE((estimator.calibration().hard_iron - stored.hard_iron).norm() > 0.2);
    CHECK((estimator.storedCalibration().hard_iron - stored.hard_iron).norm() < 1e-12);

    estimator.reset();
    CHECK(estimator.phase() == EstimatorPhase::kLearningReference);
    CHECK((estimator.calibration().hard_iron - stored.hard_iron).norm() < 1e-12);
    CHECK(estimator.calibration().valid);
}

TEST_CASE("reset during a calibration, or with calibrate_first, restarts the heading, not a procedure",
          "[estimator][phases]") {
    EstimatorParams params;
    params.calibrate_first = true;
    Estimator estimator(params);
    CHECK(estimator.phase() == EstimatorPhase::kCalibrating);
    estimator.reset();
    CHECK(estimator.phase() == EstimatorPhase::kLearningReference);
    estimator.startCalibration();
    CHECK(estimator.phase() == EstimatorPhase::kCalibrating);
    estimator.reset();
    CHECK(estimator.phase() == EstimatorPhase::kLearningReference);
}

TEST_CASE("a calibration that comes after the field was learnt from uncorrected readings brings its field",
          "[estimator][phases]") {
    // magheadd applies a device's calibration once the file is read, some samples into the
    // stream: a fast replay or a slow disk can let the first rest teach the field before that,
    // with the hard iron in it (here 0.5 of the field: the norm 1.39 where the field is 1.0).
    const Calibration stored = storedCalibration();
    SyntheticSensor sensor = sensorWith(stored);
    sensor.hard_iron = Vec3(0.5, 0.0, 0.3);
    Calibration calibration = stored;
    calibration.hard_iron = sensor.hard_iron;
    SyntheticRun run(sensor, Quat::Identity(), 5);
    run.hold(3.0);
    run.turn(Vec3(0.0, 0.0, 1.0), 1.0, 2.0);
    run.hold(3.0);
    Estimator estimator(EstimatorParams{});
    const std::size_t applied_at = 200;  // 2 s: after the first rest's 1 s
    int used_after = 0, with_field = 0;
    for (std::size_t i = 0; i < run.samples().size(); ++i) {
        if (i == applied_at) {
            REQUIRE(estimator.phase() == EstimatorPhase::kHeading);
            CHECK(std::abs(estimator.reference().intensity - (sensor.field_n + sensor.hard_iron).norm()) <
                  0.01);
            estimator.setCalibration(calibration);
            CHECK(estimator.reference().intensity == calibration.field_intensity);
            CHECK(estimator.reference().inclination == calibration.field_inclination);
        }
        const EstimatorOutput& out = estimator.update(run.samples()[i].sample);
        if (i < applied_at + 100 || !run.samples()[i].sample.has_mag) continue;
        used_after += out.mag_status == MagStatus::kUsed;
        with_field += std::abs(out.mag_norm_ratio - 1.0) < 0.05;
    }
    const int after = static_cast<int>(run.samples().size() - applied_at - 100);
    CHECK(with_field > 0.95 * after);
    CHECK(used_after > 0.9 * after);
}

TEST_CASE("the published magnetometer diagnostics are the ones the gates decided on", "[estimator][phases]") {
    Estimator estimator(EstimatorParams{});
    const Calibration stored = storedCalibration();
    estimator.setCalibration(stored);
    SyntheticSensor sensor = sensorWith(stored);
    SyntheticRun run(sensor, Quat::Identity(), 4);
    run.hold(3.0);
    run.turn(Vec3(0.0, 0.0, 1.0), 1.0, 2.0);
    const double gate_dip = EstimatorParams{}.heading.gate_dip_rad;
    const double gate_norm = EstimatorParams{}.heading.gate_norm_rel;
    int used = 0, rejected_dip = 0, rejected_norm = 0;
    // The second half carries a field tilted by 10 deg about north (same norm): a dip error the
    // accelerometer alone would not show while the sensor is level.
    const Quat tilt(Eigen::AngleAxisd(0.17, Vec3::UnitX()));
    for (std::size_t i = 0; i < run.samples().size(); ++i) {
        ImuSample sample = run.samples()[i].sample;
        const bool disturbed = i > run.samples().size() / 2;
        if (disturbed) sample.mag = tilt * (sample.mag - stored.hard_iron) + stored.hard_iron;
        if (i % 7 == 0 && disturbed) sample.mag *= 1.5;  // now and then the norm too
        const EstimatorOutput& out = estimator.update(sample);
        if (out.phase != EstimatorPhase::kHeading || out.mag_status == MagStatus::kNotInitialized) continue;
        INFO("sample " << i << " status " << toString(out.mag_status) << " dip error " << out.mag_dip_error
                       << " norm ratio " << out.mag_norm_ratio);
        REQUIRE(std::isfinite(out.mag_norm_ratio));
        REQUIRE(std::isfinite(out.mag_dip_error));
        // The gates run norm first, then dip; after a rejection the hold-off repeats its reason.
        const bool norm_out = std::abs(out.mag_norm_ratio - 1.0) > gate_norm;
        const bool dip_out = std::abs(out.mag_dip_error) > gate_dip;
        if (norm_out) {
            ++rejected_norm;
            CHECK(out.mag_status == MagStatus::kRejectedNorm);
        } else if (dip_out) {
            ++rejected_dip;
            CHECK(out.mag_status == MagStatus::kRejectedDip);
        }
        if (out.mag_status == MagStatus::kUsed) {
            ++used;
            CHECK_FALSE(norm_out);
            CHECK_FALSE(dip_out);
        }
    }
    CHECK(used > 100);
    CHECK(rejected_dip > 10);
    CHECK(rejected_norm > 10);
    // Without a magnetometer reading there is nothing to diagnose.
    ImuSample no_mag = run.samples().back().sample;
    no_mag.has_mag = false;
    no_mag.device_time_us += 10'000;
    const EstimatorOutput& out = estimator.update(no_mag);
    CHECK(std::isnan(out.mag_norm_ratio));
    CHECK(std::isnan(out.mag_dip_error));
    CHECK(std::isnan(out.mag_nis));
}

TEST_CASE("a break in the stream grows the uncertainty by its real length, or starts the attitude again",
          "[estimator][gap]") {
    Estimator estimator(EstimatorParams{});
    const Calibration stored = storedCalibration();
    estimator.setCalibration(stored);
    SyntheticRun before(sensorWith(stored), Quat::Identity(), 5);
    before.hold(3.0);
    const EstimatorOutput settled = feed(estimator, before);
    REQUIRE(settled.phase == EstimatorPhase::kHeading);
    // The filter's own part: the calibration's (here the car's iron the learning has not seen
    // yet) does not grow with a break.
    const double settled_std = settled.filterHeadingStd();

    // A short break (0.2 s): the same attitude, a larger std (0.5 rad/s for 0.2 s, about 6 deg).
    ImuSample resumed = before.samples().back().sample;
    resumed.device_time_us += 200'000;
    resumed.time_gap_us = 200'000;
    const EstimatorOutput short_gap = estimator.update(resumed);
    CHECK(short_gap.valid);
    CHECK(radToDeg(short_gap.heading_std) > 5.0);
    CHECK(short_gap.filterHeadingStd() > 5.0 * settled_std);

    // A long break (10 s) while the vehicle turned by 90 deg: the attitude starts again from the
    // next readings instead of holding the old heading with a small std.
    const std::int64_t resume_us = resumed.device_time_us + 10'000'000;
    SyntheticRun after(sensorWith(stored), Quat(Eigen::AngleAxisd(std::numbers::pi / 2, Vec3::UnitZ())), 6);
    after.hold(2.0);
    EstimatorOutput out;
    for (std::size_t i = 0; i < after.samples().size(); ++i) {
        ImuSample sample = after.samples()[i].sample;
        sample.device_time_us += resume_us;
        if (i == 0) sample.time_gap_us = 10'000'000;
        out = estimator.update(sample);
    }
    REQUIRE(out.valid);
    const Quat truth = after.samples().back().q_ns;
    const double true_heading = maghead::headingOf(truth.toRotationMatrix());
    CHECK(std::abs(radToDeg(wrapRadPi(out.heading_magnetic - true_heading))) < 2.0);
}

TEST_CASE("setDeclination turns the true heading and attitude and nothing else", "[estimator][declination]") {
    const Calibration stored = storedCalibration();
    Estimator magnetic(EstimatorParams{});
    Estimator turned(EstimatorParams{});
    magnetic.setCalibration(stored);
    turned.setCalibration(stored);
    SyntheticRun run(sensorWith(stored), Quat::Identity(), 4);
    run.hold(2.0);
    run.turn(Vec3::UnitZ(), 1.0, 3.0);
    const std::size_t half = run.samples().size();
    run.turn(Vec3(0.2, 0.1, 1.0), -2.0, 4.0);
    run.hold(1.0);
    const double declination = 0.3;
    int compared = 0;
    for (std::size_t i = 0; i < run.samples().size(); ++i) {
        if (i == half) turned.setDeclination(declination);
        const EstimatorOutput a = magnetic.update(run.samples()[i].sample);
        const EstimatorOutput& b = turned.update(run.samples()[i].sample);
        REQUIRE(a.valid == b.valid);
        REQUIRE(a.heading_magnetic == b.heading_magnetic);  // the filter is untouched
        REQUIRE(a.heading_std == b.heading_std);
        if (i < half || !b.valid) continue;
        ++compared;
        REQUIRE(std::abs(wrapRadPi(b.heading_true - a.heading_true - declination)) < 1e-12);
        const Mat3 c = b.q_nb_true.toRotationMatrix();
        REQUIRE(std::abs(wrapRadPi(std::atan2(c(1, 0), c(0, 0)) - b.heading_true)) < 1e-9);
    }
    CHECK(compared == 500);  // every sample after the change (5 s at 100 Hz)
}
