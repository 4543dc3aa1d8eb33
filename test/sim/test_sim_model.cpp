// The simulator's model: motion truth, sensor noise, determinism.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include <Eigen/Eigenvalues>

#include "common/rotation.hpp"
#include "sim/simulator.hpp"

using maghead::degToRad;
using maghead::radToDeg;
using namespace maghead::sim;
using maghead::angleBetween;
using maghead::quatFromRotationVector;

namespace {

SimParams idealParams(Scenario scenario) {
    SimParams params;
    params.scenario = scenario;
    params.imu[0] = ImuErrorParams::ideal();
    params.imu[1] = ImuErrorParams::ideal();
    return params;
}

/// Overlapping Allan deviation of a rate sequence at averaging time m samples.
double allanDeviation(const std::vector<double>& rate, double dt, std::size_t m) {
    // Integrate to angle, then the overlapping estimator on the angle sequence.
    std::vector<double> angle(rate.size() + 1, 0.0);
    for (std::size_t i = 0; i < rate.size(); ++i) angle[i + 1] = angle[i] + rate[i] * dt;
    const double tau = static_cast<double>(m) * dt;
    double sum = 0.0;
    std::size_t count = 0;
    for (std::size_t k = 0; k + 2 * m < angle.size(); ++k) {
        const double d = angle[k + 2 * m] - 2.0 * angle[k + m] + angle[k];
        sum += d * d;
        ++count;
    }
    return std::sqrt(sum / (2.0 * tau * tau * static_cast<double>(count)));
}

}  // namespace

TEST_CASE("parseScenario knows the five scenarios and rejects others", "[sim]") {
    CHECK(parseScenario("car-park") == Scenario::car_park);
    CHECK(parseScenario("calibration") == Scenario::calibration);
    CHECK(parseScenario("vehicle") == Scenario::vehicle);
    CHECK(parseScenario("parked") == Scenario::parked);
    CHECK(parseScenario("two-imu") == Scenario::two_imu);
    CHECK_THROWS_AS(parseScenario("boat"), std::invalid_argument);
}

TEST_CASE("bad parameters are rejected with a reason", "[sim]") {
    SimParams params;
    params.rate_hz = 300;  // does not divide the 10 kHz clock
    CHECK_THROWS_WITH(Simulator(params), Catch::Contains("rate_hz"));
    params = SimParams{};
    params.mag_rate_hz = 200;
    CHECK_THROWS_WITH(Simulator(params), Catch::Contains("mag_rate_hz"));
    params = SimParams{};
    params.imu[0].R_bs = Eigen::Matrix3d::Identity() * 2.0;
    CHECK_THROWS_WITH(Simulator(params), Catch::Contains("R_bs"));
    params = SimParams{};
    params.scenario = Scenario::calibration;
    params.calibration.up_axes.clear();
    CHECK_THROWS_WITH(Simulator(params), Catch::Contains("pose"));
}

TEST_CASE("integrating the ideal gyro reproduces the true attitude", "[sim]") {
    for (Scenario scenario : {Scenario::calibration, Scenario::vehicle, Scenario::parked}) {
        SimParams params = idealParams(scenario);
        params.rate_hz = 200;
        params.calibration.withTremor();
        params.vehicle.with_calibration = scenario == Scenario::vehicle;
        Simulator sim(params);
        Frame frame;
        REQUIRE(sim.next(frame));
        Eigen::Quaterniond integrated = frame.imu[0].q_ns;
        const double dt = sim.samplePeriod();
        double worst = 0.0;
        double total_rotation = 0.0;
        while (sim.next(frame)) {
            integrated = (integrated * quatFromRotationVector(frame.imu[0].sample.gyr * dt)).normalized();
            worst = std::max(worst, angleBetween(integrated, frame.imu[0].q_ns));
            total_rotation += frame.imu[0].sample.gyr.norm() * dt;
        }
        INFO("scenario " << scenarioName(scenario) << ": worst attitude error " << worst << " rad over "
                         << total_rotation << " rad of rotation");
        CHECK(total_rotation > 1.5);  // the motion really turns (parked: one 90 deg turn)
        CHECK(worst < 1e-9);
    }
}

