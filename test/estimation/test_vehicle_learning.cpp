// Learning while driving (VehicleLearning, through the Estimator) on simulated car drives with
// the car's own iron (maghead-sim --car-iron) and no in-vehicle calibration: a wrong start.
// The design (the course model, the field check, no levelling) was settled while looking at
// seeds 11 to 14; the drives scored here are seeds 31 to 34, run once after that.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/angles.hpp"
#include "common/rotation.hpp"
#include "estimation/estimator.hpp"
#include "sim/simulator.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

enum class Stage1 { kBench, kNone };

struct Drive {
    std::uint64_t seed = 31;
    bool gnss = true;
    double gnss_until_s = 1e9;  ///< s of the drive after which no GNSS velocity comes
    Stage1 stage1 = Stage1::kBench;
    bool learning = true;
    bool apply_misalignment = false;
    double mount_yaw_deg = 0.0;  ///< the IMU turned about the vehicle's vertical (maghead-sim --mount-yaw)
    /// The car's iron (device units), instead of the seed's: the same car on another drive.
    std::optional<sim::CarIron> car_iron;
    /// A vehicle correction kept from an earlier drive, on top of the bench stage 1.
    std::optional<VehicleCorrection> kept_vehicle;
    /// > 0: the reference field's intensity is 20 % off until this s of the drive, when
    /// Estimator::setReference gives the right one (a user's first guess, then the model's).
    double field_right_from_s = 0.0;
    /// > 0: the car reverses out of its parking space first, this many s straight at 5 m/s
    /// (maghead-sim --reverse-first-s).
    double reverse_first_s = 0.0;
    int gnss_rate_hz = 4;  ///< the receiver's fixes per second
};

/// The first part of a drive, scored from its first estimate in kHeading (driving, undisturbed).
constexpr double kEarlyS = 150.0;

struct Result {
    double rmse_deg = 0.0, max_deg = 0.0;
    double within_3_sigma = 0.0;  ///< of the scored samples, |error| <= 3 heading_std
    long scored = 0;
    VehicleLearningEstimate learnt;
    bool applied = false;
    double mag_used_fraction = 0.0;  ///< of the undisturbed magnetometer readings in the scored part
    /// Before the learnt correction is in use (the whole drive, undisturbed): the car's iron as
    /// the learning does not know it yet. |error| <= 3 heading_std, and the worst |error| / std.
    double before_within_3_sigma = 0.0;
    double before_worst_ratio = 0.0;
    /// Once the learnt correction is in use (the whole drive, undisturbed): the worst |error| / std.
    double applied_worst_ratio = 0.0;
    double before_median_std_deg = 0.0;
    long before_scored = 0;
    /// The whole drive (undisturbed): the learnt correction's coming included.
    double whole_within_3_sigma = 0.0;
    /// The first kEarlyS s: RMSE, |error| <= 3 heading_std, median std.
    double early_rmse_deg = 0.0, early_within_3_sigma = 0.0, early_median_std_deg = 0.0;
    /// Magnetometer readings withheld (the GNSS course leading) before and after the learnt
    /// correction came into use, and the samples scored while withheld: RMSE, |error| <= 3 std.
    long withheld_before = 0, withheld_after = 0, led_scored = 0;
    double led_rmse_deg = 0.0, led_within_3_sigma = 0.0;
    /// The iron's heading error (VehicleLearningEstimate::uncorrected_heading_error) when the
    /// course first led, deg.
    double iron_error_when_led_deg = 0.0;
    /// While reversing straight at speed (the phase "reversing"): the share of samples on which
    /// the learning knew it, and the course observations made.
    double reversing_known = 0.0;
    long courses_while_reversing = 0;
    std::optional<Calibration> kept;  ///< Estimator::learntCalibration() at the end
    sim::CarIron car_iron;            ///< the car's iron as simulated
};

double median(std::vector<double> values) {
    if (values.empty()) return 0.0;
    const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
    std::nth_element(values.begin(), middle, values.end());
    return *middle;
}

