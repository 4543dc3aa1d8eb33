#include "timing/utc_mapping.hpp"

#include <cmath>
#include <cstdlib>

namespace maghead::timing {

std::optional<std::int64_t> UtcMapping::utcUs(std::int64_t device_us) const {
    if (count_ == 0) return std::nullopt;
    const Pair& newest = pairs_[static_cast<std::size_t>((first_ + count_ - 1) % kCapacity)];
    return newest.utc_us + std::llround(rate_ * static_cast<double>(device_us - newest.device_us));
}

bool UtcMapping::add(std::int64_t device_us, std::int64_t utc_us) {
    bool restart = count_ == 0;
    if (!restart) {
        const Pair& newest = pairs_[static_cast<std::size_t>((first_ + count_ - 1) % kCapacity)];
        restart =
            device_us <= newest.device_us || std::llabs(*utcUs(device_us) - utc_us) > params_.max_step_us;
        // Pairs closer than the spacing the ring allows add nothing to the rate.
        if (!restart && device_us - newest.device_us < params_.window_us / kCapacity) return false;
    }
    if (restart) {
        count_ = 0;
        first_ = 0;
        rate_ = 1.0;
    }
    if (count_ == kCapacity) {
        first_ = (first_ + 1) % kCapacity;
        --count_;
    }
    pairs_[static_cast<std::size_t>((first_ + count_) % kCapacity)] = {device_us, utc_us};
    ++count_;
    while (count_ > 2 && device_us - pairs_[static_cast<std::size_t>(first_)].device_us > params_.window_us) {
        first_ = (first_ + 1) % kCapacity;
        --count_;
    }
    const Pair& oldest = pairs_[static_cast<std::size_t>(first_)];
    if (count_ >= 2)
        rate_ =
            static_cast<double>(utc_us - oldest.utc_us) / static_cast<double>(device_us - oldest.device_us);
    return restart;
}

}  // namespace maghead::timing