TEST_CASE("the ideal accelerometer and magnetometer read the model at rest", "[sim]") {
    SimParams params = idealParams(Scenario::calibration);
    params.imu[0].hard_iron_nT = Eigen::Vector3d(1000.0, -2000.0, 3000.0);
    Simulator sim(params);
    const Eigen::Vector3d hard_iron = params.imu[0].hard_iron_nT / params.mag_unit_nT;
    Frame frame;
    int static_mag_samples = 0;
    while (sim.next(frame)) {
        if (!frame.truth.is_static) continue;
        const ImuOutput& imu = frame.imu[0];
        const Eigen::Matrix3d c_sn = imu.q_ns.toRotationMatrix().transpose();
        const Eigen::Vector3d expected_acc = -(c_sn * Eigen::Vector3d(0.0, 0.0, kStandardGravity));
        REQUIRE((imu.sample.acc - expected_acc).norm() < 1e-9);
        if (imu.sample.has_mag) {
            const Eigen::Vector3d expected_mag = c_sn * sim.earthFieldNed() + hard_iron;
            REQUIRE((imu.sample.mag - expected_mag).norm() < 1e-12);
            ++static_mag_samples;
        }
    }
    // A phase owns its start instant; the last one its end too.
    CHECK(static_mag_samples == 3 * 120 * 100 + 1);
}

TEST_CASE("calibration holds point each sensor axis up in turn", "[sim]") {
    SimParams params = idealParams(Scenario::calibration);
    Simulator sim(params);
    REQUIRE(sim.phases().size() == 5);
    CHECK(sim.phases()[0].name == "hold x up");
    CHECK(sim.phases()[2].name == "hold y up");
    CHECK(sim.phases()[4].name == "hold z up");
    CHECK(sim.duration_s() == Approx(3 * 120.0 + 2 * 8.0));
    Frame frame;
    const Eigen::Vector3d axes[3] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                     Eigen::Vector3d::UnitZ()};
    while (sim.next(frame)) {
        const Phase& phase = sim.phases()[static_cast<std::size_t>(frame.truth.phase)];
        if (phase.kind != PhaseKind::hold) continue;
        // At rest the accelerometer points up: along the held axis.
        const Eigen::Vector3d up = frame.imu[0].sample.acc.normalized();
        const Eigen::Vector3d& axis = axes[frame.truth.phase / 2];
        REQUIRE(up.dot(axis) == Approx(1.0).margin(1e-12));
    }
}

TEST_CASE("in follow mode the device lies z up until told a pose, turns there and holds it", "[sim]") {
    SimParams params = idealParams(Scenario::calibration);
    params.calibration.follow = true;
    params.calibration.up_axes = {Eigen::Vector3d::UnitZ()};
    params.calibration.hold_s = 30.0;
    Simulator sim(params);
    REQUIRE(sim.phases().size() == 1);
    CHECK(sim.phases()[0].name == "hold z up");
    Frame frame;
    auto upNow = [&] { return frame.imu[0].sample.acc.normalized(); };
    for (int i = 0; i < 500; ++i) REQUIRE(sim.next(frame));  // 5 s lying flat
    CHECK(upNow().dot(Eigen::Vector3d::UnitZ()) == Approx(1.0).margin(1e-12));

    // Told "x down" at 5 s: the hold ends, a move of move_s follows, then the new hold.
    const double hold_start = sim.takePose(-Eigen::Vector3d::UnitX());
    CHECK(hold_start == Approx(5.0 + params.calibration.move_s).margin(0.011));
    REQUIRE(sim.phases().size() == 3);
    CHECK(sim.phases()[1].kind == PhaseKind::hand_move);
    CHECK(sim.phases()[2].name == "hold x down");
    // Asked again during the turn: the next turn starts where this one ends.
    REQUIRE(sim.next(frame));
    CHECK_FALSE(frame.truth.is_static);
    const double second_start = sim.takePose(Eigen::Vector3d::UnitY());
    CHECK(second_start == Approx(hold_start + params.calibration.move_s).margin(1e-9));
    REQUIRE(sim.phases().size() == 4);
    CHECK(sim.phases()[3].name == "hold y up");
    while (frame.truth.t_s < second_start + 1.0) REQUIRE(sim.next(frame));
    CHECK(frame.truth.is_static);
    CHECK(upNow().dot(Eigen::Vector3d::UnitY()) == Approx(1.0).margin(1e-12));
    // Each hold lasts hold_s at most; endFollow ends the scenario with the next sample.
    CHECK(sim.duration_s() == Approx(second_start + 30.0));
    sim.endFollow();
    REQUIRE(sim.next(frame));
    CHECK_FALSE(sim.next(frame));
}

