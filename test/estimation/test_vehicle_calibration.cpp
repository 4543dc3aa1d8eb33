// The in-vehicle calibration on synthetic level drives whose car iron is known.
#include <catch2/catch.hpp>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <vector>

#include "common/angles.hpp"
#include "common/rotation.hpp"
#include "estimation/estimator.hpp"
#include "estimation/vehicle_calibration.hpp"
#include "sim/simulator.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kField = 1.1;  // mag units (an MTi's a.u.)
const double kInclination = degToRad(63.6);
const Mat3 kMounting = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();

/// The car and the sensor: m_s = R_sb (S C_bn m_n + b) + h_s, with noise.
struct SyntheticCar {
    Mat3 soft_iron = Mat3::Identity();  // body frame
    Vec3 hard_iron = Vec3::Zero();      // body frame
    Vec3 sensor_hard_iron = Vec3::Zero();
    double noise = 0.0025;        // mag units per axis (0.2 % of the field)
    double roll_per_rate = 0.03;  // rad of roll per rad/s of turning (a car rolls out of a turn)
    double tilt = 0.0;            // rad of constant roll
    /// A field not fixed to the car, while disturbed(t).
    std::function<bool(double)> disturbed = [](double) { return false; };
    Vec3 disturbance_n = Vec3(0.3, -0.2, 0.1);

    Vec3 fieldNed() const { return kField * Vec3(std::cos(kInclination), 0.0, std::sin(kInclination)); }
};

/// Drives the calibration with yaw(t) at 100 Hz until it ends or for at most duration_s.
void drive(VehicleCalibration& calibration, const SyntheticCar& car, const std::function<double(double)>& yaw,
           double duration_s, std::uint32_t seed = 1) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    const double dt = 0.01;
    const Mat3 r_sb = kMounting.transpose();
    for (int k = 0; k * dt <= duration_s; ++k) {
        const double t = k * dt;
        const double rate = (yaw(t + 0.5 * dt) - yaw(t - 0.5 * dt)) / dt;
        const double roll = car.tilt - car.roll_per_rate * rate;
        const Mat3 c_bn = quatFromEuler(yaw(t), 0.0, roll).toRotationMatrix().transpose();
        ImuSample s;
        s.device_time_us = static_cast<std::int64_t>(k) * 10000;
        s.has_acc = s.has_gyr = s.has_mag = true;
        s.gyr = r_sb * Vec3(0.0, 0.0, rate);
        s.acc = r_sb * (c_bn * Vec3(0.0, 0.0, -9.81));
        Vec3 field_n = car.fieldNed();
        if (car.disturbed(t)) field_n += car.disturbance_n;
        const Vec3 noise(normal(rng), normal(rng), normal(rng));
        s.mag = r_sb * (car.soft_iron * (c_bn * field_n) + car.hard_iron) + car.sensor_hard_iron +
                car.noise * noise;
        calibration.update(s);
        if (calibration.progress().step != VehicleCalibrationStep::kCollecting) return;
    }
}

/// Two circles left, then two right, at 20 deg/s.
double carParkYaw(double t) {
    const double rate = degToRad(20.0);
    const double left_s = 4.0 * kPi / rate;
    return t < left_s ? -rate * t : -rate * left_s + rate * (t - left_s);
}

VehicleReference reference() {
    return {kField, kInclination};
}

Calibration stage1(const Vec3& hard_iron) {
    Calibration c;
    c.valid = true;
    c.hard_iron = hard_iron;
    c.hard_iron_std = Vec3::Constant(0.002);
    c.field_intensity = kField;
    c.field_inclination = kInclination;
    return c;
}

SyntheticCar typicalCar() {
    SyntheticCar car;
    car.soft_iron << 1.06, 0.03, 0.02, 0.03, 0.95, -0.04, 0.05, 0.02, 1.03;
    car.hard_iron = Vec3(0.12, -0.08, 0.05);
    car.sensor_hard_iron = Vec3(0.36, -0.28, 0.52);
    return car;
}

}  // namespace

