#include <catch2/catch.hpp>
#include <cmath>

#include "common/angles.hpp"
#include "estimation/estimator.hpp"
#include "estimation/heading_filter.hpp"

#include <random>
#include "synthetic.hpp"

using namespace maghead;
using namespace maghead::estimation;
using maghead::testing::SyntheticRun;
using maghead::testing::SyntheticSensor;

namespace {

/// A sensor in a unit field of 62 deg dip, the reference of filterSureOf's filters.
SyntheticSensor unitFieldSensor() {
    SyntheticSensor sensor;
    const double dip = degToRad(62.0);
    sensor.field_n = Vec3(std::cos(dip), 0.0, std::sin(dip));
    return sensor;
}

/// A filter against that field, started at `heading` and sure of it (P collapsed: heading std
/// 0.18 deg), as after a long ride on a wrong gyro bias or a correction replaced under it.
HeadingFilter filterSureOf(double heading, const HeadingFilterParams& params = {}) {
    HeadingFilter filter(params);
    HeadingReference reference;
    reference.intensity = 1.0;
    reference.inclination = degToRad(62.0);
    filter.setReference(reference);
    filter.initialize(Quat(rotationAboutDown(heading)), 0);
    HeadingFilter::State s = filter.state();
    s.P.setZero();
    s.P.diagonal().head<6>() << 1e-6, 1e-6, 1e-5, 1e-10, 1e-10, 1e-10;
    filter.setState(s);
    return filter;
}

/// The sensor held level (its z axis up) at true_heading for `seconds`.
SyntheticRun levelHold(double true_heading, double seconds) {
    const Mat3 R_bs = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    SyntheticRun run(unitFieldSensor(), Quat(rotationAboutDown(true_heading)) * Quat(R_bs), 11);
    run.hold(seconds);
    return run;
}

HeadingFilterParams withoutNisGate() {
    HeadingFilterParams params;
    params.gate_nis = false;
    return params;
}

HeadingFilter filterAt(const Quat& q_nb, const Vec3& bias) {
    HeadingFilter filter;
    HeadingReference reference;
    reference.intensity = 1.0;
    reference.inclination = degToRad(62.0);
    filter.setReference(reference);
    filter.initialize(q_nb, 0);
    HeadingFilter::State s = filter.state();
    s.residual_gyr_bias = bias;
    filter.setState(s);
    return filter;
}

}  // namespace

TEST_CASE("stage 2 Jacobians match finite differences", "[estimation][stage2]") {
    const Quat q = quatFromRotationVector(Vec3(0.2, -0.3, 2.1));  // tilted, heading ~120 deg
    const HeadingFilter filter = filterAt(q, Vec3(1e-3, -2e-3, 5e-4));
    const double eps = 1e-6;
    const auto Ha = filter.accJacobian();
    const auto Hm = filter.magJacobian();
    const auto Hl = filter.levelJacobian();
    const auto Jpsi = filter.headingJacobian();
    for (int i = 0; i < HeadingFilter::kStates; ++i) {
        HeadingFilter::StateVector dx = HeadingFilter::StateVector::Zero();
        dx(i) = eps;
        HeadingFilter plus = filter;
        plus.setState(filter.injected(dx));
        dx(i) = -eps;
        HeadingFilter minus = filter;
        minus.setState(filter.injected(dx));
        const Vec3 dAcc = (plus.predictAcc() - minus.predictAcc()) / (2 * eps);
        const Vec3 dMag = (plus.predictMag() - minus.predictMag()) / (2 * eps);
        const Eigen::Vector2d dLevel = (plus.predictLevel() - minus.predictLevel()) / (2 * eps);
        INFO("state " << i << " acc numeric " << dAcc.transpose() << " analytic " << Ha.col(i).transpose());
        CHECK((dAcc - Ha.col(i)).norm() < 1e-6);
        INFO("mag numeric " << dMag.transpose() << " analytic " << Hm.col(i).transpose());
        CHECK((dMag - Hm.col(i)).norm() < 1e-6);
        INFO("level numeric " << dLevel.transpose() << " analytic " << Hl.col(i).transpose());
        CHECK((dLevel - Hl.col(i)).norm() < 1e-6);
        if (i < 3) {
            const double dPsi = wrapRadPi(plus.headingMagnetic() - minus.headingMagnetic()) / (2 * eps);
            INFO("heading numeric " << dPsi << " analytic " << Jpsi(0, i));
            CHECK(std::abs(dPsi - Jpsi(0, i)) < 1e-6);
        }
    }
}

