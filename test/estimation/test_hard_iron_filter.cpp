#include <catch2/catch.hpp>
#include <cmath>

#include "common/angles.hpp"
#include "estimation/hard_iron_filter.hpp"
#include "synthetic.hpp"

using namespace maghead;
using namespace maghead::estimation;
using maghead::testing::SyntheticRun;
using maghead::testing::SyntheticSensor;

namespace {

SyntheticSensor typicalSensor() {
    SyntheticSensor sensor;
    sensor.gyr_bias = Vec3(0.003, -0.002, 0.0025);
    sensor.acc_bias = Vec3(0.04, -0.05, 0.03);
    sensor.hard_iron = Vec3(0.6, -0.4, 0.3);  // about the field's size
    return sensor;
}

// The paper's procedure: z up, x up, y up, with moves between, holds of `hold_s`.
SyntheticRun threeAxesUp(const SyntheticSensor& sensor, unsigned seed, double hold_s) {
    SyntheticRun run(sensor, Quat(rotationAboutDown(degToRad(40.0))), seed);
    run.hold(hold_s);                              // z vertical
    run.turn(Vec3::UnitY(), degToRad(90.0), 3.0);  // pitch up: x vertical
    run.hold(hold_s);
    run.turn(Vec3::UnitZ(), degToRad(90.0), 3.0);  // about the now horizontal z: y vertical
    run.hold(hold_s);
    return run;
}

}  // namespace

TEST_CASE("stage 1 Jacobians match finite differences", "[estimation][stage1]") {
    SyntheticSensor sensor = typicalSensor();
    SyntheticRun run = threeAxesUp(sensor, 7, 5.0);
    HardIronFilter filter;
    for (const auto& t : run.samples()) filter.update(t.sample, t.at_rest);
    REQUIRE(filter.initialized());

    const double eps = 1e-6;
    const auto Ha = filter.accJacobian();
    const auto Hm = filter.magJacobian();
    for (int i = 0; i < HardIronFilter::kStates; ++i) {
        HardIronFilter::StateVector dx = HardIronFilter::StateVector::Zero();
        dx(i) = eps;
        HardIronFilter plus = filter;
        plus.setState(filter.injected(dx));
        dx(i) = -eps;
        HardIronFilter minus = filter;
        minus.setState(filter.injected(dx));
        const Vec3 dAcc = (plus.predictAcc() - minus.predictAcc()) / (2 * eps);
        const Vec3 dMag = (plus.predictMag() - minus.predictMag()) / (2 * eps);
        INFO("state " << i << ": acc numeric " << dAcc.transpose() << " analytic "
                      << Ha.col(i).transpose());
        CHECK((dAcc - Ha.col(i)).norm() < 1e-6);
        INFO("state " << i << ": mag numeric " << dMag.transpose() << " analytic "
                      << Hm.col(i).transpose());
        CHECK((dMag - Hm.col(i)).norm() < 1e-6);
    }
}

TEST_CASE("stage 1 finds the hard iron from three axes up", "[estimation][stage1]") {
    const SyntheticSensor sensor = typicalSensor();
    const SyntheticRun run = threeAxesUp(sensor, 11, 30.0);
    HardIronFilter filter;
    for (const auto& t : run.samples()) filter.update(t.sample, t.at_rest);
    const double field = sensor.field_n.norm();
    const Vec3 error = filter.hardIron() - sensor.hard_iron;
    INFO("hard iron expected " << sensor.hard_iron.transpose() << " got "
                               << filter.hardIron().transpose() << " std "
                               << filter.hardIronStd().transpose());
    CHECK(error.cwiseAbs().maxCoeff() < 0.005 * field);
    CHECK(filter.hardIronStd().maxCoeff() < 0.005 * field);
    INFO("intensity expected " << field << " got " << filter.fieldIntensity());
    CHECK(std::abs(filter.fieldIntensity() - field) < 0.005 * field);
    const double dip = std::atan2(sensor.field_n.z(), sensor.field_n.x());
    CHECK(std::abs(filter.inclination() - dip) < degToRad(0.3));
    INFO("gyro bias expected " << sensor.gyr_bias.transpose() << " got "
                               << filter.gyrBias().transpose());
    CHECK((filter.gyrBias() - sensor.gyr_bias).cwiseAbs().maxCoeff() < 2e-4);
    INFO("acc bias expected " << sensor.acc_bias.transpose() << " got "
                              << filter.accBias().transpose());
    CHECK((filter.accBias() - sensor.acc_bias).cwiseAbs().maxCoeff() < 0.01);
    // Heading against magnetic north (the field here points north): the true attitude.
    const Quat truth = run.attitude();
    const double heading_error =
        radToDeg(wrapRadPi(headingOf(filter.attitudeMagnetic().toRotationMatrix()) -
                           headingOf(truth.toRotationMatrix())));
    INFO("heading error " << heading_error << " deg");
    CHECK(std::abs(heading_error) < 0.5);
}

TEST_CASE("stage 1 in one pose knows only the vertical axis, given the vertical field",
          "[estimation][stage1]") {
    const SyntheticSensor sensor = typicalSensor();
    SyntheticRun run(sensor, Quat::Identity(), 3);
    run.hold(30.0);
    HardIronFilterParams params;
    params.reference_vertical = sensor.field_n.z();
    params.reference_vertical_std = 0.001;
    HardIronFilter filter(params);
    for (const auto& t : run.samples()) filter.update(t.sample, t.at_rest);
    const Vec3 std = filter.hardIronStd();
    INFO("hard iron std " << std.transpose() << " estimate " << filter.hardIron().transpose());
    // The sensor z axis is vertical (level, z down): it is the known one (the paper's point).
    CHECK(std.z() < 0.01 * std.x());
    CHECK(std.z() < 0.01 * std.y());
    CHECK(std::abs(filter.hardIron().z() - sensor.hard_iron.z()) < 0.005);
    CHECK(filter.weakestAxis() != 2);
}

TEST_CASE("stage 1 without a reference learns nothing about the hard iron in one pose",
          "[estimation][stage1]") {
    const SyntheticSensor sensor = typicalSensor();
    SyntheticRun run(sensor, Quat::Identity(), 4);
    run.hold(30.0);
    HardIronFilter filter;
    for (const auto& t : run.samples()) filter.update(t.sample, t.at_rest);
    // Field and hard iron are not separable from one pose: the std stays near the prior of the
    // field (0.2 F independent of the first reading), 100 times what three poses give.
    INFO("hard iron std " << filter.hardIronStd().transpose());
    CHECK(filter.hardIronStd().minCoeff() > 0.2);
}