TEST_CASE("the vehicle drive has eight segments, stops, car-like speeds and two disturbed segments",
          "[sim]") {
    SimParams params;  // defaults: the vehicle drive
    Simulator sim(params);
    int segments_seen = 0;
    int disturbed_segments = 0;
    int stops = 0;
    for (const Phase& phase : sim.phases()) {
        if (phase.name.find("cruise") != std::string::npos) ++segments_seen;
        if (phase.disturbed) ++disturbed_segments;
        if (phase.kind == PhaseKind::stop) ++stops;
    }
    CHECK(segments_seen == 8);
    CHECK(disturbed_segments == 2);
    CHECK(stops == 4);  // initial, two on the way, final

    Frame frame;
    double max_speed = 0.0, max_horizontal_accel = 0.0, max_tilt = 0.0, max_disturbance = 0.0;
    double previous_speed = 0.0;
    bool static_while_moving = false;
    std::int64_t disturbed_samples = 0;
    while (sim.next(frame)) {
        const Truth& t = frame.truth;
        const double speed = t.vel_ned_mps.norm();
        max_speed = std::max(max_speed, speed);
        if (t.index > 0)
            max_horizontal_accel = std::max(max_horizontal_accel, std::abs(speed - previous_speed) * 100.0);
        previous_speed = speed;
        max_tilt = std::max({max_tilt, std::abs(t.roll_rad), std::abs(t.pitch_rad)});
        if (t.is_static && speed > 0.0) static_while_moving = true;
        if (t.disturbed) ++disturbed_samples;
        max_disturbance = std::max(max_disturbance, t.disturbance_n.norm() / t.earth_field_n.norm());
    }
    INFO("max speed " << max_speed << " m/s, max along-track accel " << max_horizontal_accel
                      << " m/s^2, max tilt " << radToDeg(max_tilt) << " deg");
    CHECK(max_speed > 10.0);
    CHECK(max_speed < 17.0);
    CHECK(max_horizontal_accel < 2.1);
    CHECK(radToDeg(max_tilt) > 0.3);  // the suspension moves
    CHECK(radToDeg(max_tilt) < 3.0);  // but the road is flat
    CHECK_FALSE(static_while_moving);
    CHECK(disturbed_samples > 100 * 10);
    CHECK(max_disturbance == Approx(0.25).margin(0.01));
}

TEST_CASE("parked: static at the two headings", "[sim]") {
    SimParams params = idealParams(Scenario::parked);
    Simulator sim(params);
    Frame frame;
    std::int64_t first = 0, second = 0;
    while (sim.next(frame)) {
        if (!frame.truth.is_static) continue;
        const double heading = radToDeg(frame.truth.heading_rad);
        if (std::abs(maghead::wrapDeg180(heading - 35.0)) < 1e-9) ++first;
        if (std::abs(maghead::wrapDeg180(heading - 125.0)) < 1e-9) ++second;
    }
    CHECK(first == 120 * 100);   // a phase owns its start instant; the last one its end too
    CHECK(second >= 120 * 100);  // the last phase starts between two samples
}

TEST_CASE("the static gyro's Allan deviation at 1 s matches the noise density", "[sim]") {
    SimParams params;
    params.scenario = Scenario::calibration;
    params.rate_hz = 100;
    params.calibration.up_axes = {Eigen::Vector3d::UnitZ()};
    params.calibration.hold_s = 600.0;
    Simulator sim(params);
    std::vector<double> rate[3];
    Frame frame;
    while (sim.next(frame))
        for (int axis = 0; axis < 3; ++axis) rate[axis].push_back(frame.imu[0].sample.gyr[axis]);
    const double expected = params.imu[0].gyro_noise_density;  // ADEV(1 s) = N for white noise
    for (int axis = 0; axis < 3; ++axis) {
        const double adev = allanDeviation(rate[axis], 0.01, 100);
        INFO("axis " << axis << ": ADEV(1 s) = " << radToDeg(adev) << " deg/s, expected "
                     << radToDeg(expected) << " deg/s");
        CHECK(std::abs(adev / expected - 1.0) < 0.10);
    }
}

