// The estimators against the simulator's truth (core/sim: MTi-G710 noise, biases, hard iron,
// vibration, power-line disturbances). Fixed seeds; figures from issue 5.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "common/angles.hpp"
#include "estimation/estimator.hpp"
#include "estimation/hard_iron_filter.hpp"
#include "estimation/static_detector.hpp"
#include "sim/simulator.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

struct DetectorScore {
    double precision = 0.0, recall = 0.0;
    double fastest_false_static_mps = 0.0;  ///< the highest speed at which motion was called static
};

DetectorScore scoreDetector(sim::SimParams params, const StaticDetectorParams& detector_params = {}) {
    sim::Simulator simulator(params);
    StaticDetector detector(detector_params);
    detector.setGyroBiasKnown(true);  // fed the true bias: scores the detector alone
    sim::Frame frame;
    long tp = 0, fp = 0, fn = 0;
    double fastest = 0.0;
    while (simulator.next(frame)) {
        const auto& imu = frame.imu[0];
        const bool detected =
            detector.update(imu.sample.acc, imu.sample.gyr - imu.gyro_bias, simulator.samplePeriod());
        tp += detected && frame.truth.is_static;
        fp += detected && !frame.truth.is_static;
        fn += !detected && frame.truth.is_static;
        if (detected && !frame.truth.is_static) fastest = std::max(fastest, frame.truth.vel_ned_mps.norm());
    }
    return {static_cast<double>(tp) / static_cast<double>(tp + fp),
            static_cast<double>(tp) / static_cast<double>(tp + fn), fastest};
}

struct HeadingScore {
    double rmse_deg = 0.0, max_deg = 0.0;
    double within_3_sigma = 0.0;  ///< fraction of scored samples with |error| <= 3 heading_std
    double median_std_deg = 0.0;
    /// The heading filter's own part of the std (the published one without the calibration's): in
    /// vehicle mode without GNSS the learning never vouches for the car's iron, whose part stays.
    double median_filter_std_deg = 0.0;
    double disturbed_max_deg = 0.0;
    long samples = 0;
    Calibration calibration;
    bool calibrated = false;
    VehicleLearningEstimate learnt;  ///< at the end of the drive
};

EstimatorParams paramsFor(const sim::SimParams& sim_params, bool calibrate) {
    EstimatorParams params;
    params.calibrate_first = calibrate;
    params.reference.declination = sim::Simulator(sim_params).earthField_nT().declination_rad;
    if (!calibrate) {  // an uncalibrated field is far from any reference: no gate can work
        params.heading.gate_norm = false;
        params.heading.gate_dip = false;
        params.heading.gate_nis = false;
    }
    return params;
}

HeadingScore scoreDrive(const sim::SimParams& sim_params, bool calibrate) {
    sim::Simulator simulator(sim_params);
    Estimator estimator(paramsFor(sim_params, calibrate));
    sim::Frame frame;
    HeadingScore score;
    double sum_sq = 0.0;
    std::vector<double> stds, filter_stds;
    long covered = 0;
    while (simulator.next(frame)) {
        const EstimatorOutput out = estimator.update(frame.imu[0].sample);
        const auto& phase = simulator.phases()[static_cast<std::size_t>(frame.truth.phase)];
        const bool driving_part = phase.kind == sim::PhaseKind::drive || phase.kind == sim::PhaseKind::stop;
        if (out.phase != EstimatorPhase::kHeading || !out.valid || !driving_part) continue;
        const double error = std::abs(radToDeg(wrapRadPi(out.heading_true - frame.truth.heading_rad)));
        if (frame.truth.disturbed) {
            score.disturbed_max_deg = std::max(score.disturbed_max_deg, error);
            continue;
        }
        sum_sq += error * error;
        score.max_deg = std::max(score.max_deg, error);
        ++score.samples;
        stds.push_back(radToDeg(out.heading_std));
        covered += error <= 3.0 * stds.back();
        filter_stds.push_back(radToDeg(out.filterHeadingStd()));
    }
    score.rmse_deg = std::sqrt(sum_sq / static_cast<double>(std::max(1L, score.samples)));
    score.within_3_sigma = static_cast<double>(covered) / static_cast<double>(std::max(1L, score.samples));
    if (!stds.empty()) {
        std::nth_element(stds.begin(), stds.begin() + static_cast<std::ptrdiff_t>(stds.size() / 2),
                         stds.end());
        score.median_std_deg = stds[stds.size() / 2];
        const auto middle = filter_stds.begin() + static_cast<std::ptrdiff_t>(filter_stds.size() / 2);
        std::nth_element(filter_stds.begin(), middle, filter_stds.end());
        score.median_filter_std_deg = *middle;
    }
    score.calibration = estimator.calibration();
    score.learnt = estimator.output().learning;
    score.calibrated = estimator.calibration().valid;
    return score;
}