TEST_CASE("stage 2 converges at rest to the true attitude and gyro bias", "[estimation][stage2]") {
    SyntheticSensor sensor;
    const Vec3 bias_s(0.002, -0.001, 0.0015);
    sensor.gyr_bias = bias_s;
    const double dip = degToRad(62.0);
    sensor.field_n = Vec3(std::cos(dip), 0.0, std::sin(dip));
    // Sensor frame = Xsens housing; the body is FRD: the default mounting diag(1,-1,-1).
    const Mat3 R_bs = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    const Quat q_nb_true(rotationAboutDown(degToRad(-140.0)));
    const Quat q_ns_true = q_nb_true * Quat(R_bs);
    SyntheticRun run(sensor, q_ns_true, 21);
    run.hold(60.0);

    HeadingFilter filter;
    HeadingReference reference;
    reference.intensity = 1.0;
    reference.inclination = dip;
    reference.declination = degToRad(5.0);
    filter.setReference(reference);
    for (const auto& t : run.samples()) filter.update(t.sample, true);

    const double error = radToDeg(wrapRadPi(filter.headingMagnetic() - degToRad(-140.0)));
    INFO("heading error " << error << " deg, std " << radToDeg(filter.headingStd()));
    CHECK(std::abs(error) < 0.3);
    CHECK(radToDeg(filter.headingStd()) < 1.0);
    CHECK(std::abs(error) < 4.0 * radToDeg(filter.headingStd()));
    CHECK(std::abs(radToDeg(wrapRadPi(filter.headingTrue() - filter.headingMagnetic())) - 5.0) < 1e-9);
    const Vec3 bias_b = R_bs * bias_s;
    INFO("bias expected " << bias_b.transpose() << " got " << filter.residualGyrBias().transpose());
    CHECK((filter.residualGyrBias() - bias_b).cwiseAbs().maxCoeff() < 1e-4);
    CHECK(std::abs(radToDeg(filter.roll())) < 0.2);
    CHECK(std::abs(radToDeg(filter.pitch())) < 0.2);
}

TEST_CASE("stage 2 gate rejects a field of the wrong size or dip and says why", "[estimation][stage2]") {
    SyntheticSensor sensor;
    const double dip = degToRad(62.0);
    sensor.field_n = Vec3(std::cos(dip), 0.0, std::sin(dip));
    const Mat3 R_bs = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    SyntheticRun run(sensor, Quat(R_bs), 5);
    run.hold(5.0);
    HeadingFilterParams params;
    params.mag_holdoff_s = 0.0;  // each gate on its own here; the hold-off has its own test
    HeadingFilter filter(params);
    HeadingReference reference;
    reference.intensity = 1.0;
    reference.inclination = dip;
    filter.setReference(reference);
    for (const auto& t : run.samples()) filter.update(t.sample, true);
    REQUIRE(filter.lastMagStatus() == MagStatus::kUsed);

    ImuSample strong = run.samples().back().sample;
    strong.device_time_us += 10000;
    strong.mag *= 1.2;  // 20 % too strong
    CHECK(filter.update(strong, true) == MagStatus::kRejectedNorm);

    ImuSample tilted = strong;
    tilted.device_time_us += 10000;
    tilted.mag = run.samples().back().sample.mag;
    // Same size, dip turned by 10 deg: rotate the field about the sensor's y axis.
    tilted.mag = Eigen::AngleAxisd(degToRad(10.0), Vec3::UnitY()) * tilted.mag;
    CHECK(filter.update(tilted, true) == MagStatus::kRejectedDip);

    ImuSample turned = tilted;
    turned.device_time_us += 10000;
    // Same size and dip, heading 20 deg off: only the innovation test can see it.
    turned.mag = Eigen::AngleAxisd(degToRad(20.0), Vec3::UnitZ()) * run.samples().back().sample.mag;
    CHECK(filter.update(turned, true) == MagStatus::kRejectedInnovation);
    CHECK(filter.lastMagNis() > 16.27);
}

