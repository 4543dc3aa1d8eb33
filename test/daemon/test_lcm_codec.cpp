// The daemon's estimator pipeline without LCM (its reports), and the one codec that turns
// reports and samples into LCM messages and back.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <set>

#include "estimator_pipeline.hpp"
#include "lcm_codec.hpp"
#include "sim/simulator.hpp"

namespace {

using maghead::daemon::CalibrationReport;
using maghead::daemon::EstimatorPipeline;
using maghead::daemon::HeadingReport;
using maghead::daemon::QueuedSample;
using maghead::estimation::CalibrationStep;

QueuedSample someSample() {
    QueuedSample sample;
    sample.imu.device_time_us = 123'456'789;
    sample.imu.time_gap_us = 40'000;
    sample.imu.has_acc = sample.imu.has_gyr = sample.imu.has_mag = true;
    sample.imu.acc = {0.1, -0.2, 9.8};
    sample.imu.gyr = {0.01, 0.02, -0.03};
    sample.imu.mag = {0.3, -0.4, 0.9};
    sample.host_utime = 1'765'000'000'123'456;
    sample.arrival_utime = 1'765'000'000'131'002;
    sample.packet_counter = 4321;
    sample.lost_samples = 2;
    sample.has_device_time = true;
    sample.has_status = true;
    sample.status_word = 0x80000003u;
    sample.has_orientation = true;
    sample.device_q = {0.5, 0.5, -0.5, 0.5};
    sample.device_frame = 1;
    sample.has_position = true;
    sample.latitude_deg = 45.75;
    sample.longitude_deg = 126.63;
    sample.imu.has_gnss_velocity = true;
    sample.imu.gnss_velocity_ne = {12.5, -3.25};
    return sample;
}

}  // namespace

TEST_CASE("an IMU sample goes to imu_sample_t and back unchanged", "[daemon][codec]") {
    const QueuedSample sent = someSample();
    maghead::imu_sample_t msg{};
    maghead::daemon::toMessage(sent, 0x037003F8, msg);
    CHECK(msg.device_id == 0x037003F8);
    CHECK(maghead::daemon::plausible(msg));
    const QueuedSample got = maghead::daemon::fromMessage(msg, 77);
    CHECK(got.arrival_steady_ns == 77);
    CHECK(got.host_utime == sent.host_utime);
    CHECK(msg.arrival_utime == sent.arrival_utime);
    CHECK(got.arrival_utime == sent.arrival_utime);
    CHECK(got.imu.device_time_us == sent.imu.device_time_us);
    CHECK(got.imu.time_gap_us == sent.imu.time_gap_us);
    CHECK(got.imu.acc == sent.imu.acc);
    CHECK(got.imu.gyr == sent.imu.gyr);
    CHECK(got.imu.mag == sent.imu.mag);
    CHECK((got.imu.has_acc && got.imu.has_gyr && got.imu.has_mag && got.has_device_time));
    CHECK(got.packet_counter == sent.packet_counter);
    CHECK(got.lost_samples == sent.lost_samples);
    CHECK(got.status_word == sent.status_word);
    CHECK(got.device_q == sent.device_q);
    CHECK(got.device_frame == sent.device_frame);
    CHECK(got.has_position);
    CHECK(got.latitude_deg == sent.latitude_deg);
    CHECK(got.longitude_deg == sent.longitude_deg);
    CHECK(got.imu.has_gnss_velocity);
    CHECK(got.imu.gnss_velocity_ne == sent.imu.gnss_velocity_ne);
}

TEST_CASE("an imu_sample_t with values no IMU gives is not plausible", "[daemon][codec]") {
    maghead::imu_sample_t good{};
    maghead::daemon::toMessage(someSample(), 1, good);
    REQUIRE(maghead::daemon::plausible(good));
    auto broken = [&](auto change) {
        maghead::imu_sample_t msg = good;
        change(msg);
        return !maghead::daemon::plausible(msg);
    };
    CHECK(broken([](auto& m) { m.acc[0] = std::numeric_limits<double>::quiet_NaN(); }));
    CHECK(broken([](auto& m) { m.gyr[2] = 1e6; }));
    CHECK(broken([](auto& m) { m.mag[1] = -std::numeric_limits<double>::infinity(); }));
    CHECK(broken([](auto& m) { m.device_q[0] = 3.0; }));
    CHECK(broken([](auto& m) { m.latitude_deg = 91.0; }));
    CHECK(broken([](auto& m) { m.lost_samples = -1; }));
    CHECK(broken([](auto& m) { m.time_gap_us = -5; }));
    CHECK(broken([](auto& m) { m.device_time_us = -1; }));
    CHECK(broken([](auto& m) { m.gnss_velocity_ne[1] = std::numeric_limits<double>::quiet_NaN(); }));
    CHECK(broken([](auto& m) { m.gnss_velocity_ne[0] = 1e4; }));
    // Values a field does not carry are not looked at.
    maghead::imu_sample_t without_mag = good;
    without_mag.has_mag = false;
    without_mag.mag[0] = std::numeric_limits<double>::quiet_NaN();
    CHECK(maghead::daemon::plausible(without_mag));
}