sim::SimParams driveWithCalibration(std::uint64_t seed) {
    sim::SimParams params;
    params.scenario = sim::Scenario::vehicle;
    params.vehicle.with_calibration = true;
    params.calibration.hold_s = 45.0;  // the procedure needs 30 s per pose (the paper held 120 s)
    params.seed = seed;
    return params;
}

}  // namespace

TEST_CASE("detector precision and recall on a simulated calibration session and drive",
          "[estimation][detector][sim]") {
    sim::SimParams calibration;
    calibration.scenario = sim::Scenario::calibration;
    const DetectorScore cal = scoreDetector(calibration);
    INFO("calibration: precision " << cal.precision << " recall " << cal.recall);
    CHECK(cal.precision >= 0.99);
    CHECK(cal.recall >= 0.99);

    sim::SimParams drive;
    drive.scenario = sim::Scenario::vehicle;
    const DetectorScore veh = scoreDetector(drive);
    INFO("drive: precision " << veh.precision << " recall " << veh.recall);
    CHECK(veh.precision >= 0.99);
    CHECK(veh.recall >= 0.99);
}

TEST_CASE("detector with noise_adapt_max on an IMU with eight times the MTi's accelerometer noise",
          "[estimation][detector][sim]") {
    StaticDetectorParams adaptive;
    adaptive.noise_adapt_max = 3.0;
    for (const auto scenario : {sim::Scenario::calibration, sim::Scenario::vehicle}) {
        sim::SimParams params;
        params.scenario = scenario;
        params.imu[0].accel_noise_density *= 8.0;
        const DetectorScore fixed = scoreDetector(params);
        const DetectorScore learnt = scoreDetector(params, adaptive);
        INFO((scenario == sim::Scenario::calibration ? "calibration" : "drive")
             << ": fixed s_a: recall " << fixed.recall << "; learnt: precision " << learnt.precision
             << " recall " << learnt.recall << ", motion called static up to "
             << learnt.fastest_false_static_mps << " m/s");
        CHECK(fixed.recall < 0.5);
        // The learnt noise has to rise first (the first hold is partly missed); the window mean
        // is noisier, so a vehicle creeping off or into a stop hides for longer, never a faster one.
        CHECK(learnt.recall >= 0.85);
        CHECK(learnt.precision >= 0.95);
        CHECK(learnt.fastest_false_static_mps < 1.0);

        // On the MTi's own noise the learnt floor stays below s_a: nothing changes.
        params.imu[0].accel_noise_density /= 8.0;
        const DetectorScore mti = scoreDetector(params, adaptive);
        INFO("MTi noise, learnt: precision " << mti.precision << " recall " << mti.recall);
        CHECK(mti.precision >= 0.99);
        CHECK(mti.recall >= 0.99);
    }
}