TEST_CASE("stage 2 keeps the magnetometer out for the hold-off after a norm rejection",
          "[estimation][stage2]") {
    SyntheticSensor sensor;
    const double dip = degToRad(62.0);
    sensor.field_n = Vec3(std::cos(dip), 0.0, std::sin(dip));
    const Mat3 R_bs = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    SyntheticRun run(sensor, Quat(R_bs), 6);
    run.hold(12.0);
    HeadingFilter filter;  // default hold-off
    HeadingReference reference;
    reference.intensity = 1.0;
    reference.inclination = dip;
    filter.setReference(reference);
    const auto& samples = run.samples();
    const std::size_t disturbed_from = 500, disturbed_to = 600;  // 5 s to 6 s: 20 % too strong
    std::size_t first_used_after = 0;
    for (std::size_t i = 0; i < samples.size(); ++i) {
        ImuSample s = samples[i].sample;
        if (i >= disturbed_from && i < disturbed_to) s.mag *= 1.2;
        const MagStatus status = filter.update(s, true);
        if (i >= disturbed_from && i < disturbed_to) CHECK(status == MagStatus::kRejectedNorm);
        if (i >= disturbed_to && status == MagStatus::kUsed && first_used_after == 0) first_used_after = i;
        if (i >= disturbed_to && first_used_after == 0) CHECK(status == MagStatus::kRejectedNorm);
    }
    const double holdoff = static_cast<double>(first_used_after - disturbed_to) * 0.01;
    INFO("magnetometer back " << holdoff << " s after the field looked right again");
    CHECK(std::abs(holdoff - filter.params().mag_holdoff_s) < 0.015);
}

TEST_CASE("Estimator at 400 Hz with the magnetometer at 100 Hz: static, then a heading",
          "[estimation][rates]") {
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0.0, 1.0);
    Estimator estimator(EstimatorParams{});
    int static_count = 0, heading_count = 0;
    const int rate = 400;
    for (int i = 0; i < rate * 8; ++i) {
        ImuSample s;
        s.device_time_us = static_cast<std::int64_t>(i) * 1000000 / rate;
        s.acc = Vec3(0.01 * noise(rng), 0.01 * noise(rng), 9.81 + 0.01 * noise(rng));
        s.gyr = Vec3(1e-3 * noise(rng), 1e-3 * noise(rng), 1e-3 * noise(rng));
        s.has_acc = s.has_gyr = true;
        if (i % 4 == 0) {
            s.mag = Vec3(0.4 + 1e-3 * noise(rng), 0.05 + 1e-3 * noise(rng), -0.9 + 1e-3 * noise(rng));
            s.has_mag = true;
        }
        const EstimatorOutput& out = estimator.update(s);
        static_count += out.is_static ? 1 : 0;
        heading_count += out.valid ? 1 : 0;
    }
    INFO("static " << static_count << ", with heading " << heading_count << " of " << rate * 8);
    CHECK(static_count > rate * 7);   // the window is 0.15 s whatever the rate
    CHECK(heading_count > rate * 6);  // the field is learnt after 1 s of rest, mag or not on every sample
}

TEST_CASE("stage 2 recovers a heading far off after the innovation lockout", "[estimation][stage2]") {
    // The filter is sure of a heading 40 deg off (P collapsed, as after a long ride on a wrong
    // gyro bias); the field itself is right, so only the innovation test rejects it.
    const Mat3 R_bs = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    const double true_heading = degToRad(30.0);
    const Quat q_nb_true(rotationAboutDown(true_heading));
    SyntheticRun run(unitFieldSensor(), q_nb_true * Quat(R_bs), 8);
    run.hold(10.0);
    HeadingFilter filter = filterSureOf(true_heading + degToRad(40.0));

    const double lockout = filter.params().nis_lockout_s;
    double first_used_s = -1.0;
    for (const auto& t : run.samples()) {
        const double time_s = static_cast<double>(t.sample.device_time_us) * 1e-6;
        const MagStatus status = filter.update(t.sample, false);
        if (status == MagStatus::kUsed && first_used_s < 0.0) first_used_s = time_s;
        if (first_used_s < 0.0) REQUIRE(status == MagStatus::kRejectedInnovation);
        if (first_used_s >= 0.0 && time_s > first_used_s + 1.0) {
            // A second after the forced update the field is in use again and the heading back.
            const double error = radToDeg(wrapRadPi(filter.headingMagnetic() - true_heading));
            INFO("t " << time_s << " s: " << toString(status) << ", heading error " << error << " deg, std "
                      << radToDeg(filter.headingStd()) << " deg");
            REQUIRE(status == MagStatus::kUsed);
            REQUIRE(std::abs(error) < 1.0);
            REQUIRE(std::abs(error) < 3.0 * radToDeg(filter.headingStd()) + 0.1);
        }
    }
    INFO("first update " << first_used_s << " s");
    CHECK(std::abs(first_used_s - lockout) < 0.02);
}