TEST_CASE("the pipeline reports a calibration run and then a calibrated heading, and the codec maps them",
          "[daemon][codec][pipeline]") {
    maghead::sim::SimParams sim_params;
    sim_params.scenario = maghead::sim::Scenario::calibration;
    sim_params.calibration.hold_s = 40.0;
    maghead::sim::Simulator sim(sim_params);
    maghead::settings::Config config;
    config.geomagnetic.latitude_deg = sim_params.latitude_deg;
    config.geomagnetic.longitude_deg = sim_params.longitude_deg;
    EstimatorPipeline pipeline(config);
    pipeline.setDeviceId(0x037003F8);
    pipeline.startCalibration();

    HeadingReport heading;
    CalibrationReport calibration;
    std::set<CalibrationStep> steps;
    int reports = 0, headings_after = 0, calibrated_after = 0;
    bool done = false;
    maghead::sim::Frame frame;
    while (sim.next(frame)) {
        QueuedSample sample;
        sample.imu = frame.imu[0].sample;
        sample.host_utime = 1'765'000'000'000'000 + sample.imu.device_time_us;
        const EstimatorPipeline::Step step = pipeline.process(sample, heading, calibration);
        if (step.calibration) {
            ++reports;
            steps.insert(calibration.step);
            maghead::calibration_t msg{};
            maghead::daemon::toMessage(calibration, msg);
            REQUIRE(msg.axis_up == calibration.requested_pose + 1);
            REQUIRE(msg.state == maghead::daemon::toLcm(calibration.step));
            REQUIRE(msg.message == calibration.message);
            REQUIRE(msg.device_id == 0x037003F8);
            done = done || calibration.step == CalibrationStep::kDone;
        }
        if (done && step.heading) {
            ++headings_after;
            calibrated_after += heading.calibrated;
            maghead::heading_t msg{};
            maghead::daemon::toMessage(heading, msg);
            REQUIRE(msg.heading_true_deg == heading.heading_true_deg);
            REQUIRE(msg.calibrated == heading.calibrated);
            REQUIRE(std::abs(msg.q_nb[0] * msg.q_nb[0] + msg.q_nb[1] * msg.q_nb[1] +
                             msg.q_nb[2] * msg.q_nb[2] + msg.q_nb[3] * msg.q_nb[3] - 1.0) < 1e-9);
        }
    }
    REQUIRE(done);
    // The person was told to hold, then kept still, then told to turn; the report rate is bounded
    // (10 Hz and on each change), not one per sample.
    CHECK(steps.count(CalibrationStep::kHoldStill) + steps.count(CalibrationStep::kTurn) >= 1);
    CHECK(steps.count(CalibrationStep::kHolding) == 1);
    CHECK(reports < static_cast<int>(sim.sampleCount()) / 5);
    CHECK(calibration.poses_done == 3);
    const Eigen::Vector3d expected = sim_params.imu[0].hard_iron_nT / sim_params.mag_unit_nT;
    CHECK((calibration.hard_iron - expected).norm() < 0.01);
    REQUIRE(pipeline.calibrationResult().has_value());
    CHECK(headings_after > 0);
    CHECK(calibrated_after == headings_after);
}

TEST_CASE("a magnetometer the car's iron puts out of the gate: heading_t says gyro-only since when and why",
          "[daemon][codec][pipeline]") {
    maghead::sim::SimParams sim_params;
    sim_params.scenario = maghead::sim::Scenario::car_park;
    sim_params.car_iron.enabled = true;  // seed 1: no reading of the drive passes the norm gate
    maghead::sim::Simulator sim(sim_params);
    maghead::settings::Config config;
    config.geomagnetic.latitude_deg = sim_params.latitude_deg;
    config.geomagnetic.longitude_deg = sim_params.longitude_deg;
    config.vehicle_learning.calibrate_from_turns = false;  // the circles would fit the car's iron
    EstimatorPipeline pipeline(config);
    maghead::sim::Frame frame;
    REQUIRE(sim.next(frame));
    // The sensor's own calibration, as the bench gave it (its true values): not the car's iron.
    maghead::settings::CalibrationRecord record;
    record.hard_iron = frame.imu[0].hard_iron;
    record.gyro_bias = frame.imu[0].gyro_bias;
    record.accel_bias = frame.imu[0].accel_bias;
    record.field_intensity = sim.earthField_nT().intensity / sim_params.mag_unit_nT;
    record.field_inclination_deg = maghead::radToDeg(sim.earthField_nT().inclination_rad);
    pipeline.applyCalibration(record);

    HeadingReport heading;
    CalibrationReport calibration;
    long headings = 0, gyro_only = 0;
    std::int64_t first_heading_us = -1;
    do {
        QueuedSample sample;
        sample.imu = frame.imu[0].sample;
        if (!pipeline.process(sample, heading, calibration).heading) continue;
        if (first_heading_us < 0) first_heading_us = heading.device_time_us;
        ++headings;
        maghead::heading_t msg{};
        maghead::daemon::toMessage(heading, msg);
        REQUIRE(msg.gyro_only == heading.gyro_only);
        const bool settled = heading.device_time_us - first_heading_us > 4'000'000;
        if (!heading.gyro_only) {
            REQUIRE_FALSE(settled);  // only while the first seconds are not yet without a reading
            continue;
        }
        ++gyro_only;
        // The field's norm or dip is off the reference: the gates, not a missing reading.
        REQUIRE((msg.gyro_only_reason == maghead::heading_t::MAG_REJECTED_NORM ||
                 msg.gyro_only_reason == maghead::heading_t::MAG_REJECTED_DIP));
        REQUIRE(msg.gyro_only_since_us == first_heading_us);
    } while (sim.next(frame));
    CHECK(headings > 50000);
    CHECK(gyro_only > headings - 500);
}