TEST_CASE("vehicle calibration recovers a known car iron within its stated uncertainty",
          "[vehicle_calibration]") {
    const SyntheticCar car = typicalCar();
    VehicleCalibration calibration;
    calibration.start(stage1(car.sensor_hard_iron), kMounting, reference());
    drive(calibration, car, carParkYaw, 200.0);
    REQUIRE(calibration.progress().step == VehicleCalibrationStep::kDone);
    CHECK(calibration.progress().sectors_covered == 8);
    const VehicleCorrection& v = calibration.result().vehicle;
    REQUIRE(v.valid);
    CHECK(v.vertical_from_reference);

    // Truth: o_xy = b_xy + S_xy,z Z; L = (A A^T)^-1/2 (A: S's level 2x2); o_z = b_z + (S_zz - 1) Z.
    const double vertical = kField * std::sin(kInclination);
    const Eigen::Vector2d offset_xy = car.hard_iron.head<2>() + car.soft_iron.block<2, 1>(0, 2) * vertical;
    const Eigen::Matrix2d a = car.soft_iron.topLeftCorner<2, 2>();
    const Eigen::Matrix2d level =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(a * a.transpose()).operatorInverseSqrt();
    const double offset_z = car.hard_iron.z() + (car.soft_iron(2, 2) - 1.0) * vertical;
    for (int axis = 0; axis < 2; ++axis)
        CHECK(std::abs(v.offset_b[axis] - offset_xy[axis]) <= 3.0 * v.offset_std_b[axis] + 1e-4);
    CHECK(std::abs(v.offset_b.z() - offset_z) <= 3.0 * v.offset_std_b.z() + 1e-3);
    CHECK(std::abs(v.soft_iron_b(0, 0) - level(0, 0)) <= 3.0 * v.soft_iron_std[0] + 1e-4);
    CHECK(std::abs(v.soft_iron_b(0, 1) - level(0, 1)) <= 3.0 * v.soft_iron_std[1] + 1e-4);
    CHECK(std::abs(v.soft_iron_b(1, 1) - level(1, 1)) <= 3.0 * v.soft_iron_std[2] + 1e-4);
    // The uncertainties are of a useful size, and so is the fit.
    CHECK(v.offset_std_b.head<2>().maxCoeff() < 0.01 * kField);
    CHECK(calibration.quality().residual_rel < 0.01);
    CHECK(calibration.quality().predicted_heading_std < degToRad(1.0));
    CHECK(calibration.quality().predicted_heading_std > 0.0);

    // Corrected, every level heading reads the reference field, and turns with the heading (up
    // to the one rotation a level road cannot see).
    const Mat3 r_sb = kMounting.transpose();
    const Calibration& result = calibration.result();
    double first_offset = 0.0;
    for (int j = 0; j < 16; ++j) {
        const double psi = j * kPi / 8.0;
        const Mat3 c_bn = quatFromEuler(psi, 0.0, 0.0).toRotationMatrix().transpose();
        const Vec3 m_s =
            r_sb * (car.soft_iron * (c_bn * car.fieldNed()) + car.hard_iron) + car.sensor_hard_iron;
        const Vec3 corrected_b =
            kMounting * (v.softIronSensor() * (m_s - result.hard_iron - v.offsetSensor()));
        CHECK(corrected_b.norm() == Approx(kField).epsilon(0.01));
        CHECK(corrected_b.z() == Approx(vertical).epsilon(0.01));
        const double measured = std::atan2(-corrected_b.y(), corrected_b.x());  // heading from m_b
        if (j == 0) first_offset = measured - psi;
        CHECK(radToDeg(std::abs(wrapRadPi(measured - psi - first_offset))) < 0.5);
    }
}

TEST_CASE("vehicle calibration without stage 1 takes all of the hard iron", "[vehicle_calibration]") {
    const SyntheticCar car = typicalCar();
    VehicleCalibration calibration;
    calibration.start(Calibration{}, kMounting, reference());
    drive(calibration, car, carParkYaw, 200.0);
    REQUIRE(calibration.progress().step == VehicleCalibrationStep::kDone);
    const Calibration& result = calibration.result();
    CHECK_FALSE(result.valid);
    REQUIRE(result.vehicle.valid);
    // The sensor's own hard iron, seen in the body frame, is now part of the vehicle's offset.
    const double vertical = kField * std::sin(kInclination);
    const Vec3 sensor_b = kMounting * car.sensor_hard_iron;
    const Eigen::Vector2d expected =
        car.hard_iron.head<2>() + sensor_b.head<2>() + car.soft_iron.block<2, 1>(0, 2) * vertical;
    CHECK((result.vehicle.offset_b.head<2>() - expected).norm() < 0.005 * kField);
    CHECK(result.vehicle.offset_b.z() ==
          Approx(car.hard_iron.z() + sensor_b.z() + (car.soft_iron(2, 2) - 1.0) * vertical).margin(0.005));
}

TEST_CASE("vehicle calibration names too little coverage when the drive never turns round",
          "[vehicle_calibration]") {
    VehicleCalibrationParams params;
    params.timeout_s = 120.0;
    VehicleCalibration calibration(params);
    calibration.start(stage1(typicalCar().sensor_hard_iron), kMounting, reference());
    // Back and forth between 0 and 150 deg: sectors 4 to 7 never seen.
    drive(
        calibration, typicalCar(), [](double t) { return degToRad(75.0) * (1.0 - std::cos(0.2 * t)); },
        200.0);
    CHECK(calibration.progress().step == VehicleCalibrationStep::kFailed);
    CHECK(calibration.progress().failure == VehicleCalibrationFailure::kTooLittleCoverage);
    CHECK(calibration.progress().sectors_covered < 8);
    CHECK(calibration.progress().sector_samples[5] == 0);
    CHECK(calibration.progress().remaining_turn_rad > 0.0);
}