TEST_CASE("the same seed gives the same samples, another seed other ones", "[sim]") {
    auto run = [](std::uint64_t seed) {
        SimParams params;
        params.scenario = Scenario::two_imu;
        params.seed = seed;
        Simulator sim(params);
        std::vector<double> values;
        Frame frame;
        for (int i = 0; i < 2000 && sim.next(frame); ++i)
            for (int imu = 0; imu < 2; ++imu) {
                const auto& s = frame.imu[imu].sample;
                values.insert(values.end(),
                              {s.gyr.x(), s.acc.y(), s.mag.z(), frame.imu[imu].device_q_ns.w()});
            }
        return values;
    };
    const auto a = run(7), b = run(7), c = run(8);
    CHECK(a == b);
    CHECK(a != c);
}

TEST_CASE("two IMUs share the motion but have their own errors", "[sim]") {
    SimParams params;
    params.scenario = Scenario::two_imu;
    Simulator sim(params);
    REQUIRE(sim.imuCount() == 2);
    Frame frame;
    REQUIRE(sim.next(frame));
    REQUIRE(frame.imu_count == 2);
    CHECK(angleBetween(frame.imu[0].q_ns, frame.imu[1].q_ns) < 1e-12);
    CHECK((frame.imu[0].gyro_bias - frame.imu[1].gyro_bias).norm() > 1e-4);
    CHECK((frame.imu[0].hard_iron - frame.imu[1].hard_iron).norm() > 0.1);
    CHECK(frame.imu[0].sample.gyr != frame.imu[1].sample.gyr);
}

TEST_CASE("counters advance as the device's and wrap", "[sim]") {
    SimParams params;
    params.rate_hz = 400;
    params.mag_rate_hz = 100;
    params.first_packet_counter = 65530;
    params.first_sample_time_fine = kSampleTimeFineWrap - 50;
    Simulator sim(params);
    Frame frame;
    std::vector<std::uint16_t> counters;
    std::vector<std::uint32_t> times;
    std::vector<bool> mags;
    for (int i = 0; i < 10 && sim.next(frame); ++i) {
        counters.push_back(frame.imu[0].packet_counter);
        times.push_back(frame.imu[0].sample_time_fine);
        mags.push_back(frame.imu[0].sample.has_mag);
    }
    CHECK(counters == std::vector<std::uint16_t>{65530, 65531, 65532, 65533, 65534, 65535, 0, 1, 2, 3});
    CHECK(times[0] == kSampleTimeFineWrap - 50);
    CHECK(times[1] == kSampleTimeFineWrap - 25);
    CHECK(times[2] == 0);
    CHECK(times[3] == 25);
    CHECK(mags == std::vector<bool>{true, false, false, false, true, false, false, false, true, false});
}

TEST_CASE("the Earth's field comes from WMM2025 at the place and date, or from the config", "[sim]") {
    SimParams params;
    Simulator harbin(params);
    // WMM2025 at 45.75 N 126.63 E, 150 m, 2026.0 (core/geomag, checked against the official values).
    CHECK(harbin.earthField_nT().intensity == Approx(55559.0).margin(5.0));
    CHECK(radToDeg(harbin.earthField_nT().inclination_rad) == Approx(63.59).margin(0.01));
    CHECK(radToDeg(harbin.earthField_nT().declination_rad) == Approx(-11.34).margin(0.01));
    CHECK(harbin.earthFieldNed().norm() == Approx(55559.0 / params.mag_unit_nT).margin(1e-4));

    params.latitude_deg = 52.5;  // Berlin: another place, another field
    params.longitude_deg = 13.4;
    CHECK(Simulator(params).earthField_nT().declination_rad > 0.0);

    params.decimal_year = 2031.0;  // outside the model's validity
    CHECK_THROWS_WITH(Simulator(params), Catch::Contains("WMM"));

    maghead::GeomagneticReference configured;
    configured.intensity = 50000.0;
    configured.inclination_rad = degToRad(60.0);
    params.earth_field_nT = configured;
    Simulator fixed(params);
    CHECK(fixed.earthFieldNed().x() == Approx(0.5));
    CHECK(fixed.earthFieldNed().z() == Approx(std::sin(degToRad(60.0))));
}

