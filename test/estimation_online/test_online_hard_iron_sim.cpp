// The online hard-iron filter against known truth: the simulator (MTi-G710 noise, gyro bias,
// hard iron near the field's size) and exact synthetic rotations. Fixed seeds.
#include <catch2/catch.hpp>
#include <cmath>

#include "estimation/online_hard_iron.hpp"
#include "sim/simulator.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

// Static poses joined by hand moves: the rotation sequence of a calibration session, but the
// filter knows nothing of the procedure (holds of a few seconds only).
sim::SimParams rotationSequence(std::uint64_t seed) {
    sim::SimParams params;
    params.scenario = sim::Scenario::calibration;
    params.seed = seed;
    params.calibration.random_pose_count = 6;
    params.calibration.hold_s = 5.0;
    params.calibration.move_s = 6.0;
    params.calibration.withTremor();
    return params;
}

}  // namespace

TEST_CASE("online hard iron converges to the simulated truth after a rotation sequence",
          "[estimation][online_hard_iron][sim]") {
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
        sim::Simulator simulator(rotationSequence(seed));
        OnlineHardIron filter;
        sim::Frame frame;
        Vec3 truth = Vec3::Zero();
        bool converged_once = false;
        while (simulator.next(frame)) {
            filter.update(frame.imu[0].sample, frame.truth.is_static);
            truth = frame.imu[0].hard_iron;
            converged_once = converged_once || filter.converged();
        }
        const double F = simulator.earthFieldNed().norm();
        const Vec3 error = filter.hardIron() - truth;
        INFO("seed " << seed << ": hard iron expected " << truth.transpose() << " got "
                     << filter.hardIron().transpose() << " (error " << (100.0 * error / F).transpose()
                     << " % of F, std " << (100.0 * filter.hardIronStd() / F).transpose() << " %), quality "
                     << toString(filter.quality()));
        CHECK(converged_once);
        CHECK(filter.converged());
        CHECK(error.norm() < 0.02 * F);  // a few % of the field, as asked; |b| is 0.65 F here
        CHECK(std::abs(filter.fieldIntensity() - F) < 0.02 * F);
        // The reported std is not wildly optimistic: the error within 5 sigma per axis.
        CHECK((error.cwiseAbs().array() < 5.0 * filter.hardIronStd().array() + 0.002 * F).all());
    }
}

TEST_CASE("online hard iron: rotation about one axis leaves that axis unobserved (low coverage)",
          "[estimation][online_hard_iron]") {
    OnlineHardIron filter;
    const Vec3 truth(0.3, -0.5, 0.8);
    const Vec3 field_n(0.4, 0.0, 0.9);  // any fixed field
    const Vec3 rate(0.0, 0.0, 1.0);     // rad/s about sensor z
    const double dt = 0.01;
    std::uint64_t state = 12345;
    auto noise = [&state]() {  // fixed-seed uniform in [-0.5, 0.5]
        state = state * 6364136223846793005ULL + 1442695040888963407ULL;
        return static_cast<double>(state >> 11) / 9007199254740992.0 - 0.5;
    };
    Quat q_ns = Quat::Identity();
    for (int k = 0; k < 3000; ++k) {
        ImuSample s;
        s.device_time_us = static_cast<std::int64_t>(k) * 10000;
        if (k > 0) q_ns = (q_ns * quatFromRotationVector(rate * dt)).normalized();
        s.gyr = rate;
        s.mag = q_ns.conjugate() * field_n + truth + 0.004 * Vec3(noise(), noise(), noise());
        s.has_gyr = s.has_mag = true;
        filter.update(s, false);
    }
    const Vec3 got = filter.hardIron();
    INFO("expected " << truth.transpose() << " got " << got.transpose() << " std "
                     << filter.hardIronStd().transpose() << " quality " << toString(filter.quality()));
    CHECK(filter.quality() == OnlineHardIronQuality::kLowCoverage);
    CHECK_FALSE(filter.converged());
    CHECK(std::abs(got.x() - truth.x()) < 0.02);  // the turning axes are found
    CHECK(std::abs(got.y() - truth.y()) < 0.02);
    CHECK(filter.hardIronStd().z() > 0.1);  // and the filter says the spin axis is not
    CHECK(filter.hardIronStd().x() < 0.02);
}