/// The drive (maghead-sim --car-iron, the default vehicle route of the seed), scored on its
/// second half (drive and stops, undisturbed), against the vehicle's heading turned by the
/// mounting's yaw unless the misalignment is applied.
Result run(const Drive& d) {
    sim::SimParams sim_params;
    sim_params.scenario = sim::Scenario::vehicle;
    sim_params.seed = d.seed;
    sim_params.car_iron.enabled = true;
    sim_params.vehicle.reverse_s = d.reverse_first_s;
    sim_params.gnss_rate_hz = d.gnss_rate_hz;
    const double field_units = sim::Simulator(sim_params).earthField_nT().intensity / sim_params.mag_unit_nT;
    if (d.car_iron) {
        sim_params.car_iron.hard_iron_rel = d.car_iron->hard_iron / field_units;
        sim_params.car_iron.soft_iron = d.car_iron->soft_iron;
        sim_params.car_iron.drive_field_rel = d.car_iron->drive_field / field_units;
    }
    const double mount_yaw = degToRad(d.mount_yaw_deg);
    sim_params.imu[0].R_bs = rotationAboutDown(mount_yaw) * sim_params.imu[0].R_bs;
    sim::Simulator simulator(sim_params);
    const auto field = simulator.earthField_nT();

    EstimatorParams params;
    params.reference.intensity = field.intensity / sim_params.mag_unit_nT;  // the WMM, in device units
    params.reference.inclination = field.inclination_rad;
    params.reference.declination = field.declination_rad;
    params.vehicle_learning.enabled = d.learning;
    params.vehicle_learning.apply_misalignment = d.apply_misalignment;
    const ReferenceParams right_field = params.reference;
    if (d.field_right_from_s > 0.0) params.reference.intensity *= 0.8;
    Estimator estimator(params);

    sim::Frame frame;
    REQUIRE(simulator.next(frame));
    if (d.stage1 == Stage1::kBench) {  // the paper's stage 1 off the car: the sensor's own errors
        Calibration bench;
        bench.valid = true;
        bench.hard_iron = frame.imu[0].hard_iron;
        bench.hard_iron_std = Vec3::Constant(0.002);
        bench.gyr_bias = frame.imu[0].gyro_bias;
        bench.acc_bias = frame.imu[0].accel_bias;
        bench.field_intensity = params.reference.intensity;
        bench.field_inclination = params.reference.inclination;
        if (d.kept_vehicle) bench.vehicle = *d.kept_vehicle;
        estimator.setCalibration(bench);
    }
    const double duration = simulator.duration_s();
    const double expected_offset = d.apply_misalignment ? 0.0 : mount_yaw;
    Result r;
    double sum_sq = 0.0;
    long covered = 0, mag_readings = 0, mag_used = 0, before_covered = 0, whole_covered = 0, whole_scored = 0;
    std::vector<double> before_stds_deg, early_stds_deg;
    double early_sum_sq = 0.0, first_scored_t = -1.0, led_sum_sq = 0.0;
    long early_covered = 0, led_covered = 0;
    bool field_set = false;
    long reversing_samples = 0, reversing_known = 0;
    do {
        ImuSample sample = frame.imu[0].sample;
        // The device's GNSS velocity rides on the sample it came with, as from the Xbus stream.
        sample.has_gnss_velocity = d.gnss && frame.gnss.valid && frame.truth.t_s < d.gnss_until_s;
        sample.gnss_velocity_ne = frame.gnss.vel_ned_mps.head<2>();
        if (d.field_right_from_s > 0.0 && frame.truth.t_s >= d.field_right_from_s && !field_set) {
            estimator.setReference(right_field);
            field_set = true;
        }
        const bool applied_before = estimator.output().learning_applied;  // as this sample meets it
        const long courses_before = estimator.output().learning.course_updates;
        const EstimatorOutput& out = estimator.update(sample);
        if (out.mag_status == MagStatus::kWithheld) {
            if (r.withheld_before + r.withheld_after == 0)
                r.iron_error_when_led_deg = radToDeg(out.learning.uncorrected_heading_error);
            ++(applied_before ? r.withheld_after : r.withheld_before);
        }
        const auto& phase = simulator.phases()[static_cast<std::size_t>(frame.truth.phase)];
        if (phase.name == "reversing") {
            ++reversing_samples;
            reversing_known += out.learning.direction == TravelDirectionState::kReversing;
            r.courses_while_reversing += out.learning.course_updates - courses_before;
        }
        const bool driving = phase.kind == sim::PhaseKind::drive || phase.kind == sim::PhaseKind::stop;
        if (!driving || frame.truth.disturbed || !out.valid || out.phase != EstimatorPhase::kHeading)
            continue;
        const double error =
            std::abs(radToDeg(wrapRadPi(out.heading_true - frame.truth.heading_rad - expected_offset)));
        whole_covered += error <= 3.0 * radToDeg(out.heading_std);
        ++whole_scored;
        if (first_scored_t < 0.0) first_scored_t = frame.truth.t_s;
        if (frame.truth.t_s - first_scored_t < kEarlyS) {
            early_sum_sq += error * error;
            early_covered += error <= 3.0 * radToDeg(out.heading_std);
            early_stds_deg.push_back(radToDeg(out.heading_std));
        }
        if (out.mag_status == MagStatus::kWithheld) {
            led_sum_sq += error * error;
            led_covered += error <= 3.0 * radToDeg(out.heading_std);
            ++r.led_scored;
        }
        if (!out.learning_applied) {
            const double std_deg = radToDeg(out.heading_std);
            before_covered += error <= 3.0 * std_deg;
            r.before_worst_ratio = std::max(r.before_worst_ratio, error / std_deg);
            before_stds_deg.push_back(std_deg);
            ++r.before_scored;
        } else {
            r.applied_worst_ratio = std::max(r.applied_worst_ratio, error / radToDeg(out.heading_std));
        }
        if (frame.truth.t_s < 0.5 * duration) continue;
        sum_sq += error * error;
        r.max_deg = std::max(r.max_deg, error);
        covered += error <= 3.0 * radToDeg(out.heading_std);
        ++r.scored;
        if (sample.has_mag) {
            ++mag_readings;
            mag_used += out.mag_status == MagStatus::kUsed;
        }
    } while (simulator.next(frame));
    r.rmse_deg = std::sqrt(sum_sq / static_cast<double>(std::max(1L, r.scored)));
    r.within_3_sigma = static_cast<double>(covered) / static_cast<double>(std::max(1L, r.scored));
    r.mag_used_fraction = static_cast<double>(mag_used) / static_cast<double>(std::max(1L, mag_readings));
    r.whole_within_3_sigma =
        static_cast<double>(whole_covered) / static_cast<double>(std::max(1L, whole_scored));
    r.before_within_3_sigma =
        static_cast<double>(before_covered) / static_cast<double>(std::max(1L, r.before_scored));
    r.before_median_std_deg = median(before_stds_deg);
    const double early_scored = static_cast<double>(std::max<std::size_t>(1, early_stds_deg.size()));
    r.early_rmse_deg = std::sqrt(early_sum_sq / early_scored);
    r.early_within_3_sigma = static_cast<double>(early_covered) / early_scored;
    r.early_median_std_deg = median(early_stds_deg);
    r.led_rmse_deg = std::sqrt(led_sum_sq / static_cast<double>(std::max(1L, r.led_scored)));
    r.led_within_3_sigma = static_cast<double>(led_covered) / static_cast<double>(std::max(1L, r.led_scored));
    r.reversing_known =
        static_cast<double>(reversing_known) / static_cast<double>(std::max(1L, reversing_samples));
    r.kept = estimator.learntCalibration();
    r.car_iron = simulator.carIron();
    r.learnt = estimator.output().learning;
    r.applied = estimator.output().learning_applied;
    return r;
}