TEST_CASE("vehicle calibration names too much tilt on a steep slope", "[vehicle_calibration]") {
    SyntheticCar car = typicalCar();
    car.tilt = degToRad(20.0);
    VehicleCalibrationParams params;
    params.timeout_s = 150.0;
    VehicleCalibration calibration(params);
    calibration.start(stage1(car.sensor_hard_iron), kMounting, reference());
    drive(calibration, car, carParkYaw, 200.0);
    CHECK(calibration.progress().step == VehicleCalibrationStep::kFailed);
    CHECK(calibration.progress().failure == VehicleCalibrationFailure::kTooMuchTilt);
    CHECK(calibration.progress().tilted_fraction > 0.9);
}

TEST_CASE("vehicle calibration names a disturbance in the data", "[vehicle_calibration]") {
    SyntheticCar car = typicalCar();
    // A field not fixed to the car (a lorry parked beside) over a fifth of the time.
    car.disturbed = [](double t) { return std::fmod(t, 30.0) < 6.0; };
    VehicleCalibration calibration;
    calibration.start(stage1(car.sensor_hard_iron), kMounting, reference());
    drive(calibration, car, carParkYaw, 200.0);
    CHECK(calibration.progress().step == VehicleCalibrationStep::kFailed);
    CHECK(calibration.progress().failure == VehicleCalibrationFailure::kDisturbance);
    CHECK(calibration.quality().outlier_fraction > 0.1);
}

TEST_CASE("vehicle calibration names a fit out of bounds and which bound", "[vehicle_calibration]") {
    SyntheticCar car = typicalCar();
    car.soft_iron.topLeftCorner<2, 2>() << 1.4, 0.0, 0.0, 0.7;  // no car squashes the field so
    VehicleCalibration calibration;
    calibration.start(stage1(car.sensor_hard_iron), kMounting, reference());
    drive(calibration, car, carParkYaw, 200.0);
    CHECK(calibration.progress().step == VehicleCalibrationStep::kFailed);
    CHECK(calibration.progress().failure == VehicleCalibrationFailure::kFitOutOfBounds);
    CHECK(std::string(calibration.failureDetail()).find("max_axis_ratio") != std::string::npos);
}

TEST_CASE("vehicle calibration keeps sectors balanced between left and right turns",
          "[vehicle_calibration]") {
    VehicleCalibration calibration;
    calibration.start(stage1(typicalCar().sensor_hard_iron), kMounting, reference());
    // Three circles to the left: each sector fills its left half and waits for right turns.
    drive(
        calibration, typicalCar(), [](double t) { return -degToRad(20.0) * t; }, 54.0);
    CHECK(calibration.progress().step == VehicleCalibrationStep::kCollecting);
    for (const int samples : calibration.progress().sector_samples) CHECK(samples == 45);
    CHECK(calibration.progress().coverage == Approx(0.5));
}

