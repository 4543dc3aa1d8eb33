#include "estimation/travel_direction.hpp"

#include <algorithm>

namespace maghead::estimation {

void TravelDirection::reset() {
    evidence_ = 0.0;
    window_open_ = false;
}

void TravelDirection::openWindow(double speed) {
    accel_integral_.setZero();
    speed_yaw_integral_ = 0.0;
    window_time_ = 0.0;
    window_speed_ = speed;
    window_open_ = true;
    window_gapped_ = false;
}

void TravelDirection::update(const Eigen::Vector2d& level_accel, double yaw_rate, double dt, bool fix,
                             double speed) {
    if (window_open_) {
        accel_integral_ += level_accel * dt;
        speed_yaw_integral_ += last_speed_ * yaw_rate * dt;  // the speed held from fix to fix
        window_time_ += dt;
    }
    since_fix_ += dt;
    if (!fix) return;
    window_gapped_ = window_gapped_ || since_fix_ > params_.max_fix_gap_s;
    since_fix_ = 0.0;
    last_speed_ = speed;
    if (speed < params_.stop_speed_mps) {
        reset();
        openWindow(speed);
        return;
    }
    if (!window_open_ || window_gapped_) {
        openWindow(speed);
        return;
    }
    if (window_time_ + 0.5 * dt < params_.window_s) return;  // ends at the fix nearest to window_s
    const Eigen::Vector2d gnss(speed - window_speed_, speed_yaw_integral_);
    const double accel_error = params_.accel_std * window_time_;
    const double variance =
        2.0 * params_.gnss_velocity_std * params_.gnss_velocity_std + accel_error * accel_error;
    const double bound = 2.0 * params_.decide_llr;
    evidence_ = std::clamp(evidence_ + 2.0 * accel_integral_.dot(gnss) / variance, -bound, bound);
    openWindow(speed);
}

}  // namespace maghead::estimation