/// SEED's drive reversing out of its parking space first: 15 s straight at 5 m/s, far longer and
/// faster than a car reverses, and fast enough for a GNSS course.
Drive reversingFirst(std::uint64_t seed) {
    Drive d;
    d.seed = seed;
    d.reverse_first_s = 15.0;
    return d;
}

std::string describe(const Result& r) {
    return "RMSE " + std::to_string(r.rmse_deg) + " deg, max " + std::to_string(r.max_deg) + " deg, " +
           std::to_string(100.0 * r.within_3_sigma) + " % within 3 sigma, mag used " +
           std::to_string(100.0 * r.mag_used_fraction) + " %, " + std::to_string(r.learnt.course_updates) +
           " course updates, before the learnt correction " +
           std::to_string(100.0 * r.before_within_3_sigma) + " % within 3 sigma (worst " +
           std::to_string(r.before_worst_ratio) + " sigma over " + std::to_string(r.before_scored) +
           " samples, median std " + std::to_string(r.before_median_std_deg) + " deg), once applied worst " +
           std::to_string(r.applied_worst_ratio) + " sigma, the whole drive " +
           std::to_string(100.0 * r.whole_within_3_sigma) + " % within 3 sigma, predicted heading std " +
           std::to_string(radToDeg(r.learnt.predicted_heading_std)) + " deg, misalignment " +
           std::to_string(radToDeg(r.learnt.misalignment)) + " +- " +
           std::to_string(radToDeg(r.learnt.misalignment_std)) + " deg, applied " +
           (r.applied ? "yes" : "no") + "; magnetometer withheld " + std::to_string(r.withheld_before) +
           " readings before, " + std::to_string(r.withheld_after) + " after; while withheld RMSE " +
           std::to_string(r.led_rmse_deg) + " deg, " + std::to_string(100.0 * r.led_within_3_sigma) +
           " % within 3 sigma over " + std::to_string(r.led_scored) + " samples; the iron's error then " +
           std::to_string(r.iron_error_when_led_deg) + " deg";
}

}  // namespace

