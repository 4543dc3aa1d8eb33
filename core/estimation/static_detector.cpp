#include "estimation/static_detector.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace maghead::estimation {

StaticDetector::StaticDetector(const StaticDetectorParams& params) : params_(params) {
    reset();
}

void StaticDetector::clearWindow() {
    count_ = 0;
    next_ = 0;
    samples_since_resum_ = 0;
    acc_sum_.setZero();
    gyr_sum_.setZero();
    acc_sq_sum_ = 0.0;
    gyr_sq_sum_ = 0.0;
}

void StaticDetector::reset() {
    window_size_ = std::clamp(params_.window_samples, 2, kMaxWindow);
    clearWindow();
    statistic_ = std::numeric_limits<double>::quiet_NaN();
    gravity_error_ = std::numeric_limits<double>::quiet_NaN();
    quiet_time_ = 0.0;
    loud_time_ = 0.0;
    time_in_state_ = 0.0;
    acc_floor_var_ = 0.5 * params_.acc_noise_std * params_.acc_noise_std;
    static_ = false;
    window_fixed_ = false;
}

bool StaticDetector::update(const Vec3& acc, const Vec3& gyr, double dt_s) {
    if (!window_fixed_ && params_.window_s > 0.0 && std::isfinite(dt_s) && dt_s > 0.0) {
        window_fixed_ = true;  // sized once, from the first sample period
        const int n = std::clamp(static_cast<int>(std::lround(params_.window_s / dt_s)), 2, kMaxWindow);
        if (n != window_size_) {
            window_size_ = n;
            clearWindow();
        }
    }
    if (count_ == window_size_) {  // drop the oldest sample from the running sums
        const Vec3& old_acc = acc_window_[next_];
        acc_sum_ -= old_acc;
        acc_sq_sum_ -= old_acc.squaredNorm();
        gyr_sum_ -= gyr_window_[next_];
        gyr_sq_sum_ -= gyr_window_[next_].squaredNorm();
    } else {
        ++count_;
    }
    acc_window_[next_] = acc;
    gyr_window_[next_] = gyr;
    acc_sum_ += acc;
    gyr_sum_ += gyr;
    acc_sq_sum_ += acc.squaredNorm();
    gyr_sq_sum_ += gyr.squaredNorm();
    if (++next_ == window_size_) next_ = 0;  // no integer division per sample

    // Running sums drift by rounding; rebuild them once per window (O(1) amortised).
    if (++samples_since_resum_ >= window_size_ && count_ == window_size_) {
        samples_since_resum_ = 0;
        acc_sum_.setZero();
        gyr_sum_.setZero();
        acc_sq_sum_ = 0.0;
        gyr_sq_sum_ = 0.0;
        for (int i = 0; i < window_size_; ++i) {
            acc_sum_ += acc_window_[i];
            gyr_sum_ += gyr_window_[i];
            acc_sq_sum_ += acc_window_[i].squaredNorm();
            gyr_sq_sum_ += gyr_window_[i].squaredNorm();
        }
    }

    const double dt = std::isfinite(dt_s) && dt_s > 0.0 ? dt_s : 0.0;
    time_in_state_ += dt;
    if (count_ < window_size_) return static_;

    const double n = static_cast<double>(window_size_);
    const double inv_n = 1.0 / n;  // one division per sample, not nine
    const Vec3 acc_mean = acc_sum_ * inv_n;
    const double mean_norm = acc_mean.norm();
    const double g = params_.gravity;
    // sum |f_i - g u|^2 = sum |f_i|^2 - 2 g u . sum f_i + N g^2
    const double acc_residual =
        mean_norm > 0.0 ? std::max(0.0, acc_sq_sum_ - 2.0 * g * mean_norm * n + n * g * g) : 0.0;
    const double sg2 = params_.gyr_noise_std * params_.gyr_noise_std;
    const double gyr_sq = std::max(0.0, gyr_sq_sum_);
    const double max_rate_sum = params_.max_mean_rate * n;  // |mean w| < max  <=>  |sum w|^2 < (max n)^2
    const bool slow = !bias_known_ || gyr_sum_.squaredNorm() < max_rate_sum * max_rate_sum;

    // The accelerometer's own noise (noise_adapt_max): the floor of the windows' variance about
    // their own mean, per axis. It widens s_a, and max_acc_drift to 5 floor-sigmas of the
    // window mean, for an IMU noisier than the defaults assume; never narrows them.
    double sa2 = params_.acc_noise_std * params_.acc_noise_std;
    double max_drift2 = params_.max_acc_drift * params_.max_acc_drift;
    if (params_.noise_adapt_max > 1.0) {
        const double acc_var = std::max(0.0, acc_sq_sum_ - acc_sum_.squaredNorm() * inv_n) * inv_n / 3.0;
        if (acc_var < acc_floor_var_) {
            acc_floor_var_ = acc_var;
        } else if (gyr_sq < params_.threshold * sg2 * 3.0 * n && slow && acc_var < 4.0 * acc_floor_var_ &&
                   params_.noise_floor_rise_s > 0.0) {  // the gyro says rest: the noise may be higher
            acc_floor_var_ = std::min(acc_var, acc_floor_var_ * (1.0 + dt / params_.noise_floor_rise_s));
        }
        const double sa2_max = params_.noise_adapt_max * params_.noise_adapt_max * sa2;
        const double floor_var = std::min(acc_floor_var_, 0.25 * sa2_max);
        sa2 = std::max(sa2, 4.0 * floor_var);
        max_drift2 = std::max(max_drift2, 25.0 * floor_var * inv_n);  // squared: no root per sample
    }

    statistic_ = (acc_residual * sg2 + gyr_sq * sa2) / (sa2 * sg2 * 3.0 * n);
    gravity_error_ = std::abs(mean_norm - g);

    const bool steady = statistic_ < params_.threshold && gravity_error_ < params_.gravity_tolerance && slow;
    // The anchor is the window mean at the start of the current quiet stretch: a slow ramp of
    // acceleration keeps moving the mean away from it, so it can neither enter nor stay static.
    if (steady && quiet_time_ == 0.0 && !static_) acc_anchor_ = acc_mean;
    const bool anchored =
        !(params_.max_acc_drift > 0.0) || (acc_mean - acc_anchor_).squaredNorm() < max_drift2;
    const bool quiet = steady && anchored;
    // While static the anchor follows the mean slowly (2 s): its own noise drops out of the
    // test, and a bias drifting over minutes does not end the rest.
    if (static_ && quiet) acc_anchor_ += (acc_mean - acc_anchor_) * std::min(1.0, dt / 2.0);
    if (quiet) {
        quiet_time_ += dt;
        loud_time_ = 0.0;
    } else {
        loud_time_ += dt;
        quiet_time_ = 0.0;
    }
    if (!static_ && quiet && quiet_time_ >= params_.enter_static_s) {
        static_ = true;
        time_in_state_ = 0.0;
    } else if (static_ && !quiet && loud_time_ >= params_.leave_static_s) {
        static_ = false;
        time_in_state_ = 0.0;
    }
    return static_;
}

}  // namespace maghead::estimation