TEST_CASE("stage 1 on a simulated calibration session finds the hard iron", "[estimation][stage1][sim]") {
    sim::SimParams params;
    params.scenario = sim::Scenario::calibration;
    params.seed = 3;
    sim::Simulator simulator(params);
    StaticDetector detector;
    HardIronFilter filter;
    sim::Frame frame;
    std::vector<ImuSample> rest_samples;
    Vec3 true_hard_iron = Vec3::Zero();
    while (simulator.next(frame)) {
        const ImuSample& s = frame.imu[0].sample;
        detector.setGyroBiasKnown(filter.initialized() && filter.gyrBiasStd().maxCoeff() < 1e-3);
        const bool rest = detector.update(s.acc, s.gyr - filter.gyrBias(), simulator.samplePeriod());
        filter.update(s, rest);
        if (frame.truth.is_static && s.has_mag) rest_samples.push_back(s);
        true_hard_iron = frame.imu[0].hard_iron;
    }
    const double F = simulator.earthFieldNed().norm();
    const Vec3 error = filter.hardIron() - true_hard_iron;
    INFO("hard iron expected " << true_hard_iron.transpose() << " got " << filter.hardIron().transpose()
                               << " (error " << (100.0 * error / F).transpose() << " % of F, std "
                               << (100.0 * filter.hardIronStd() / F).transpose() << " %)");
    CHECK(error.cwiseAbs().maxCoeff() < 0.005 * F);

    // The paper's Fig. 5 pattern: the field modulus at rest, before and after calibration
    // (before, it changes from pose to pose by the hard iron; after, it is the reference).
    double after = 0.0, before_min = 1e9, before_max = 0.0, after_worst = 0.0;
    for (const ImuSample& s : rest_samples) {
        const double raw = s.mag.norm();
        const double corrected = (s.mag - filter.hardIron()).norm();
        before_min = std::min(before_min, raw);
        before_max = std::max(before_max, raw);
        after += corrected;
        after_worst = std::max(after_worst, std::abs(corrected / F - 1.0));
    }
    after /= static_cast<double>(rest_samples.size());
    INFO("|m| at rest: before " << before_min << " to " << before_max << ", after: mean " << after
                                << " worst " << 100.0 * after_worst << " % off, reference " << F);
    CHECK(std::abs(after / F - 1.0) < 0.005);
    CHECK((before_max - before_min) / F > 0.3);
    CHECK(after_worst < 0.02);  // single samples: noise (50 nT) and the remaining error
    CHECK(std::abs(filter.fieldIntensity() / F - 1.0) < 0.005);
    CHECK(std::abs(radToDeg(filter.inclination() - simulator.earthField_nT().inclination_rad)) < 0.5);
}

TEST_CASE("calibration procedure on a simulated session: three poses, then done", "[estimation][sim]") {
    sim::SimParams params;
    params.scenario = sim::Scenario::calibration;
    sim::Simulator simulator(params);
    StaticDetector detector;
    CalibrationProcedure procedure;
    sim::Frame frame;
    int turns_requested = 0;
    CalibrationStep last = procedure.step();
    while (simulator.next(frame) && procedure.step() != CalibrationStep::kDone &&
           procedure.step() != CalibrationStep::kFailed) {
        const ImuSample& s = frame.imu[0].sample;
        const HardIronFilter& f = procedure.filter();
        detector.setGyroBiasKnown(f.initialized() && f.gyrBiasStd().maxCoeff() < 1e-3);
        const bool rest = detector.update(s.acc, s.gyr - f.gyrBias(), simulator.samplePeriod());
        const CalibrationStep step = procedure.update(s, rest);
        if (step == CalibrationStep::kTurn && last != CalibrationStep::kTurn) ++turns_requested;
        last = step;
    }
    INFO("step " << toString(procedure.step()) << " failure " << toString(procedure.failure()) << ": "
                 << procedure.instruction());
    REQUIRE(procedure.step() == CalibrationStep::kDone);
    CHECK(procedure.posesCounted() == 3);
    CHECK(turns_requested == 2);
    CHECK(procedure.result().valid);
}

TEST_CASE(
    "calibration procedure starts a hold over when the device moves before it is done, and does not fail",
    "[estimation][sim]") {
    sim::SimParams params;
    params.scenario = sim::Scenario::calibration;
    params.calibration.hold_s = 10.0;  // shorter than the procedure's 30 s holds
    sim::Simulator simulator(params);
    StaticDetector detector;
    CalibrationProcedure procedure;
    sim::Frame frame;
    while (simulator.next(frame)) {
        const ImuSample& s = frame.imu[0].sample;
        const HardIronFilter& f = procedure.filter();
        detector.setGyroBiasKnown(f.initialized() && f.gyrBiasStd().maxCoeff() < 1e-3);
        procedure.update(s, detector.update(s.acc, s.gyr - f.gyrBias(), simulator.samplePeriod()));
    }
    // Every 10 s hold was cut short by the turn to the next pose: each started over, none counted,
    // and the run waits for a pose held long enough (only the timeout would end it).
    CHECK(procedure.step() != CalibrationStep::kFailed);
    CHECK(procedure.failure() == CalibrationFailure::kNone);
    CHECK(procedure.posesCounted() == 0);
    CHECK(procedure.interruptedHolds() >= 2);
}