TEST_CASE("learning with GNSS converges from a wrong start on car drives it was not tuned on",
          "[vehicle_learning][sim]") {
    double worst_without = 0.0;
    for (const std::uint64_t seed : {31u, 32u, 33u}) {
        Drive d;
        d.seed = seed;
        const Result learnt = run(d);
        d.learning = false;
        const Result without = run(d);
        worst_without = std::max(worst_without, without.rmse_deg);
        INFO("seed " << seed << ": learning: " << describe(learnt) << "; without: " << describe(without));
        CHECK(learnt.applied);
        CHECK(learnt.rmse_deg < 3.0);  // the goal for learning with GNSS alone
        CHECK(learnt.mag_used_fraction > 0.9);
        CHECK(learnt.within_3_sigma > 0.9);
    }
    // Without learning the car's iron keeps the magnetometer out, and a wrong start stays.
    CHECK(worst_without > 3.0);
}

TEST_CASE("a reference field set right while driving starts the learning again on it",
          "[vehicle_learning][sim]") {
    // 60 s in: the learning has run against a field 20 % weak since the start. Kept against it,
    // its correction would scale the readings onto that field, which the norm gate then refuses.
    Drive d;
    d.seed = 31;
    d.field_right_from_s = 60.0;
    const Result r = run(d);
    INFO(describe(r));
    CHECK(r.applied);
    CHECK(r.rmse_deg < 3.0);
    CHECK(r.mag_used_fraction > 0.9);
    CHECK(r.within_3_sigma > 0.9);
}

TEST_CASE("a car that reverses out of its parking space first takes no course 180 deg off",
          "[vehicle_learning][sim]") {
    for (const std::uint64_t seed : {31u, 32u}) {
        const Result r = run(reversingFirst(seed));
        INFO("seed " << seed << ": " << describe(r) << "; reversing known on " << 100.0 * r.reversing_known
                     << " % of the reverse, " << r.courses_while_reversing
                     << " courses taken in it; the first " << kEarlyS << " s: RMSE " << r.early_rmse_deg
                     << " deg");
        // The IMU's acceleration against the GNSS speed tells the reverse from its first second.
        CHECK(r.reversing_known > 0.95);
        CHECK(r.courses_while_reversing == 0);
        CHECK(r.applied);
        CHECK(r.rmse_deg < 3.0);
        CHECK(r.within_3_sigma > 0.9);
        CHECK(r.whole_within_3_sigma > 0.9);
        // Until the first course forward the heading holds the car's iron's error (23 deg on seed
        // 31), for the reverse's 25 s longer: 9 and 3 deg here, seed 31 11 deg in the sanitizer
        // build, where courses taken 180 deg off put it beyond 60 deg.
        CHECK(r.early_rmse_deg < 20.0);
    }
}

TEST_CASE("learning with GNSS converges without any stage-1 calibration", "[vehicle_learning][sim]") {
    Drive d;
    d.seed = 34;
    d.stage1 = Stage1::kNone;
    const Result r = run(d);
    INFO(describe(r));
    CHECK(r.applied);
    CHECK(r.rmse_deg < 3.0);
}

