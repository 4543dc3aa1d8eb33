// TravelDirection alone: a car's direction of travel from its IMU against its GNSS speed, on
// motions made here with the errors the test says (tilt's bias, vibration, the receiver's noise).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include "estimation/travel_direction.hpp"

using namespace maghead::estimation;

namespace {

constexpr double kRateHz = 100.0, kGnssHz = 4.0, kDt = 1.0 / kRateHz;

/// A car's motion along its x axis, travelling forward (sign 1) or reversing (-1); what the IMU
/// and the receiver make of it.
struct Car {
    double sign = 1.0;
    Eigen::Vector2d accel_bias = Eigen::Vector2d::Zero();  // m/s^2, the level specific force's (tilt)
    double vibration = 0.2;                                // m/s^2 per sample
    double speed_noise = 0.1;                              // m/s, the receiver's
    std::mt19937 rng{5};
    long sample = 0;

    /// One sample at speed |v| (m/s), its change dv (m/s^2) and yaw rate r (rad/s).
    void step(TravelDirection& direction, double speed, double dv, double r) {
        std::normal_distribution<double> noise;
        // Velocity u = sign speed along x: the IMU feels du/dt along x and u r across.
        const Eigen::Vector2d level(sign * dv, sign * speed * r);
        const Eigen::Vector2d felt = level + accel_bias + vibration * Eigen::Vector2d(noise(rng), noise(rng));
        const bool fix = sample % static_cast<long>(kRateHz / kGnssHz) == 0;
        const double measured = std::max(0.0, speed + speed_noise * noise(rng));
        direction.update(felt, r, kDt, fix, measured);
        ++sample;
    }
    /// Pulls away from a stop to SPEED at ACCEL, returns the s until the direction was decided
    /// (-1: not decided).
    double pullAway(TravelDirection& direction, double speed, double accel) {
        double decided = -1.0;
        for (double v = 0.0, t = 0.0; v < speed; v += accel * kDt, t += kDt) {
            step(direction, v, accel, 0.0);
            if (decided < 0.0 && direction.state() != TravelDirectionState::kUnknown) decided = t;
        }
        return decided;
    }
    void cruise(TravelDirection& direction, double speed, double seconds, double r = 0.0) {
        for (double t = 0.0; t < seconds; t += kDt) step(direction, speed, 0.0, r);
    }
    void stop(TravelDirection& direction) {
        for (double t = 0.0; t < 2.0; t += kDt) step(direction, 0.0, 0.0, 0.0);
    }
};

}  // namespace

TEST_CASE("pulling away decides the direction of travel within 2 s either way", "[travel_direction]") {
    for (const double sign : {1.0, -1.0}) {
        TravelDirection direction;
        Car car;
        car.sign = sign;
        car.accel_bias = Eigen::Vector2d(-0.3 * sign, 0.2);  // a tilt's bias against the motion
        const double decided = car.pullAway(direction, 5.0, 1.0);
        INFO("travelling " << (sign > 0 ? "forward" : "reversing") << ": decided after " << decided
                           << " s, evidence " << direction.evidence());
        CHECK(decided > 0.0);
        // 1 m/s^2, 0.3 of it against it; a window of 1 s from the first fix above 0.5 m/s.
        CHECK(decided < 2.0);
        CHECK(direction.state() ==
              (sign > 0 ? TravelDirectionState::kForward : TravelDirectionState::kReversing));
    }
}

TEST_CASE("a turn at steady speed decides it by the centripetal term", "[travel_direction]") {
    for (const double sign : {1.0, -1.0}) {
        TravelDirection direction;
        Car car;
        car.sign = sign;
        car.cruise(direction, 5.0, 1.0);  // first seen at speed: no pulling away to tell
        const double evidence_straight = direction.evidence();
        car.cruise(direction, 5.0, 3.0, 0.2);  // a turn of 20 m radius: 1 m/s^2 across
        INFO("travelling " << (sign > 0 ? "forward" : "reversing") << ": evidence " << evidence_straight
                           << " before the turn, " << direction.evidence() << " after it");
        CHECK(direction.state() ==
              (sign > 0 ? TravelDirectionState::kForward : TravelDirectionState::kReversing));
    }
}