TEST_CASE("a heading error the covariance does not hold is carried until the updates move it",
          "[estimation][stage2]") {
    // The filter sure of a heading 8 deg off, as after a correction replaced under it: the field
    // is right, the updates pull the heading over at the pace the filter's own gain allows.
    const Mat3 R_bs = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    const double true_heading = degToRad(30.0);
    SyntheticRun run(unitFieldSensor(), Quat(rotationAboutDown(true_heading)) * Quat(R_bs), 9);
    run.hold(120.0);
    HeadingFilterParams params;
    params.gate_nis = false;
    const double offset = degToRad(8.0);
    HeadingFilter filter = filterSureOf(true_heading + offset, params);
    filter.carryHeadingError(offset * offset);
    CHECK(filter.carriedHeadingStd() == Approx(offset));

    bool own_std_short = false;
    double worst_ratio = 0.0, error_deg = 0.0, worst_tracking = 0.0;
    for (const auto& t : run.samples()) {
        filter.update(t.sample, true);
        const double error = std::abs(wrapRadPi(filter.headingMagnetic() - true_heading));
        const double published = std::hypot(filter.headingStd(), filter.carriedHeadingStd());
        worst_ratio = std::max(worst_ratio, error / published);
        own_std_short = own_std_short || error > 3.0 * filter.headingStd();
        error_deg = radToDeg(error);
        // While the error is well above the noise the carried part is the error itself.
        if (radToDeg(error) > 0.5)
            worst_tracking = std::max(worst_tracking, std::abs(filter.carriedHeadingStd() / error - 1.0));
    }
    INFO("at the end: error " << error_deg << " deg, carried " << radToDeg(filter.carriedHeadingStd())
                              << " deg; worst error / published std " << worst_ratio
                              << ", carried part off the error by at most " << 100.0 * worst_tracking
                              << " % while above 0.5 deg");
    CHECK(own_std_short);         // the filter's own std alone does not cover the error
    CHECK(worst_ratio <= 3.0);    // with the carried part it does, all the way
    CHECK(error_deg < 1.0);       // the updates did move the heading
    CHECK(worst_tracking < 0.2);  // and the carried part went with it
    CHECK(radToDeg(filter.carriedHeadingStd()) < 0.1);
}

TEST_CASE("an error every outside heading shares is carried, not averaged away by repeating them",
          "[estimation][stage2]") {
    // Courses that all hold the same misalignment: 200 of them, each with 1 deg of its own noise.
    const double shared_std = degToRad(10.0), own_std = degToRad(1.0), course = degToRad(40.0);
    for (const bool shared : {true, false}) {
        HeadingFilter filter = filterSureOf(0.0);
        filter.absorbHeadingError(degToRad(30.0) * degToRad(30.0));  // as the first course finds it
        for (int i = 0; i < 200; ++i)
            REQUIRE(filter.updateHeading(course, own_std * own_std, 16.27,
                                         shared ? shared_std * shared_std : 0.0));
        const double published = std::hypot(filter.headingStd(), filter.carriedHeadingStd());
        INFO("shared " << shared << ": heading " << radToDeg(filter.headingMagnetic()) << " deg, own std "
                       << radToDeg(filter.headingStd()) << " deg, carried "
                       << radToDeg(filter.carriedHeadingStd()) << " deg");
        CHECK(radToDeg(std::abs(filter.headingMagnetic() - course)) < 0.1);  // the courses lead
        CHECK(radToDeg(filter.headingStd()) < 0.2);                          // their own noise averages
        if (shared) {
            CHECK(published >= 0.95 * shared_std);  // the shared error does not
            CHECK(published <= 1.05 * shared_std);
        } else {
            CHECK(filter.carriedHeadingStd() == 0.0);
        }
    }
}