TEST_CASE("calibration procedure asks only for poses not yet held, up then down", "[estimation][sim]") {
    // Three poses are counted (x, y, z up) but the hard iron is asked to be more precise than they
    // give: the next pose must be a new one, so an axis pointing down.
    sim::SimParams params;
    params.scenario = sim::Scenario::calibration;
    params.calibration.hold_s = 45.0;
    sim::Simulator simulator(params);
    StaticDetector detector;
    CalibrationProcedureParams procedure_params;
    procedure_params.good_enough_rel = 1e-9;  // never precise enough
    CalibrationProcedure procedure(procedure_params);
    sim::Frame frame;
    std::vector<int> asked;
    const double min_cos = std::cos(procedure_params.min_pose_separation);
    while (simulator.next(frame)) {
        const ImuSample& s = frame.imu[0].sample;
        const HardIronFilter& f = procedure.filter();
        detector.setGyroBiasKnown(f.initialized() && f.gyrBiasStd().maxCoeff() < 1e-3);
        procedure.update(s, detector.update(s.acc, s.gyr - f.gyrBias(), simulator.samplePeriod()));
        if (procedure.step() != CalibrationStep::kTurn ||
            (!asked.empty() && asked.back() == procedure.requestedAxis()))
            continue;
        asked.push_back(procedure.requestedAxis());
        // What is asked for is a direction away from every pose held so far.
        const Vec3 up = upDirection(procedure.requestedAxis());
        for (int i = 0; i < procedure.posesCounted(); ++i) {
            INFO("asked pose " << procedure.requestedAxis() << " against held pose " << i);
            CHECK(up.dot(procedure.countedPoseUp(i)) < min_cos);
        }
    }
    REQUIRE(procedure.posesCounted() == 3);
    REQUIRE(asked.size() == 3);  // after each of the three poses
    CHECK(asked.back() >= 3);    // all three axes were up once: the fourth pose points one down
}

TEST_CASE("calibration procedure times out", "[estimation][sim]") {
    sim::SimParams params;
    params.scenario = sim::Scenario::calibration;
    sim::Simulator simulator(params);
    CalibrationProcedureParams procedure_params;
    procedure_params.timeout_s = 100.0;  // the session needs about 290 s
    CalibrationProcedure procedure(procedure_params);
    StaticDetector detector;
    sim::Frame frame;
    while (simulator.next(frame)) {
        const ImuSample& s = frame.imu[0].sample;
        procedure.update(s, detector.update(s.acc, s.gyr, simulator.samplePeriod()));
    }
    CHECK(procedure.step() == CalibrationStep::kFailed);
    CHECK(procedure.failure() == CalibrationFailure::kTimeout);
}

TEST_CASE("stage 2 on a simulated drive after calibration, and without", "[estimation][stage2][sim]") {
    const sim::SimParams params = driveWithCalibration(1);
    const HeadingScore calibrated = scoreDrive(params, true);
    INFO("after calibration: RMSE " << calibrated.rmse_deg << " deg, max " << calibrated.max_deg
                                    << " deg outside disturbances (" << calibrated.samples
                                    << " samples), max in disturbances " << calibrated.disturbed_max_deg);
    REQUIRE(calibrated.calibrated);
    REQUIRE(calibrated.samples > 30000);
    CHECK(calibrated.rmse_deg <= 0.5);
    CHECK(calibrated.max_deg <= 2.0);
    CHECK(calibrated.disturbed_max_deg <= 5.0);  // issue 6: the paper saw 32 deg there

    const HeadingScore raw = scoreDrive(params, false);
    INFO("without calibration: RMSE " << raw.rmse_deg << " deg, max " << raw.max_deg);
    CHECK(raw.rmse_deg > 10.0 * calibrated.rmse_deg);
    CHECK(raw.max_deg > 5.0 * calibrated.max_deg);

    // The published std covers the error either way: uncalibrated it says the heading is poor.
    INFO("3-sigma coverage: calibrated "
         << calibrated.within_3_sigma << " (median std " << calibrated.median_std_deg << " deg, the filter's "
         << calibrated.median_filter_std_deg << " deg), uncalibrated " << raw.within_3_sigma
         << " (median std " << raw.median_std_deg << " deg)");
    CHECK(calibrated.within_3_sigma >= 0.99);
    CHECK(calibrated.median_filter_std_deg < 1.0);
    CHECK(raw.within_3_sigma >= 0.99);
    CHECK(raw.median_std_deg > raw.rmse_deg / 3.0);
}