TEST_CASE("ten minutes of steady straight driving decide nothing", "[travel_direction]") {
    // The tilt's bias (0.3 m/s^2 along, 1.7 deg) and the receiver's noise are all there is:
    // taken as evidence, they would decide either way.
    TravelDirection direction;
    Car car;
    car.accel_bias = Eigen::Vector2d(0.3, -0.3);
    double largest = 0.0;
    for (int minute = 0; minute < 10; ++minute) {
        for (double t = 0.0; t < 60.0; t += kDt) {
            car.step(direction, 12.0, 0.0, 0.0);
            largest = std::max(largest, std::abs(direction.evidence()));
        }
    }
    INFO("the largest |evidence| " << largest);
    CHECK(direction.state() == TravelDirectionState::kUnknown);
    CHECK(largest < TravelDirectionParams{}.decide_llr);
}

TEST_CASE("a stop starts the direction of travel from nothing", "[travel_direction]") {
    TravelDirection direction;
    Car car;
    car.pullAway(direction, 6.0, 1.5);
    car.cruise(direction, 6.0, 5.0);
    REQUIRE(direction.state() == TravelDirectionState::kForward);
    car.stop(direction);
    CHECK(direction.state() == TravelDirectionState::kUnknown);
    CHECK(direction.evidence() == 0.0);
    car.sign = -1.0;
    const double decided = car.pullAway(direction, 5.0, 1.0);
    CHECK(decided > 0.0);
    CHECK(direction.state() == TravelDirectionState::kReversing);
}

TEST_CASE("evidence against a decision counts without a stop the fixes missed", "[travel_direction]") {
    // The sum is bounded: however long the car drove forward, a reverse the receiver's fixes
    // saw no stop in is taken once the evidence for it is three times the bound it needs.
    TravelDirection direction;
    Car car;
    car.pullAway(direction, 6.0, 1.5);
    car.cruise(direction, 6.0, 60.0, 0.1);  // a long curve forward: evidence far beyond the bound
    REQUIRE(direction.evidence() == Approx(2.0 * TravelDirectionParams{}.decide_llr));
    car.sign = -1.0;
    car.cruise(direction, 6.0, 20.0, 0.1);
    CHECK(direction.state() == TravelDirectionState::kReversing);
}

TEST_CASE("a receiver's latency does not turn the direction of travel", "[travel_direction]") {
    // A receiver's velocity comes 0.1 to 0.3 s after the motion it measures. From a steady 4 m/s,
    // 2 s of speeding up at 1 m/s^2 and 2 s of braking back, the receiver's speed 0.3 s late:
    // the speed's change then falls partly in the window after the IMU's.
    constexpr double kLatencyS = 0.3;
    auto speed_at = [](double t) {
        if (t < 2.0) return 4.0;
        if (t < 4.0) return 4.0 + (t - 2.0);
        if (t < 6.0) return 6.0 - (t - 4.0);
        return 4.0;
    };
    for (const double sign : {1.0, -1.0}) {
        TravelDirection direction;
        Car car;
        car.sign = sign;
        for (double t = 0.0; t < 8.0; t += kDt) {
            const double accel = t < 2.0 ? 0.0 : t < 4.0 ? 1.0 : t < 6.0 ? -1.0 : 0.0;
            // The IMU feels the car's acceleration now; step() takes the receiver's speed as it is late.
            car.step(direction, speed_at(t - kLatencyS), accel, 0.0);
        }
        INFO("travelling " << (sign > 0 ? "forward" : "reversing") << ": evidence " << direction.evidence());
        CHECK(direction.state() ==
              (sign > 0 ? TravelDirectionState::kForward : TravelDirectionState::kReversing));
    }
}