TEST_CASE("the mounting's yaw misalignment is recovered from the GNSS course", "[vehicle_learning][sim]") {
    for (const double yaw_deg : {4.0, -2.5}) {
        Drive d;
        d.seed = 32;
        d.mount_yaw_deg = yaw_deg;
        const Result r = run(d);
        INFO("mount yaw " << yaw_deg << " deg: " << describe(r));
        // The misalignment is the course minus the IMU's heading: minus the IMU's turn.
        const double error_deg = radToDeg(r.learnt.misalignment) + yaw_deg;
        CHECK(std::abs(error_deg) <= 3.0 * radToDeg(r.learnt.misalignment_std) + 0.1);
        CHECK(radToDeg(r.learnt.misalignment_std) < 1.0);
        CHECK(r.rmse_deg < 3.0);  // the IMU's heading, misalignment not applied
        d.apply_misalignment = true;
        const Result applied = run(d);
        INFO("applied: " << describe(applied));
        CHECK(applied.rmse_deg < 3.0);  // now against the vehicle's heading
    }
}

TEST_CASE("without GNSS the learning claims no misalignment and no course and applies nothing",
          "[vehicle_learning][sim]") {
    Drive d;
    d.seed = 33;
    d.gnss = false;
    const Result r = run(d);
    INFO(describe(r));
    const VehicleLearningParams defaults;
    CHECK(r.learnt.running);
    CHECK(r.learnt.course_updates == 0);
    CHECK(r.learnt.misalignment == 0.0);
    CHECK(r.learnt.misalignment_std == Approx(defaults.initial_misalignment_std).epsilon(1e-9));
    // From a wrong start, the turns alone are not enough to trust.
    CHECK_FALSE(r.applied);
    CHECK(r.learnt.circle_updates > 0);  // it did learn from them
}

TEST_CASE("before and as the learnt correction comes into use the published std covers the car's iron",
          "[vehicle_learning][sim]") {
    // The car's iron can pass the norm gate and turn the heading by degrees the heading filter's
    // own std knows nothing of: the published std carries what the learning does not yet know.
    for (const std::uint64_t seed : {31u, 32u, 33u, 34u}) {
        Drive d;
        d.seed = seed;
        const Result r = run(d);
        INFO("seed " << seed << ": " << describe(r));
        REQUIRE(r.before_scored > 1000);
        CHECK(r.before_within_3_sigma >= 0.99);
        CHECK(r.whole_within_3_sigma >= 0.99);  // the learnt correction's coming included
    }
}

TEST_CASE("as the learnt correction in use is refined the published std keeps what the one before it left",
          "[vehicle_learning][sim]") {
    // Reversing first, seed 45 learns late and fast: the correction's predicted error falls by
    // degrees in seconds while the heading still holds the error the correction before gave.
    // When the published std followed the prediction: 95.9 % within 3 sigma, the worst 3.2 sigma.
    const Result r = run(reversingFirst(45));
    INFO(describe(r));
    REQUIRE(r.applied);
    CHECK(r.whole_within_3_sigma >= 0.99);
    CHECK(r.applied_worst_ratio < 3.0);
}

TEST_CASE("until the car's iron is learnt the GNSS course leads the heading and the magnetometer waits",
          "[vehicle_learning][sim]") {
    // Seeds 41 to 44, run once the design was settled on the eval's drives 901 to 905; 43 and 44
    // with the IMU turned on its mount by a misalignment the course's prior (0 +- 10 deg) does not know.
    for (const auto& [seed, yaw_deg] : {std::pair{41u, 0.0}, {42u, 0.0}, {43u, 6.0}, {44u, -6.0}}) {
        Drive d;
        d.seed = seed;
        d.mount_yaw_deg = yaw_deg;
        const Result r = run(d);
        INFO("seed " << seed << ", mount yaw " << yaw_deg << " deg: " << describe(r));
        CHECK(r.withheld_before > 1000);  // the course led
        CHECK(r.withheld_after == 0);     // the learnt correction brought the magnetometer back
        CHECK(r.applied);
        // Off by the misalignment the course holds, which nobody knows yet, and no more (the
        // magnetometer's error then, as the learning saw it, is in the message); and the
        // published std says so.
        CHECK(r.led_rmse_deg <= std::abs(yaw_deg) + 1.0);
        CHECK(r.led_within_3_sigma >= 0.99);
        CHECK(r.whole_within_3_sigma >= 0.99);
    }
}