TEST_CASE("a withheld magnetometer is judged but moves nothing until it is used again",
          "[estimation][stage2]") {
    const double true_heading = degToRad(30.0), held = degToRad(50.0);
    const SyntheticRun run = levelHold(true_heading, 4.0);
    HeadingFilter filter = filterSureOf(held, withoutNisGate());
    filter.absorbHeadingError(degToRad(30.0) * degToRad(30.0));  // would follow the field at once
    filter.withholdMagnetometer(true);
    const auto& samples = run.samples();
    const std::size_t half = samples.size() / 2;
    for (std::size_t i = 0; i < half; ++i)
        REQUIRE(filter.update(samples[i].sample, true) == MagStatus::kWithheld);
    CHECK(radToDeg(std::abs(wrapRadPi(filter.headingMagnetic() - held))) < 0.5);
    CHECK(filter.lastMagNormRatio() == Approx(1.0).margin(0.05));  // the reading is still judged
    filter.withholdMagnetometer(false);
    for (std::size_t i = half; i < samples.size(); ++i)
        REQUIRE(filter.update(samples[i].sample, true) == MagStatus::kUsed);
    CHECK(radToDeg(std::abs(wrapRadPi(filter.headingMagnetic() - true_heading))) < 1.0);
    filter.withholdMagnetometer(true);
    filter.initialize(Quat(rotationAboutDown(held)), 0);  // a new start uses the magnetometer again
    CHECK_FALSE(filter.magnetometerWithheld());
}

TEST_CASE("a realigned heading is set by the next reading that passes the gates, the tilt left as it was",
          "[estimation][stage2]") {
    const double true_heading = degToRad(30.0), held = degToRad(70.0);
    const SyntheticRun run = levelHold(true_heading, 6.0);
    const HeadingFilterParams params = withoutNisGate();
    HeadingFilter filter = filterSureOf(held, params);
    filter.carryHeadingError(degToRad(5.0) * degToRad(5.0));
    filter.realignHeading();
    const auto& samples = run.samples();

    // A reading off the field (a parked car beside) does not realign it, nor do the readings of
    // the hold-off after it.
    ImuSample disturbed = samples[0].sample;
    disturbed.mag *= 1.5;
    CHECK(filter.update(disturbed, true) == MagStatus::kRejectedNorm);
    std::size_t next = 1;
    double roll = filter.roll(), pitch = filter.pitch();
    for (; next < samples.size(); ++next) {
        roll = filter.roll();
        pitch = filter.pitch();
        if (filter.update(samples[next].sample, true) == MagStatus::kUsed) break;
        REQUIRE(radToDeg(std::abs(wrapRadPi(filter.headingMagnetic() - held))) < 0.1);
    }
    REQUIRE(next + 1 < samples.size());
    const double error_deg = radToDeg(std::abs(wrapRadPi(filter.headingMagnetic() - true_heading)));
    INFO("after the first reading: heading error " << error_deg << " deg, std "
                                                   << radToDeg(filter.headingStd()) << " deg");
    CHECK(error_deg < 1.0);  // 40 deg at once, no linear update's share
    CHECK(radToDeg(std::abs(filter.roll() - roll)) < 0.01);
    CHECK(radToDeg(std::abs(filter.pitch() - pitch)) < 0.01);
    CHECK(radToDeg(filter.headingStd()) > 0.1);  // one reading's noise
    CHECK(radToDeg(filter.headingStd()) < 3.0);
    CHECK(filter.carriedHeadingStd() == 0.0);  // the heading is the reading's now
    const HeadingFilter::State& state = filter.state();
    CHECK(state.P(3, 3) == Approx(params.initial_bias_std * params.initial_bias_std));
    CHECK(state.P(0, 0) == Approx(params.initial_tilt_std * params.initial_tilt_std));

    // Once only: the readings that follow update it as usual, and average their noise.
    const double std_after_first = filter.headingStd();
    for (std::size_t i = next + 1; i < samples.size(); ++i)
        REQUIRE(filter.update(samples[i].sample, true) == MagStatus::kUsed);
    CHECK(filter.headingStd() < 0.5 * std_after_first);
    CHECK(radToDeg(std::abs(wrapRadPi(filter.headingMagnetic() - true_heading))) < 0.5);
}
