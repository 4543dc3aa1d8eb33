#pragma once

// Small synthetic sequences for unit tests of the estimators (the full simulator lives in
// core/sim): a rigid sensor rotated through segments of constant angular rate, with white noise,
// constant biases and a constant hard iron. No translation: the specific force is -C^T g_n.

#include <random>
#include <vector>

#include "common/imu_sample.hpp"
#include "estimation/rotation.hpp"

namespace maghead::testing {

using estimation::Mat3;
using estimation::Quat;
using estimation::Vec3;

struct SyntheticSensor {
    Vec3 gyr_bias = Vec3::Zero();
    Vec3 acc_bias = Vec3::Zero();
    Vec3 hard_iron = Vec3::Zero();
    Vec3 field_n = Vec3(0.35, 0.0, 0.94);  ///< NED, mag units (dip ~70 deg, |m| ~ 1)
    double gyr_std = 1.2e-3;               ///< rad/s per sample (MTi-G710 at 100 Hz)
    double acc_std = 4.2e-3;               ///< m/s^2 per sample
    double mag_std = 1e-3;                 ///< mag units per sample
    double gravity = 9.80665;
};

struct TruthSample {
    ImuSample sample;
    Quat q_ns;
    bool at_rest = false;
};

class SyntheticRun {
public:
    SyntheticRun(const SyntheticSensor& sensor, const Quat& start, unsigned seed, double rate_hz = 100.0)
        : sensor_(sensor), q_(start), rng_(seed), dt_(1.0 / rate_hz) {}

    /// Holds still for `seconds`.
    void hold(double seconds) { rotate(Vec3::Zero(), seconds); }

    /// Rotates at body rate `rate_b` (rad/s) for `seconds`.
    void rotate(const Vec3& rate_b, double seconds) {
        const int n = static_cast<int>(seconds / dt_ + 0.5);
        for (int i = 0; i < n; ++i) emit(rate_b);
    }

    /// Turns by `angle` rad about body axis `axis` in `seconds`.
    void turn(const Vec3& axis, double angle, double seconds) {
        rotate(axis.normalized() * (angle / seconds), seconds);
    }

    const std::vector<TruthSample>& samples() const { return samples_; }
    const Quat& attitude() const { return q_; }

private:
    void emit(const Vec3& rate_b) {
        // Mid-point attitude keeps the sample consistent with an exact integration.
        q_ = (q_ * quatFromRotationVector(rate_b * dt_)).normalized();
        time_us_ += static_cast<std::int64_t>(dt_ * 1e6 + 0.5);
        const Mat3 C = q_.toRotationMatrix();
        TruthSample t;
        t.q_ns = q_;
        t.at_rest = rate_b.isZero();
        t.sample.device_time_us = time_us_;
        const Vec3 gyr_noise = white(sensor_.gyr_std);
        const Vec3 acc_noise = white(sensor_.acc_std);
        const Vec3 mag_noise = white(sensor_.mag_std);
        t.sample.gyr = rate_b + sensor_.gyr_bias + gyr_noise;
        t.sample.acc = C.transpose() * Vec3(0, 0, -sensor_.gravity) + sensor_.acc_bias + acc_noise;
        t.sample.mag = C.transpose() * sensor_.field_n + sensor_.hard_iron + mag_noise;
        t.sample.has_acc = t.sample.has_gyr = t.sample.has_mag = true;
        samples_.push_back(t);
    }

    Vec3 white(double std) {
        Vec3 v;
        for (int i = 0; i < 3; ++i) v[i] = std * noise_(rng_);
        return v;
    }

    SyntheticSensor sensor_;
    std::normal_distribution<double> noise_{0.0, 1.0};
    Quat q_;
    std::mt19937 rng_;
    double dt_;
    std::int64_t time_us_ = 0;
    std::vector<TruthSample> samples_;
};

}  // namespace maghead::testing
