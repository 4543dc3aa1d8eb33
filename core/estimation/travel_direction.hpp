#pragma once

#include <Eigen/Core>

namespace maghead::estimation {

/// Which way a car travels along its x axis, forward or reversing, from what its IMU feels
/// against what its GNSS receiver sees, without knowing where it points. Over a window of fixes
/// (window_s), travelling forward, the IMU's level specific force integrated is the GNSS's
///   G = [speed change, integral of speed * yaw rate]
/// (along the course and across it: the speed's change and the turn's centripetal term);
/// reversing, it is -G, since the course then points against the car's x axis. A sequential
/// test on the log-likelihood ratio of the two: each window adds 2 A.G / s^2 (A the IMU's
/// integral, s^2 its error and G's: two fixes' speed noise, the level specific force's error
/// times the window), the sum is held within +-2 decide_llr so that the evidence against a
/// past decision counts, and a stop (a fix slower than stop_speed_mps) starts it from nothing:
/// a car changes its direction of travel only through a stop. Cruising straight at a steady
/// speed says nothing either way: its windows' terms are noise, which a window of a second keeps
/// small (over a few fixes the vibration's part would walk past the threshold in minutes).
/// Pulling away or turning decides within a window or two. The receiver's speed may come late
/// by a part of the motion's duration (0.3 s of a 2 s pulse: test_travel_direction), not by all
/// of it.
/// No I/O, no clocks, no allocation.
struct TravelDirectionParams {
    double gnss_velocity_std = 0.1;  ///< m/s per axis, the receiver's. Default 0.1
    /// m/s^2, the level specific force's error in motion: the tilt's error in it (0.3 m/s^2
    /// is 1.7 deg) and the road's vibration. Default 0.3
    double accel_std = 0.3;
    double decide_llr = 9.2;      ///< the log-likelihood ratio that decides (odds 10^4). Default 9.2
    double stop_speed_mps = 0.5;  ///< m/s, a fix slower than this is a stop. Default 0.5
    double window_s = 1.0;        ///< s, the speed's change is compared over at least this. Default 1
    double max_fix_gap_s = 1.5;   ///< s, a window with fixes further apart is not compared. Default 1.5
};

enum class TravelDirectionState { kUnknown, kForward, kReversing };

class TravelDirection {
public:
    explicit TravelDirection(const TravelDirectionParams& params = {}) : params_(params) {}

    /// One sample: level_accel the level specific force's horizontal part in the car's heading
    /// frame (x forward, y right; m/s^2), yaw_rate rad/s about down, dt s; fix: a GNSS speed
    /// (m/s) came with this sample.
    void update(const Eigen::Vector2d& level_accel, double yaw_rate, double dt, bool fix, double speed);

    TravelDirectionState state() const {
        if (evidence_ >= params_.decide_llr) return TravelDirectionState::kForward;
        if (evidence_ <= -params_.decide_llr) return TravelDirectionState::kReversing;
        return TravelDirectionState::kUnknown;
    }
    /// The log-likelihood ratio of forward against reversing since the last stop.
    double evidence() const { return evidence_; }
    void reset();

private:
    void openWindow(double speed);

    TravelDirectionParams params_;
    double evidence_ = 0.0;
    // The window under way: from a fix at window_speed_, its integrals since.
    Eigen::Vector2d accel_integral_ = Eigen::Vector2d::Zero();  // m/s
    double speed_yaw_integral_ = 0.0;                           // m/s, of speed * yaw rate
    double window_time_ = 0.0, since_fix_ = 0.0, window_speed_ = 0.0, last_speed_ = 0.0;  // s, m/s
    bool window_open_ = false, window_gapped_ = false;
};

}  // namespace maghead::estimation