TEST_CASE("arbitrary static poses: drawn from the seed, spanning 3-D", "[sim]") {
    SimParams params = idealParams(Scenario::calibration);
    params.calibration.random_pose_count = 5;
    params.calibration.hold_s = 10.0;
    Simulator sim(params);
    REQUIRE(sim.phases().size() == 9);  // five holds, four moves
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    Frame frame;
    while (sim.next(frame)) {
        if (!frame.truth.is_static) continue;
        const Eigen::Vector3d up = frame.imu[0].sample.acc.normalized();  // the sensor axis that points up
        scatter += up * up.transpose();
    }
    // The gravity directions of the holds span 3-D: the hard iron is observable.
    const Eigen::Vector3d eigenvalues = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvalues();
    INFO("scatter eigenvalues " << eigenvalues.transpose());
    CHECK(eigenvalues.minCoeff() > 0.05 * eigenvalues.sum());
}

TEST_CASE("with_calibration: the holds, the mount, then the drive from a stop", "[sim]") {
    SimParams params = idealParams(Scenario::vehicle);
    params.vehicle.with_calibration = true;
    Simulator sim(params);
    const auto& phases = sim.phases();
    REQUIRE(phases.size() > 8);
    CHECK(phases[0].name == "hold x up");
    CHECK(phases[4].name == "hold z up");
    CHECK(phases[5].name == "mount in vehicle");
    CHECK(phases[6].name == "initial stop");
    CHECK(phases[7].name == "segment 1 speed up");
    CHECK(phases[6].start_s == Approx(3 * 120.0 + 2 * 8.0 + 20.0));
}

TEST_CASE("slopes: the road's grade shows in pitch and in the vertical speed", "[sim]") {
    SimParams params = idealParams(Scenario::vehicle);
    DriveSegment uphill;
    uphill.length_m = 300.0;
    uphill.slope_rad = degToRad(3.0);
    params.vehicle.segments = {uphill};
    Simulator sim(params);
    Frame frame;
    bool checked = false;
    while (sim.next(frame)) {
        const Phase& phase = sim.phases()[static_cast<std::size_t>(frame.truth.phase)];
        if (phase.name != "segment 1 cruise") continue;
        // Cruising uphill: pitch = grade (plus road vibration), climbing at v sin(grade).
        REQUIRE(radToDeg(frame.truth.pitch_rad) == Approx(3.0).margin(0.2));
        const double speed = frame.truth.vel_ned_mps.norm();
        REQUIRE(-frame.truth.vel_ned_mps.z() == Approx(speed * std::sin(degToRad(3.0))).margin(1e-9));
        checked = true;
    }
    CHECK(checked);
}

TEST_CASE("car-park: two circles left and two right at circle speed then the drive", "[sim][car]") {
    SimParams params = idealParams(Scenario::car_park);
    Simulator sim(params);
    std::vector<std::string> circles;
    for (const Phase& phase : sim.phases())
        if (phase.name.rfind("circles l", 0) == 0 || phase.name.rfind("circles r", 0) == 0)
            circles.push_back(phase.name);
    CHECK(circles == std::vector<std::string>{"circles left", "circles right"});
    Frame frame;
    double left_turned = 0.0, right_turned = 0.0, previous_heading = 0.0, previous_rate = 0.0;
    double largest_rate = 0.0, largest_rate_step = 0.0;
    bool reached_route = false;
    while (sim.next(frame)) {
        const Phase& phase = sim.phases()[static_cast<std::size_t>(frame.truth.phase)];
        const double step = maghead::wrapRadPi(frame.truth.heading_rad - previous_heading);
        previous_heading = frame.truth.heading_rad;
        const double rate = step / sim.samplePeriod();
        if (phase.name.rfind("circles", 0) == 0) {
            largest_rate_step = std::max(largest_rate_step, std::abs(rate - previous_rate));
            largest_rate = std::max(largest_rate, std::abs(rate));
        }
        previous_rate = rate;
        if (phase.name == "circles left") left_turned += step;
        if (phase.name == "circles right") {
            right_turned += step;
            REQUIRE(frame.truth.vel_ned_mps.norm() == Approx(params.vehicle.circle_speed_mps).margin(1e-9));
        }
        if (phase.segment == 0) reached_route = true;
    }
    // Left is a falling heading (+ = to the right), 720 deg each way.
    CHECK(radToDeg(left_turned) == Approx(-720.0).margin(0.5));
    CHECK(radToDeg(right_turned) == Approx(720.0).margin(0.5));
    CHECK(reached_route);
    // A steady turn at v / r (no peak at twice the mean), entered and left without a jump (road
    // vibration adds up to about 0.05 rad/s).
    const double steady = params.vehicle.circle_speed_mps / params.vehicle.circle_radius_m;
    CHECK(largest_rate == Approx(steady).margin(0.06));
    CHECK(largest_rate_step < 0.05);
}

