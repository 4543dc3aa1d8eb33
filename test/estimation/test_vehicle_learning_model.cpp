// VehicleLearning alone, fed the level field of a known car's iron: what its observations can
// and cannot tell, whatever the drive.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>

#include "common/angles.hpp"
#include "estimation/vehicle_learning.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

constexpr double kField = 50.0;       // mag units
constexpr double kInclination = 1.1;  // rad (63 deg)
constexpr double kRateHz = 100.0, kGnssHz = 4.0;

/// A car's iron in the level plane: m_xy = A H e(psi) + o_xy, m_z = Z + o_z (the learning's model).
struct CarIron {
    Eigen::Matrix2d a = (Eigen::Matrix2d() << 1.06, -0.03, -0.03, 0.97).finished();
    Eigen::Vector3d offset = Eigen::Vector3d(0.12, -0.09, 0.04) * kField;
    double misalignment = degToRad(2.0);  // the GNSS course minus the IMU's heading

    Vec3 reading(double psi) const {
        const double h = kField * std::cos(kInclination);
        const Eigen::Vector2d level = a * (h * Eigen::Vector2d(std::cos(psi), -std::sin(psi)));
        return {level.x() + offset.x(), level.y() + offset.y(), kField * std::sin(kInclination) + offset.z()};
    }
};

/// Drives SECONDS straight with the IMU's heading psi, pulling away from a stop at 2 m/s^2 to
/// 10 m/s (which tells the learning that the car travels forward), a GNSS velocity at 4 Hz; then
/// 5 s without a fix (the turn to the next road). For the first STRAY_S, a field not fixed to the
/// car adds STRAY (mag units, level) and fades linearly.
void driveStraight(VehicleLearning& learning, const CarIron& iron, double psi, double seconds,
                   std::mt19937& rng, const Eigen::Vector2d& stray = Eigen::Vector2d::Zero(),
                   double stray_s = 0.0) {
    const double course = psi + iron.misalignment;
    const int samples = static_cast<int>(seconds * kRateHz);
    const int per_fix = static_cast<int>(kRateHz / kGnssHz);
    std::normal_distribution<double> noise;
    for (int i = 0; i < samples + static_cast<int>(5.0 * kRateHz); ++i) {
        const double t = static_cast<double>(i) / kRateHz;
        constexpr double kAccel = 2.0, kSpeed = 10.0;
        const double speed = std::min(kSpeed, kAccel * t);
        const Vec3 acc(speed < kSpeed ? kAccel : 0.0, 0.0, -9.81);
        ImuSample s;
        s.has_gnss_velocity = i < samples && i % per_fix == 0;
        s.gnss_velocity_ne = speed * Eigen::Vector2d(std::cos(course), std::sin(course));
        Vec3 m = iron.reading(psi);
        for (int k = 0; k < 3; ++k) m(k) += 0.01 * kField * noise(rng);
        if (t < stray_s) m.head<2>() += (1.0 - t / stray_s) * stray;
        learning.update(s, m, true, acc, Mat3::Identity(), psi, 0.0, false, 1.0 / kRateHz, 0.0);
    }
}

}  // namespace

TEST_CASE("one straight road at one heading does not observe the misalignment", "[vehicle_learning]") {
    // At one heading the car's hard iron takes any misalignment: m = A H e(course - delta) + o
    // holds for every delta with another o. On clean readings like these the learning knew this
    // before the course observation became linear too; what that change mends is the stray field
    // of the last test below.
    const CarIron iron;
    std::mt19937 rng(7);
    VehicleLearning learning;
    learning.start(VehicleCorrection{}, kField, kInclination, true);
    const double prior_std = learning.estimate().misalignment_std;
    driveStraight(learning, iron, degToRad(30.0), 60.0, rng);
    const VehicleLearningEstimate& one_road = learning.estimate();
    INFO("after one road: misalignment " << radToDeg(one_road.misalignment) << " +- "
                                         << radToDeg(one_road.misalignment_std) << " deg, "
                                         << one_road.course_updates << " courses");
    REQUIRE(one_road.course_updates > 40);
    // With the prior's hard iron (0.5 F per axis, H = 0.45 F) one heading can take delta's std from
    // 9.7 deg to 9.6 deg at the most.
    CHECK(one_road.misalignment_std > 0.95 * prior_std);

    // Roads at two more headings tell o, A and delta apart.
    driveStraight(learning, iron, degToRad(125.0), 60.0, rng);
    driveStraight(learning, iron, degToRad(250.0), 60.0, rng);
    const VehicleLearningEstimate& three_roads = learning.estimate();
    INFO("after three roads: misalignment "
         << radToDeg(three_roads.misalignment) << " +- " << radToDeg(three_roads.misalignment_std) << " deg, "
         << three_roads.course_updates << " courses, " << three_roads.disturbed_readings
         << " readings disturbed, relearned " << three_roads.relearned);
    CHECK(three_roads.misalignment_std < degToRad(0.5));
    CHECK(std::abs(three_roads.misalignment - iron.misalignment) <= 3.0 * three_roads.misalignment_std);
}

