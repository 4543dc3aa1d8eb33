// Issue 6 (a): a magnetic disturbance ends cleanly. A simulated drive (core/sim: MTi-G710
// noise and biases, hard iron, vibration) passes power lines on its second segment: a field
// disturbance of 25 % of the Earth's field that rises and falls smoothly (sin^2 envelope) over
// the middle 60 % of that segment's cruise. The filter is given the true calibration, so what
// is tested is stage 2 alone: its gate while disturbed, gyro-only heading, and the hand-back to
// the magnetometer when the disturbance fades.
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "common/angles.hpp"
#include "estimation/estimator.hpp"
#include "sim/simulator.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

sim::SimParams disturbedDrive(std::uint64_t seed) {
    sim::SimParams params;
    params.scenario = sim::Scenario::vehicle;
    params.seed = seed;
    params.vehicle.initial_stop_s = 20.0;
    params.vehicle.final_stop_s = 20.0;
    sim::DriveSegment before;
    before.length_m = 300.0;
    sim::DriveSegment disturbed;
    disturbed.length_m = 600.0;
    disturbed.disturbed = true;
    disturbed.turn_after_rad = degToRad(-90.0);
    sim::DriveSegment after;
    after.length_m = 400.0;
    params.vehicle.segments = {before, disturbed, after};
    return params;
}

struct Step {
    double t_s = 0.0;
    double error_deg = 0.0;        ///< estimate - truth, wrapped
    double std_deg = 0.0;          ///< the filter's own heading std
    double disturbance_rel = 0.0;  ///< |disturbance| / F
    bool disturbed = false;
    MagStatus status = MagStatus::kNoSample;
};

std::vector<Step> run(std::uint64_t seed) {
    const sim::SimParams params = disturbedDrive(seed);
    sim::Simulator simulator(params);
    EstimatorParams estimator_params;
    estimator_params.reference.declination = simulator.earthField_nT().declination_rad;
    Estimator estimator(estimator_params);
    sim::Frame frame;
    std::vector<Step> steps;
    const double field = simulator.earthFieldNed().norm();
    bool calibrated = false;
    while (simulator.next(frame)) {
        const auto& imu = frame.imu[0];
        if (!calibrated) {  // the truth, as a perfect stage 1 would hand it over
            Calibration calibration;
            calibration.valid = true;
            calibration.hard_iron = imu.hard_iron;
            calibration.gyr_bias = imu.gyro_bias;
            calibration.acc_bias = imu.accel_bias;
            calibration.field_intensity = field;
            calibration.field_inclination = simulator.earthField_nT().inclination_rad;
            estimator.setCalibration(calibration);
            calibrated = true;
        }
        const EstimatorOutput& out = estimator.update(imu.sample);
        if (out.phase != EstimatorPhase::kHeading || !out.valid) continue;
        Step step;
        step.t_s = frame.truth.t_s;
        step.error_deg = radToDeg(wrapRadPi(out.heading_true - frame.truth.heading_rad));
        step.std_deg = radToDeg(out.heading_std);
        step.disturbance_rel = frame.truth.disturbance_n.norm() / field;
        step.disturbed = frame.truth.disturbed;
        step.status = out.mag_status;
        steps.push_back(step);
    }
    return steps;
}

bool rejectedByNormOrDip(MagStatus status) {
    return status == MagStatus::kRejectedNorm || status == MagStatus::kRejectedDip;
}

}  // namespace

// Seeds draw the disturbance's direction (and the sensor errors): some directions show in the
// field's norm, others in its dip, some mostly in the heading (only the innovation test sees those).
TEST_CASE("a magnetic disturbance ends cleanly: rejected while strong, gyro heading, no jump at its end",
          "[estimation][stage2][sim][disturbance]") {
    for (const std::uint64_t seed : {1, 2, 3, 4, 5, 6}) {
        const std::vector<Step> steps = run(seed);
        std::size_t first = steps.size(), last = 0;
        for (std::size_t i = 0; i < steps.size(); ++i) {
            if (!steps[i].disturbed) continue;
            first = std::min(first, i);
            last = i;
        }
        REQUIRE(first < last);
        REQUIRE(first > 0);

        // While the disturbance is strong (over 10 % of the field): the gate says norm or dip.
        long strong = 0, rejected = 0;
        double worst_ratio_during = 0.0;
        for (std::size_t i = first; i <= last; ++i) {
            const Step& s = steps[i];
            worst_ratio_during = std::max(worst_ratio_during, std::abs(s.error_deg) / s.std_deg);
            if (s.disturbance_rel <= 0.1) continue;
            ++strong;
            rejected += rejectedByNormOrDip(s.status) ? 1 : 0;
        }
        const double rejected_fraction = static_cast<double>(rejected) / static_cast<double>(strong);
        // The heading rides on the gyro: its std grows, and the error stays within 3 std of it.
        const double std_growth = steps[last].std_deg - steps[first].std_deg;

        // After the end, 10 s: no step of the error larger than 3 std, the error within 3 std.
        double worst_step_ratio = 0.0, worst_ratio_after = 0.0;
        std::size_t after = 0;
        for (std::size_t i = last + 1; i < steps.size() && steps[i].t_s <= steps[last].t_s + 10.0; ++i) {
            const double step = std::abs(wrapDeg180(steps[i].error_deg - steps[i - 1].error_deg));
            worst_step_ratio = std::max(worst_step_ratio, step / steps[i].std_deg);
            worst_ratio_after = std::max(worst_ratio_after, std::abs(steps[i].error_deg) / steps[i].std_deg);
            ++after;
        }

        INFO("seed " << seed << ": disturbed " << steps[first].t_s << ".." << steps[last].t_s << " s, "
                     << rejected << " of " << strong << " strong samples rejected by norm/dip; std "
                     << steps[first].std_deg << " -> " << steps[last].std_deg << " deg; |error|/std up to "
                     << worst_ratio_during << " during, " << worst_ratio_after << " after; step/std up to "
                     << worst_step_ratio);
        REQUIRE(strong > 500);
        REQUIRE(after > 900);
        CHECK(rejected_fraction >= 0.85);
        CHECK(std_growth > 0.0);
        CHECK(worst_ratio_during <= 3.0);
        CHECK(worst_step_ratio <= 3.0);
        CHECK(worst_ratio_after <= 3.0);
    }
}
