#include "estimation/travel_direction.hpp"

#include <algorithm>

namespace maghead::estimation {

void TravelDirection::reset() {
    evidence_ = 0.0;
    accel_integral_.setZero();
    yaw_integral_ = 0.0;
    since_fix_ = 0.0;
    have_fix_ = false;
}

void TravelDirection::update(const Eigen::Vector2d& level_accel, double yaw_rate, double dt, bool fix,
                             double speed) {
    accel_integral_ += level_accel * dt;
    yaw_integral_ += yaw_rate * dt;
    since_fix_ += dt;
    if (!fix) return;
    if (speed < params_.stop_speed_mps) {
        reset();
        have_fix_ = true;
        last_speed_ = speed;
        return;
    }
    if (have_fix_ && since_fix_ <= params_.max_fix_gap_s) {
        const Eigen::Vector2d gnss(speed - last_speed_, 0.5 * (speed + last_speed_) * yaw_integral_);
        const double accel_error = params_.accel_std * since_fix_;
        const double variance =
            2.0 * params_.gnss_velocity_std * params_.gnss_velocity_std + accel_error * accel_error;
        const double bound = 2.0 * params_.decide_llr;
        evidence_ = std::clamp(evidence_ + 2.0 * accel_integral_.dot(gnss) / variance, -bound, bound);
    }
    accel_integral_.setZero();
    yaw_integral_ = 0.0;
    since_fix_ = 0.0;
    last_speed_ = speed;
    have_fix_ = true;
}

}  // namespace maghead::estimation