TEST_CASE("circles without GNSS leave the misalignment as the prior says", "[vehicle_learning]") {
    // The circle observation |A^-1 (m - o)| is blind to any rotation of the level map.
    const CarIron iron;
    VehicleLearning learning;
    learning.start(VehicleCorrection{}, kField, kInclination, true);
    const VehicleLearningEstimate before = learning.estimate();
    for (int i = 0; i < static_cast<int>(120.0 * kRateHz); ++i) {
        const double psi = wrapRadPi(0.3 * static_cast<double>(i) / kRateHz);  // 0.3 rad/s
        learning.update(ImuSample{}, iron.reading(psi), true, Vec3::Zero(), Mat3::Identity(), psi, 0.3, false,
                        1.0 / kRateHz, 0.0);
    }
    const VehicleLearningEstimate& after = learning.estimate();
    INFO("misalignment " << radToDeg(after.misalignment) << " +- " << radToDeg(after.misalignment_std)
                         << " deg, " << after.circle_updates << " circle observations, predicted heading std "
                         << radToDeg(after.predicted_heading_std) << " deg");
    REQUIRE(after.circle_updates > 100);
    CHECK(after.predicted_heading_std < 0.5 * before.predicted_heading_std);  // the circles did teach
    CHECK(after.misalignment == before.misalignment);
    CHECK(after.misalignment_std == Approx(before.misalignment_std).epsilon(1e-9));
}

TEST_CASE("a small stray field on the first road leaves the misalignment within its 3 sigma",
          "[vehicle_learning]") {
    // A field not fixed to the car, 1.5 to 4.5 % of F and fading over 20 s, met on the first road
    // while the learning knows nothing: too small for the field check, it is taken for the car's
    // iron, then corrected by the roads after it. Linearised where the estimate was, the course
    // observations made that first road's error into a confident misalignment (5 of these 40 cars
    // more than 3 sigma off, one 7.9 sigma).
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    int covered = 0;
    double worst_ratio = 0.0;
    constexpr int kCars = 40;
    for (int car = 0; car < kCars; ++car) {
        CarIron iron;
        const double hard = (0.05 + 0.075 * (1.0 + unit(rng))) * kField,
                     hard_dir = std::numbers::pi * unit(rng);
        iron.offset =
            Eigen::Vector3d(hard * std::cos(hard_dir), hard * std::sin(hard_dir), 0.05 * kField * unit(rng));
        iron.a << 1.0 + 0.08 * unit(rng), 0.05 * unit(rng), 0.0, 1.0 + 0.08 * unit(rng);
        iron.a(1, 0) = iron.a(0, 1);
        iron.misalignment = degToRad(5.0 * unit(rng));
        const double stray = (0.015 + 0.015 * (1.0 + unit(rng))) * kField,
                     stray_dir = std::numbers::pi * unit(rng);
        VehicleLearning learning;
        learning.start(VehicleCorrection{}, kField, kInclination, true);
        double psi = std::numbers::pi * unit(rng);
        driveStraight(learning, iron, psi, 60.0, rng,
                      stray * Eigen::Vector2d(std::cos(stray_dir), std::sin(stray_dir)), 20.0);
        for (int road = 0; road < 3; ++road) {
            psi += degToRad(120.0 + 60.0 * unit(rng));
            driveStraight(learning, iron, psi, 60.0, rng);
        }
        const VehicleLearningEstimate& e = learning.estimate();
        const double ratio = std::abs(wrapRadPi(e.misalignment - iron.misalignment)) / e.misalignment_std;
        worst_ratio = std::max(worst_ratio, ratio);
        covered += ratio <= 3.0 ? 1 : 0;
    }
    INFO(covered << " of " << kCars << " within 3 sigma, the worst " << worst_ratio << " sigma off");
    CHECK(covered >= kCars - 1);  // 3 sigma: 0.3 % outside, a car in 40 allowed
}
