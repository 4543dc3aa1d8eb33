#pragma once

#include <array>
#include <cmath>
#include <cstdint>

#include "estimation/rotation.hpp"

namespace maghead::estimation {

/// Static/moving detector: a windowed SHOE/GLRT test over accelerometer and gyro, plus a test
/// that the mean specific force is close to gravity, with hysteresis.
///
/// Statistic over the last N samples (N = window):
///   T = 1/N sum_i ( |f_i - g u|^2 / s_a^2 + |w_i|^2 / s_g^2 ),   u = mean(f) / |mean(f)|
/// The window is "quiet" when T < threshold AND | |mean(f)| - g | < gravity_tolerance. The second
/// test matters: a car accelerating steadily in a straight line has a low variance but a mean
/// specific force tilted and longer than g (docs/algorithm.md, pitfalls).
/// Hysteresis: static is declared after the window has been quiet for enter_static_s, and
/// left after it has been loud for leave_static_s. Leaving is fast by default: calling a moving
/// vehicle static is the expensive mistake (the accelerometer update then reads acceleration as
/// tilt). Feed the gyro bias-corrected when a bias estimate exists.
struct StaticDetectorParams {
    int window_samples = 15;  ///< N, samples, when window_s <= 0. Default 15, max 256.
    /// s, the window as a duration: N = window_s / dt from the first sample period (so the
    /// detector behaves the same at 100 and 400 Hz), at most 256. <= 0: window_samples. Default 0.15
    double window_s = 0.15;
    double acc_noise_std = 0.05;     ///< s_a, m/s^2: accel noise plus vibration at rest. Default 0.05
    double gyr_noise_std = 0.01;     ///< s_g, rad/s: gyro noise plus residual bias. Default 0.01
    double threshold = 1.0;          ///< threshold on T (dimensionless). Default 1
    double gravity = 9.80665;        ///< g, m/s^2. Default 9.80665
    double gravity_tolerance = 0.2;  ///< m/s^2, allowed | |mean f| - g | (bias, local g). Default 0.2
    double enter_static_s = 0.25;    ///< s, quiet time before static is declared. Default 0.25
    double leave_static_s = 0.0;     ///< s, loud time before moving is declared. Default 0 (at once)
    /// rad/s, |mean w| over the window at most, applied once the caller knows the gyro bias
    /// (setGyroBiasKnown): catches the slow ends of a rotation the noise-scaled test lets by.
    double max_mean_rate = 0.004;  ///< Default 0.004
    /// m/s^2: the window's mean specific force may move this far from its value at the start
    /// of the quiet stretch (entering and while static). A vehicle pulling away or creeping to
    /// a stop changes f long before the variance grows.
    /// <= 0 disables. Default 0.008
    double max_acc_drift = 0.008;
    /// For an IMU noisier than s_a assumes (BROAD's: 0.05 m/s^2 per axis and sample at 286 Hz,
    /// which the defaults never call static): > 1 learns the accelerometer's own noise as the
    /// floor of the windows' variance about their mean (it drops at once to a quieter window
    /// and, while the gyro test passes and the window is within 4x of it, rises by a factor e
    /// in variance per noise_floor_rise_s; it starts at s_a^2 / 2),
    /// and tests with s_a' = max(s_a, 2 floor), at most noise_adapt_max s_a, and
    /// max_acc_drift' = max(max_acc_drift, 5 floor / sqrt(N)). 1: off, s_a and max_acc_drift as
    /// set. Off by default: on BROAD it finds the rests and 05/07/14/32 improve, but the zero-rate
    /// update then pins the gyro bias and 30 (a magnet in the room) gets worse (README). Default 1
    double noise_adapt_max = 1.0;
    double noise_floor_rise_s = 10.0;  ///< s. Default 10
};

class StaticDetector {
public:
    static constexpr int kMaxWindow = 256;

    explicit StaticDetector(const StaticDetectorParams& params = {});

    /// One accel + gyro sample; dt_s is the time since the previous sample (device clock).
    /// Returns isStatic() after the sample.
    bool update(const Vec3& acc, const Vec3& gyr, double dt_s);

    bool isStatic() const { return static_; }
    /// The statistic T of the last full window (NaN until the window is full).
    double statistic() const { return statistic_; }
    /// | |mean f| - g | of the last window, m/s^2.
    double gravityError() const { return gravity_error_; }
    /// Time spent in the current static/moving state, s.
    double timeInState() const { return time_in_state_; }
    /// The learnt accelerometer noise floor, m/s^2 per axis and sample (noise_adapt_max > 1).
    double accNoiseFloor() const { return std::sqrt(acc_floor_var_); }

    /// The gyro fed in is bias-corrected from now on: also test |mean w| < max_mean_rate.
    void setGyroBiasKnown(bool known) { bias_known_ = known; }

    void reset();
    const StaticDetectorParams& params() const { return params_; }

private:
    void clearWindow();  // an empty window: no samples, zero sums

    StaticDetectorParams params_;
    std::array<Vec3, kMaxWindow> acc_window_{};
    std::array<Vec3, kMaxWindow> gyr_window_{};
    int window_size_ = 0;
    int count_ = 0;
    int next_ = 0;
    int samples_since_resum_ = 0;
    Vec3 acc_sum_ = Vec3::Zero();
    Vec3 gyr_sum_ = Vec3::Zero();
    Vec3 acc_anchor_ = Vec3::Zero();
    bool bias_known_ = false;
    bool window_fixed_ = false;
    double acc_sq_sum_ = 0.0;
    double gyr_sq_sum_ = 0.0;
    double statistic_ = 0.0;
    double gravity_error_ = 0.0;
    double quiet_time_ = 0.0;
    double loud_time_ = 0.0;
    double time_in_state_ = 0.0;
    double acc_floor_var_ = 0.0;  // (m/s^2)^2, per axis; starts at s_a^2 / 2
    bool static_ = false;
};

}  // namespace maghead::estimation