TEST_CASE("online hard iron: a magnet attached while turning is re-acquired, a brief external field is not",
          "[estimation][online_hard_iron]") {
    OnlineHardIron filter;
    const Vec3 first(0.1, 0.0, -0.1), second(-0.2, 0.6, 0.4);
    const Vec3 field_n(0.45, 0.0, 0.9);
    const double dt = 0.01;
    Quat q_ns = Quat::Identity();
    int reacquisitions_at_pulse_end = -1;
    Vec3 before_pulse = Vec3::Zero(), after_pulse = Vec3::Zero();
    for (int k = 0; k < 6000; ++k) {
        const double t = k * dt;
        // Tumbling about a turning axis: every direction is covered within seconds.
        const Vec3 rate(1.2 * std::sin(0.7 * t), 1.0 * std::cos(0.45 * t), 0.8);
        ImuSample s;
        s.device_time_us = static_cast<std::int64_t>(k) * 10000;
        if (k > 0) q_ns = (q_ns * quatFromRotationVector(rate * dt)).normalized();
        s.gyr = rate;
        Vec3 external = Vec3::Zero();
        if (t >= 20.0 && t < 20.3) external = Vec3(0.5, 0.3, -0.2);  // passing a magnet in the room
        s.mag = q_ns.conjugate() * (field_n + external) + (t < 35.0 ? first : second);
        s.has_gyr = s.has_mag = true;
        filter.update(s, false);
        if (k == 1999) before_pulse = filter.hardIron();
        if (k == 2100) {
            after_pulse = filter.hardIron();
            reacquisitions_at_pulse_end = filter.reacquisitions();
        }
    }
    INFO("before the pulse " << before_pulse.transpose() << ", after " << after_pulse.transpose()
                             << "; final " << filter.hardIron().transpose() << " expected "
                             << second.transpose() << ", re-acquisitions " << filter.reacquisitions());
    CHECK((before_pulse - first).norm() < 0.01);
    CHECK((after_pulse - before_pulse).norm() < 0.01);  // not dragged by the external field
    CHECK(reacquisitions_at_pulse_end == 0);
    CHECK(filter.reacquisitions() == 1);
    CHECK((filter.hardIron() - second).norm() < 0.01);
    CHECK(filter.converged());
}

TEST_CASE("online hard iron: gyro steps composed until the next update propagate as the steps one by one",
          "[estimation][online_hard_iron]") {
    // Between updates the filter composes the steps' rotations and their bias Jacobian from
    // quaternion moments; B applies each step at once instead (the recursion h_k = R_k^T h_k-1,
    // F_k = R_k^T F_k-1 - [h_k x] dt, carried out on P step by step).
    OnlineHardIron composed;
    const Vec3 field_n(0.45, 0.0, 0.9), hard_iron(0.2, -0.1, 0.3);
    const double dt = 0.01;
    Quat q_ns = Quat::Identity();
    auto sample = [&](int k, const Vec3& rate, bool with_mag) {
        ImuSample s;
        s.device_time_us = static_cast<std::int64_t>(k) * 10000;
        q_ns = (q_ns * quatFromRotationVector(rate * dt)).normalized();
        s.gyr = rate + Vec3(0.01, -0.02, 0.015);  // a gyro bias for the filter to be unsure of
        s.mag = q_ns.conjugate() * field_n + hard_iron;
        s.has_gyr = true;
        s.has_mag = with_mag;
        return s;
    };
    // Updates with correlations between field, hard iron and gyro bias to carry along.
    int k = 0;
    for (; k < 300 || !composed.updated(); ++k)
        composed.update(sample(k, Vec3(0.8 * std::sin(0.05 * k), 0.6, 0.4 * std::cos(0.03 * k)), true),
                        false);
    OnlineHardIron stepwise(composed.params());
    stepwise.setState(composed.state());
    // Half a second of fast turning about a wandering axis, no magnetometer: no update is due.
    for (int j = 0; j < 50; ++j, ++k) {
        const ImuSample s = sample(k, Vec3(2.0 * std::sin(0.3 * j), 1.5 * std::cos(0.2 * j), 3.0), false);
        composed.update(s, false);
        stepwise.update(s, false);
        stepwise.setState(stepwise.propagated());
    }
    const OnlineHardIron::State a = composed.propagated(), b = stepwise.state();
    const double p_scale = b.P.cwiseAbs().maxCoeff();
    const double p_error = (a.P - b.P).cwiseAbs().maxCoeff();
    const double field_error = (a.field_s - b.field_s).norm();
    INFO("field " << a.field_s.transpose() << " composed, " << b.field_s.transpose()
                  << " stepwise; P's largest "
                  << "entry " << p_scale << ", largest difference " << p_error);
    CHECK(field_error < 1e-12 * b.field_s.norm());
    CHECK(composed.fieldInSensorFrame().isApprox(b.field_s, 1e-12));
    // The one term left out of the composition (the bias walk into h, of order walk^2 dt^3 |h|^2)
    // is far below this; a wrong bias Jacobian (e.g. S for S^T) is far above it.
    CHECK(p_error < 1e-6 * p_scale);
}
