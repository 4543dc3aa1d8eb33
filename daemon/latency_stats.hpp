#pragma once

#include <algorithm>
#include <array>
#include <cstddef>

namespace maghead::daemon {

/// Latency figures over a reporting period (one second of samples), with no allocation: values
/// go into a fixed array (beyond its size, a stride keeps a fair subsample), and the percentiles
/// are taken when the period closes.
class LatencyStats {
public:
    static constexpr std::size_t kCapacity = 4096;

    struct Figures {
        double p50_us = 0.0;
        double p99_us = 0.0;
        double max_us = 0.0;
        std::size_t count = 0;
    };

    void add(double latency_us) {
        max_us_ = std::max(max_us_, latency_us);
        ++seen_;
        if (count_ < kCapacity) {
            values_[count_++] = latency_us;
        } else {
            // Replace a slot in turn, so that a long period is still represented throughout.
            values_[seen_ % kCapacity] = latency_us;
        }
    }

    /// Figures of the period so far, and starts a new period.
    Figures closePeriod() {
        Figures figures;
        figures.count = seen_;
        if (count_ > 0) {
            figures.p50_us = percentile(0.50);
            figures.p99_us = percentile(0.99);
            figures.max_us = max_us_;
        }
        count_ = 0;
        seen_ = 0;
        max_us_ = 0.0;
        return figures;
    }

private:
    double percentile(double fraction) {
        const auto rank = static_cast<std::size_t>(fraction * static_cast<double>(count_ - 1) + 0.5);
        std::nth_element(values_.begin(), values_.begin() + static_cast<std::ptrdiff_t>(rank),
                         values_.begin() + static_cast<std::ptrdiff_t>(count_));
        return values_[rank];
    }

    std::array<double, kCapacity> values_{};
    std::size_t count_ = 0;
    std::size_t seen_ = 0;
    double max_us_ = 0.0;
};

}  // namespace maghead::daemon