TEST_CASE(
    "a GNSS lost while the course leads: the std covers the gyro's drift until the magnetometer is back",
    "[vehicle_learning][sim]") {
    for (const std::uint64_t seed : {45u, 46u}) {
        Drive d;
        d.seed = seed;
        d.gnss_until_s = 60.0;  // the course has led for a few stretches, then no fix
        const Result r = run(d);
        INFO("seed " << seed << ": " << describe(r));
        CHECK(r.withheld_before > 1000);
        CHECK(r.led_within_3_sigma >= 0.99);
        CHECK(r.whole_within_3_sigma >= 0.99);
        // The drive's turns finish what its few courses began: the magnetometer is back with it.
        CHECK(r.applied);
        CHECK(r.withheld_after == 0);
        CHECK(r.rmse_deg < 3.0);
    }
}

TEST_CASE("a learnt correction kept from one drive serves the same car's next drive from its start",
          "[vehicle_learning][sim]") {
    // What magheadd keeps in the calibration file (calibration.save_learnt) and loads at the next
    // start: the second drive (another route, the same car and mounting) begins from it.
    for (const auto& [first_seed, next_seed] : {std::pair{31u, 35u}, std::pair{34u, 36u}}) {
        Drive first;
        first.seed = first_seed;
        first.mount_yaw_deg = 2.0;
        const Result learnt = run(first);
        INFO("first drive, seed " << first_seed << ": " << describe(learnt));
        REQUIRE(learnt.kept);
        const VehicleCorrection& kept = learnt.kept->vehicle;
        CHECK(kept.source == VehicleCorrectionSource::kLearnt);
        CHECK(kept.valid);
        CHECK(std::abs(radToDeg(kept.misalignment) + 2.0) <= 3.0 * radToDeg(kept.misalignment_std) + 0.1);
        CHECK(kept.misalignment_std < degToRad(1.0));

        Drive next;
        next.seed = next_seed;
        next.mount_yaw_deg = 2.0;
        next.car_iron = learnt.car_iron;
        const Result scratch = run(next);
        next.kept_vehicle = kept;
        const Result resumed = run(next);
        INFO("next drive, seed " << next_seed << ", from scratch: early RMSE " << scratch.early_rmse_deg
                                 << " deg, median std " << scratch.early_median_std_deg << " deg; "
                                 << describe(scratch));
        INFO("from the kept correction: early RMSE "
             << resumed.early_rmse_deg << " deg, " << 100.0 * resumed.early_within_3_sigma
             << " % within 3 sigma, median std " << resumed.early_median_std_deg << " deg; "
             << describe(resumed));
        // From its start the heading is as good as the first drive left it, and says so.
        CHECK(resumed.early_rmse_deg < 1.0);
        CHECK(resumed.early_within_3_sigma >= 0.99);
        CHECK(resumed.early_median_std_deg < 0.25 * scratch.early_median_std_deg);
        CHECK(resumed.rmse_deg < 1.0);
        CHECK(resumed.whole_within_3_sigma >= 0.99);
    }
}

TEST_CASE("a kept misalignment starts the learning with its value and a std of at least 0.5 deg",
          "[vehicle_learning]") {
    VehicleCorrection kept;
    kept.valid = true;
    kept.source = VehicleCorrectionSource::kLearnt;
    kept.misalignment = degToRad(-2.0);
    kept.misalignment_std = degToRad(0.1);
    VehicleLearning learning;
    learning.start(kept, 1.1, degToRad(63.6), true);
    CHECK(learning.estimate().misalignment == Approx(degToRad(-2.0)));
    CHECK(learning.estimate().misalignment_std == Approx(0.0087));  // a mounting settles on its screws
    kept.misalignment_std = degToRad(3.0);
    learning.start(kept, 1.1, degToRad(63.6), true);
    CHECK(learning.estimate().misalignment_std == Approx(degToRad(3.0)));
    // Never wider than the configured prior, nor narrower when that is tighter than the floor.
    VehicleLearningParams tight;
    tight.initial_misalignment_std = degToRad(0.2);
    VehicleLearning narrow(tight);
    narrow.start(kept, 1.1, degToRad(63.6), true);
    CHECK(narrow.estimate().misalignment_std == Approx(degToRad(0.2)));
    // Never estimated (std 0): the prior's.
    kept.misalignment_std = 0.0;
    learning.start(kept, 1.1, degToRad(63.6), true);
    CHECK(learning.estimate().misalignment == 0.0);
    CHECK(learning.estimate().misalignment_std == Approx(VehicleLearningParams{}.initial_misalignment_std));
}