namespace {

/// Stage 2 on a simulated car-park drive with the car's iron, after the sensor's own calibration
/// (its true values: stage 1 is tested elsewhere), with or without the vehicle calibration.
struct CarRun {
    double rmse_deg = 0.0, max_deg = 0.0;
    double gyro_only_fraction = 0.0;  ///< of the undisturbed samples after the circles
    /// Every gyro-only sample names a field gate, norm or dip: the car's iron moves both, and which
    /// trips first on a sample is a matter of rounding (GCC's and clang's builds differ).
    bool reason_field = true;
    bool since_constant = true;  ///< and the same start
};

/// with_vehicle: the in-vehicle procedure's result applied from the start; from_turns: the
/// estimator's own fit of the drive's turns (vehicle_learning.calibrate_from_turns);
/// field_known_at_s > 0: the reference field's intensity is 20 % off until then (the drive's
/// first guess), and right from then on (setReference, as a new position's WMM would).
CarRun runCar(std::uint64_t seed, bool with_vehicle, bool from_turns, double field_known_at_s = 0.0) {
    sim::SimParams params;
    params.scenario = sim::Scenario::car_park;
    params.seed = seed;
    params.car_iron.enabled = true;
    sim::Simulator simulator(params);
    sim::Frame frame;
    std::vector<sim::Frame> frames;
    while (simulator.next(frame)) frames.push_back(frame);
    Calibration sensor;
    sensor.valid = true;
    sensor.hard_iron = frames[0].imu[0].hard_iron;
    sensor.hard_iron_std = Vec3::Constant(0.001);
    sensor.gyr_bias = frames[0].imu[0].gyro_bias;
    sensor.acc_bias = frames[0].imu[0].accel_bias;
    sensor.field_intensity = simulator.earthField_nT().intensity / params.mag_unit_nT;
    sensor.field_inclination = simulator.earthField_nT().inclination_rad;
    EstimatorParams estimator_params;
    estimator_params.reference.declination = simulator.earthField_nT().declination_rad;
    estimator_params.vehicle_learning.calibrate_from_turns = from_turns;
    ReferenceParams known_field = estimator_params.reference;
    known_field.intensity = sensor.field_intensity;
    known_field.inclination = sensor.field_inclination;
    if (field_known_at_s > 0.0) {
        estimator_params.reference.intensity = 0.8 * sensor.field_intensity;
        estimator_params.reference.inclination = sensor.field_inclination;
    }
    Calibration applied = sensor;
    if (with_vehicle) {
        VehicleCalibration calibration;
        calibration.start(sensor, estimator_params.heading.mounting,
                          {sensor.field_intensity, sensor.field_inclination});
        for (const sim::Frame& f : frames) {
            calibration.update(f.imu[0].sample);
            if (calibration.progress().step != VehicleCalibrationStep::kCollecting) break;
        }
        REQUIRE(calibration.progress().step == VehicleCalibrationStep::kDone);
        applied = calibration.result();
    }
    Estimator estimator(estimator_params);
    estimator.setCalibration(applied);
    CHECK(estimator.vehicleCorrectionApplied() == with_vehicle);
    double route_from_s = 0.0;
    for (const auto& phase : simulator.phases())
        if (phase.name == "stop after circles") route_from_s = phase.end_s;
    CarRun run;
    double sum = 0.0;
    long n = 0, gyro_only = 0;
    std::int64_t first_since = -1;
    bool field_known = !(field_known_at_s > 0.0);
    for (const sim::Frame& f : frames) {
        if (!field_known && f.truth.t_s >= field_known_at_s) {
            estimator.setReference(known_field);
            field_known = true;
        }
        const EstimatorOutput& out = estimator.update(f.imu[0].sample);
        if (f.truth.t_s < route_from_s || f.truth.disturbed || !out.valid) continue;
        const double e = radToDeg(wrapRadPi(out.heading_true - f.truth.heading_rad));
        sum += e * e;
        run.max_deg = std::max(run.max_deg, std::abs(e));
        ++n;
        if (!out.gyro_only) continue;
        ++gyro_only;
        run.reason_field = run.reason_field && (out.gyro_only_reason == MagStatus::kRejectedNorm ||
                                                out.gyro_only_reason == MagStatus::kRejectedDip);
        if (first_since < 0) first_since = out.gyro_only_since_us;
        run.since_constant = run.since_constant && out.gyro_only_since_us == first_since;
    }
    run.rmse_deg = std::sqrt(sum / static_cast<double>(n));
    run.gyro_only_fraction = static_cast<double>(gyro_only) / static_cast<double>(n);
    return run;
}

/// Issue 14's goal after the circles, the heading not labelled gyro-only.
void checkMeetsGoal(const char* what, const CarRun& run) {
    INFO(what << ": " << run.rmse_deg << " / " << run.max_deg << " deg, gyro-only "
              << run.gyro_only_fraction);
    CHECK(run.rmse_deg <= 1.0);
    CHECK(run.max_deg <= 3.0);
    CHECK(run.gyro_only_fraction < 0.01);
}

}  // namespace

TEST_CASE(
    "stage 2 with the vehicle calibration on a car-park drive; without it the heading is labelled gyro-only",
    "[vehicle_calibration][sim]") {
    // Seed 1: the car whose iron the sensor calibration alone leaves entirely to the gyro.
    const CarRun sensor_only = runCar(1, false, false);
    INFO("sensor calibration only: " << sensor_only.rmse_deg << " deg RMSE, gyro-only "
                                     << sensor_only.gyro_only_fraction);
    CHECK(sensor_only.gyro_only_fraction > 0.99);
    CHECK(sensor_only.reason_field);
    CHECK(sensor_only.since_constant);
    // The same with the defaults: the estimator fits the circles itself as they are driven.
    checkMeetsGoal("calibrated from the turns", runCar(1, false, true));
    checkMeetsGoal("with the vehicle calibration", runCar(1, true, true));
}

TEST_CASE("a reference field that changes while the turns are fitted starts the fit again on it",
          "[vehicle_calibration][sim]") {
    // Seed 1's fit is done at 104 s; one that kept its first 20 s against the wrong field corrects
    // onto that field, and the norm gate then refuses every reading (5 deg, all gyro-only).
    checkMeetsGoal("the field right from 20 s", runCar(1, false, true, 20.0));
}
