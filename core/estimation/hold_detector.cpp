#include "estimation/hold_detector.hpp"

#include <algorithm>
#include <cmath>

namespace maghead::estimation {

void HoldDetector::reset() {
    *this = HoldDetector(params_);
}

bool HoldDetector::update(const Vec3& acc, const Vec3& gyr, double dt_s) {
    if (!(dt_s > 0.0)) return holding_;
    const bool first = seen_s_ == 0.0;
    const double slow = first ? 1.0 : std::min(1.0, dt_s / params_.window_s);
    const double fast = first ? 1.0 : std::min(1.0, dt_s / params_.leave_window_s);
    mean_rate_ += slow * (gyr - mean_rate_);
    mean_force_ += slow * (acc - mean_force_);
    recent_rate_ += fast * (gyr - recent_rate_);
    recent_force_ += fast * (acc - recent_force_);
    seen_s_ += dt_s;
    const double force = mean_force_.norm();
    bool quiet = seen_s_ >= params_.window_s && mean_rate_.norm() <= params_.max_rate &&
                 std::abs(force - params_.gravity) <= params_.gravity_tolerance &&
                 recent_rate_.norm() <= params_.max_turn_rate;
    if (quiet && !quiet_) hold_up_ = mean_force_ / force;
    const double recent = recent_force_.norm();
    if (quiet && (!(recent > 0.0) ||
                  std::acos(std::clamp(hold_up_.dot(recent_force_ / recent), -1.0, 1.0)) > params_.max_tilt))
        quiet = false;  // turned or crept away: a new stretch starts from here
    quiet_ = quiet;
    quiet_s_ = quiet ? quiet_s_ + dt_s : 0.0;
    holding_ = quiet_s_ >= params_.window_s;
    return holding_;
}

}  // namespace maghead::estimation