TEST_CASE("a power line met while the learning is still uncertain is not taken for the car's iron",
          "[vehicle_learning][sim]") {
    // Seed 23 meets a power line 50 s into the drive, when the estimate's own uncertainty still
    // lets the disturbance pass the field check: the course updates took it for the car's iron
    // (misalignment 35 +- 3.5 deg where it is 0) and the relearning after it ended 2 deg off with a
    // std of 0.7 deg. On the straight road the field stays what it was, whatever the estimate knows.
    Drive d;
    d.seed = 23;
    const Result r = run(d);
    INFO(describe(r));
    CHECK(r.applied);
    CHECK(r.learnt.relearned == 0);
    CHECK(r.rmse_deg < 1.0);
    CHECK(r.whole_within_3_sigma >= 0.99);
    CHECK(std::abs(radToDeg(r.learnt.misalignment)) <= 3.0 * radToDeg(r.learnt.misalignment_std) + 0.1);
}

TEST_CASE("a car whose iron outweighs the level field has its heading set by the first courses",
          "[vehicle_learning][sim]") {
    // The car's hard iron 1.6 times the Earth's level field, against it where the car stands:
    // the magnetometer reads the field 180 deg off. The first course on straight road turns the
    // heading by all of that; when a correction that large was applied as [1, dphi/2] it turned
    // by 115 deg and took the course's std (65 deg off at 10 deg), and later courses were refused.
    // Reversing first, the 90 deg turn out of the space teaches the learning part of the iron:
    // the iron's error taken at the estimate alone (53 deg where the heading was 180 deg off)
    // left 92 % of the drive within 3 sigma.
    for (const std::uint64_t seed : {31u, 32u, 33u, 34u}) {
        sim::SimParams sim_params;
        sim_params.scenario = sim::Scenario::vehicle;
        sim_params.seed = seed;
        const auto field = sim::Simulator(sim_params).earthField_nT();
        const double level_field = field.intensity / sim_params.mag_unit_nT * std::cos(field.inclination_rad);
        const double psi = sim_params.vehicle.initial_heading_rad - field.declination_rad;  // magnetic
        sim::CarIron iron;
        iron.enabled = true;
        iron.hard_iron = -1.6 * level_field * Eigen::Vector3d(std::cos(psi), -std::sin(psi), 0.0);
        for (const double reverse_s : {0.0, 15.0}) {
            Drive d;
            d.seed = seed;
            d.car_iron = iron;
            d.reverse_first_s = reverse_s;
            const Result r = run(d);
            INFO("seed " << seed << ", reversing first for " << reverse_s << " s: " << describe(r));
            CHECK(r.applied);
            CHECK(r.rmse_deg < 1.0);
            CHECK(r.whole_within_3_sigma >= 0.99);
        }
    }
}

TEST_CASE("learning with a receiver at 1 Hz converges as at 4 Hz", "[vehicle_learning][sim]") {
    // A consumer GPS beside the IMU gives a fix a second. When a fix older than 0.5 s counted as
    // none, no road was ever straight for long enough: no course, 4.1 to 18.4 deg RMSE.
    for (const std::uint64_t seed : {31u, 32u, 33u}) {
        Drive d;
        d.seed = seed;
        d.gnss_rate_hz = 1;
        const Result r = run(d);
        INFO("seed " << seed << " at 1 Hz: " << describe(r));
        CHECK(r.learnt.course_updates > 100);
        CHECK(r.applied);
        CHECK(r.rmse_deg < 1.0);
        CHECK(r.whole_within_3_sigma >= 0.99);
    }
}