TEST_CASE("car iron: drawn within its bounds and acting only in the vehicle", "[sim][car]") {
    for (const std::uint64_t seed : {1, 2, 3, 4, 5}) {
        SimParams params = idealParams(Scenario::vehicle);
        params.seed = seed;
        params.vehicle.with_calibration = true;
        params.car_iron.enabled = true;
        Simulator sim(params);
        const CarIron& iron = sim.carIron();
        const double field = sim.earthFieldNed().norm();
        REQUIRE(iron.enabled);
        CHECK(iron.hard_iron.norm() / field >= 0.05);
        CHECK(iron.hard_iron.norm() / field <= 0.2);
        CHECK((iron.soft_iron - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 0.1 + 1e-12);
        CHECK(iron.soft_iron.isApprox(iron.soft_iron.transpose()));
        Frame frame;
        int checked_off = 0, checked_in = 0;
        while (sim.next(frame)) {
            const Eigen::Matrix3d c_bn = frame.truth.q_nb.toRotationMatrix().transpose();
            const Eigen::Matrix3d r_sb = params.imu[0].R_bs.transpose();
            const Eigen::Vector3d earth_s = r_sb * c_bn * sim.earthFieldNed();
            const Eigen::Vector3d mag = frame.imu[0].sample.mag;
            if (!frame.truth.in_vehicle) {
                REQUIRE((mag - earth_s).norm() < 1e-9);  // the calibration holds: off the car
                ++checked_off;
            } else if (frame.truth.is_static) {
                // Parked: no drive current, the car's hard and soft iron only.
                const Eigen::Vector3d car_s =
                    r_sb * (iron.soft_iron * c_bn * sim.earthFieldNed() + iron.hard_iron);
                REQUIRE((mag - car_s).norm() < 1e-9);
                ++checked_in;
            }
        }
        CHECK(checked_off > 0);
        CHECK(checked_in > 0);
    }
}

TEST_CASE("car iron: a field that follows the drive current", "[sim][car]") {
    SimParams params = idealParams(Scenario::vehicle);
    params.car_iron.enabled = true;
    params.car_iron.hard_iron_rel = Eigen::Vector3d::Zero();
    params.car_iron.soft_iron = Eigen::Matrix3d::Identity();
    params.car_iron.drive_field_rel = Eigen::Vector3d(0.0, 0.01, 0.0);
    params.vehicle.disturbance_strength = 0.0;
    Simulator sim(params);
    Frame frame;
    double largest_current = 0.0;
    while (sim.next(frame)) {
        const Eigen::Matrix3d c_bn = frame.truth.q_nb.toRotationMatrix().transpose();
        const Eigen::Vector3d earth_b = c_bn * sim.earthFieldNed();
        const Eigen::Vector3d extra_b = params.imu[0].R_bs * frame.imu[0].sample.mag - earth_b;
        // Only along the drive field's direction, in proportion to the current.
        REQUIRE(std::abs(extra_b.x()) < 1e-9);
        REQUIRE(std::abs(extra_b.z()) < 1e-9);
        largest_current = std::max(largest_current, extra_b.y() / (0.01 * sim.earthFieldNed().norm()));
    }
    CHECK(largest_current > 0.5);  // speeding up at the peak acceleration: about 1 plus the cruise load
    CHECK(largest_current < 1.6);
}