TEST_CASE("vehicle mode on hard drives: 0.8 g braking and acceleration, 3 g potholes, 15 % grades",
          "[estimation][stage2][sim][harsh]") {
    // Seeds 1 and 2 draw two routes; nothing was chosen on them.
    for (const std::uint64_t seed : {1u, 2u}) {
        sim::SimParams params = driveWithCalibration(seed);
        params.vehicle.withHarshDriving();
        const HeadingScore score = scoreDrive(params, true);
        INFO("seed " << seed << ": RMSE " << score.rmse_deg << " deg, max " << score.max_deg << " deg over "
                     << score.samples << " samples, " << 100.0 * score.within_3_sigma
                     << " % within 3 sigma (median sigma " << score.median_std_deg << " deg, the filter's "
                     << score.median_filter_std_deg << " deg), max in disturbances "
                     << score.disturbed_max_deg << " deg; learnt offset "
                     << score.learnt.offset_b.head<2>().transpose() << " +- "
                     << score.learnt.offset_std_b.head<2>().transpose() << ", uncorrected heading error "
                     << radToDeg(score.learnt.uncorrected_heading_error) << " deg, predicted std "
                     << radToDeg(score.learnt.predicted_heading_std) << " deg");
        REQUIRE(score.calibrated);
        REQUIRE(score.samples > 20000);
        CHECK(score.rmse_deg <= 1.0);
        CHECK(score.max_deg <= 3.0);
        CHECK(score.disturbed_max_deg <= 5.0);
        CHECK(score.within_3_sigma >= 0.99);
        CHECK(score.median_filter_std_deg < 1.5);
    }
}

TEST_CASE("two parallel IMUs agree when parked after calibration", "[estimation][stage2][sim]") {
    sim::SimParams params = driveWithCalibration(2);
    params.scenario = sim::Scenario::two_imu;
    // A short drive with two stops is enough to compare them parked.
    sim::DriveSegment segment;
    segment.length_m = 200.0;
    segment.stop_after = true;
    params.vehicle.segments = {segment, segment, segment};
    sim::Simulator simulator(params);
    Estimator first(paramsFor(params, true));
    Estimator second(paramsFor(params, true));
    sim::Frame frame;
    double max_difference = 0.0;
    long parked = 0;
    while (simulator.next(frame)) {
        const EstimatorOutput a = first.update(frame.imu[0].sample);
        const EstimatorOutput b = second.update(frame.imu[1].sample);
        const auto& phase = simulator.phases()[static_cast<std::size_t>(frame.truth.phase)];
        if (phase.kind != sim::PhaseKind::stop || a.phase != EstimatorPhase::kHeading ||
            b.phase != EstimatorPhase::kHeading)
            continue;
        max_difference =
            std::max(max_difference, std::abs(radToDeg(wrapRadPi(a.heading_true - b.heading_true))));
        ++parked;
    }
    INFO("parked samples " << parked << ", max heading difference " << max_difference << " deg");
    REQUIRE(parked > 5000);
    CHECK(max_difference <= 0.3);
}

TEST_CASE("Estimator: start, abort and finish a calibration, output carries the progress",
          "[estimation][sim]") {
    sim::SimParams params;
    params.scenario = sim::Scenario::calibration;
    sim::Simulator simulator(params);
    Estimator estimator(EstimatorParams{});
    sim::Frame frame;
    int count = 0;
    int max_poses = 0;
    bool saw_turn = false;
    while (simulator.next(frame)) {
        if (count == 300) {  // runs stage 2 (learnt reference) first, then is asked to calibrate
            CHECK(estimator.phase() == EstimatorPhase::kHeading);
            estimator.startCalibration();
        }
        if (count == 3000) {  // abort in the first hold, then start again
            CHECK(estimator.phase() == EstimatorPhase::kCalibrating);
            estimator.abortCalibration();
            CHECK(estimator.phase() == EstimatorPhase::kLearningReference);
            estimator.startCalibration();
        }
        const EstimatorOutput& out = estimator.update(frame.imu[0].sample);
        max_poses = std::max(max_poses, out.calibration.poses_counted);
        saw_turn = saw_turn || out.calibration.step == CalibrationStep::kTurn;
        ++count;
    }
    CHECK(saw_turn);
    CHECK(max_poses == 3);
    REQUIRE(estimator.calibrationResult().valid);
    CHECK(estimator.phase() == EstimatorPhase::kHeading);
    CHECK(estimator.calibration().valid);
    const double F = simulator.earthFieldNed().norm();
    CHECK((estimator.calibration().hard_iron - frame.imu[0].hard_iron).cwiseAbs().maxCoeff() < 0.005 * F);
}
