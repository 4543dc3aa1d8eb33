#include "timing/clock_model.hpp"

#include <algorithm>
#include <cmath>

namespace maghead::timing {

ClockModel::ClockModel(const ClockModelParams& params) : params_(params) {
    params_.window_blocks = std::clamp(params_.window_blocks, 2, kMaxBlocks);
    params_.block_us = std::max<std::int64_t>(params_.block_us, 1);
}

void ClockModel::reset() {
    started_ = false;
    closed_count_ = 0;
    oldest_ = 0;
    samples_ = 0;
    envelope_residual_us_ = 0.0;
    // slope_ stays: the same crystal is the best first guess after a restart.
}

ClockEstimate ClockModel::update(std::int64_t device_us, std::int64_t arrival_us, bool discontinuity) {
    if (started_) {
        const double x = static_cast<double>(device_us - device_origin_us_);
        const double y = static_cast<double>(arrival_us - host_origin_us_);
        const bool went_back = x < last_x_;
        const bool early = y < intercept_ + slope_ * x - static_cast<double>(params_.restart_early_us);
        if (discontinuity || went_back || early) {
            reset();
            ++restarts_;
        }
    }
    if (!started_) {
        started_ = true;
        device_origin_us_ = device_us;
        host_origin_us_ = arrival_us;
        current_ = {};
        current_block_start_x_ = 0.0;
        last_x_ = 0.0;
        intercept_ = 0.0;
    }
    const Point p{static_cast<double>(device_us - device_origin_us_),
                  static_cast<double>(arrival_us - host_origin_us_)};
    const auto block = static_cast<double>(params_.block_us);
    if (p.x - current_block_start_x_ >= block) {
        closeBlock();
        current_block_start_x_ += block * std::floor((p.x - current_block_start_x_) / block);
        current_ = p;
    } else if (samples_ == 0 || p.y - slope_ * p.x < current_.y - slope_ * current_.x) {
        current_ = p;
    }
    last_x_ = p.x;
    ++samples_;
    // Under every point kept, the open block's earliest arrival included: an arrival is never
    // earlier than the sample's host time.
    const double current_intercept = current_.y - slope_ * current_.x;
    intercept_ = closed_count_ > 0 ? std::min(closed_intercept_, current_intercept) : current_intercept;
    const double host = intercept_ + slope_ * p.x;
    return {host_origin_us_ + std::llround(host), std::max(0.0, p.y - host)};
}

void ClockModel::closeBlock() {
    const int capacity = params_.window_blocks;
    if (closed_count_ < capacity) {
        blocks_[static_cast<std::size_t>((oldest_ + closed_count_) % capacity)] = current_;
        ++closed_count_;
    } else {
        blocks_[static_cast<std::size_t>(oldest_)] = current_;
        oldest_ = (oldest_ + 1) % capacity;
    }
    fit();
}

void ClockModel::fit() {
    const int capacity = params_.window_blocks;
    auto closed = [&](int i) { return blocks_[static_cast<std::size_t>((oldest_ + i) % capacity)]; };
    if (closed_count_ >= 2) {
        // The lower hull of the closed blocks (monotone chain: they come in device-time order).
        int h = 0;
        for (int i = 0; i < closed_count_; ++i) {
            const Point q = closed(i);
            while (h >= 2) {
                const Point& o = hull_[static_cast<std::size_t>(h - 2)];
                const Point& a = hull_[static_cast<std::size_t>(h - 1)];
                if ((a.x - o.x) * (q.y - o.y) - (a.y - o.y) * (q.x - o.x) > 0.0) break;
                --h;
            }
            hull_[static_cast<std::size_t>(h++)] = q;
        }
        // The support line at the window's middle: the edge spanning it.
        const double middle = 0.5 * (hull_[0].x + hull_[static_cast<std::size_t>(h - 1)].x);
        int edge = 0;
        while (edge + 2 < h && hull_[static_cast<std::size_t>(edge + 1)].x < middle) ++edge;
        const Point& a = hull_[static_cast<std::size_t>(edge)];
        const Point& b = hull_[static_cast<std::size_t>(edge + 1)];
        const double max_drift = params_.max_drift_ppm * 1e-6;
        slope_ = std::clamp((b.y - a.y) / (b.x - a.x), 1.0 / (1.0 + max_drift), 1.0 / (1.0 - max_drift));
    }
    double intercept = closed(0).y - slope_ * closed(0).x;
    for (int i = 1; i < closed_count_; ++i) {
        const Point q = closed(i);
        intercept = std::min(intercept, q.y - slope_ * q.x);
    }
    closed_intercept_ = intercept;
    if (closed_count_ >= 3) {
        double sum_sq = 0.0;
        for (int i = 0; i < closed_count_; ++i) {
            const Point q = closed(i);
            const double r = q.y - closed_intercept_ - slope_ * q.x;
            sum_sq += r * r;
        }
        envelope_residual_us_ = std::sqrt(sum_sq / closed_count_);
    }
}

std::int64_t ClockModel::hostTimeUs(std::int64_t device_us) const {
    if (!started_) return device_us;
    return host_origin_us_ +
           std::llround(intercept_ + slope_ * static_cast<double>(device_us - device_origin_us_));
}

double ClockModel::driftPpm() const {
    return (1.0 / slope_ - 1.0) * 1e6;
}

std::int64_t ClockModel::offsetUs() const {
    if (!started_) return 0;
    const std::int64_t device_us = device_origin_us_ + std::llround(last_x_);
    return hostTimeUs(device_us) - device_us;
}

}  // namespace maghead::timing
