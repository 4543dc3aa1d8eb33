#include "raw_publisher.hpp"

#include <algorithm>
#include <cstring>

#include "maghead/raw_t.hpp"

namespace maghead::daemon {
namespace {

// Field offsets in lcm-gen's encoding: fingerprint, utime, arrival_steady_us, sequence,
// link_opens, phase, then the device string.
constexpr std::size_t kUtimeAt = 8;
constexpr std::size_t kSteadyAt = 16;
constexpr std::size_t kSequenceAt = 24;
constexpr std::size_t kLinkOpensAt = 32;
constexpr std::size_t kPhaseAt = 36;
constexpr std::size_t kDeviceAt = 37;

void putBigEndian(std::uint8_t* at, std::uint64_t value, int bytes) {
    for (int i = bytes - 1; i >= 0; --i) {
        at[i] = static_cast<std::uint8_t>(value);
        value >>= 8;
    }
}

}  // namespace

RawPublisher::RawPublisher(lcm::LCM& lcm, std::string channel, const std::string& device)
    : lcm_(lcm), channel_(std::move(channel)) {
    length_at_ = kDeviceAt + 4 + device.size() + 1;
    buffer_.assign(length_at_ + 4 + static_cast<std::size_t>(maghead::raw_t::MAX_CHUNK), 0);
    putBigEndian(buffer_.data(), static_cast<std::uint64_t>(maghead::raw_t::getHash()), 8);
    putBigEndian(buffer_.data() + kDeviceAt, device.size() + 1, 4);
    std::memcpy(buffer_.data() + kDeviceAt + 4, device.data(), device.size());  // its NUL is there
}

bool RawPublisher::publish(std::span<const std::uint8_t> bytes, const RawContext& context) {
    std::uint8_t* out = buffer_.data();
    putBigEndian(out + kUtimeAt, static_cast<std::uint64_t>(context.utime), 8);
    putBigEndian(out + kSteadyAt, static_cast<std::uint64_t>(context.arrival_steady_us), 8);
    putBigEndian(out + kLinkOpensAt, static_cast<std::uint32_t>(context.link_opens), 4);
    out[kPhaseAt] = static_cast<std::uint8_t>(context.phase);
    bool all_sent = true;
    do {
        const std::size_t chunk = std::min(bytes.size(), static_cast<std::size_t>(maghead::raw_t::MAX_CHUNK));
        putBigEndian(out + kSequenceAt, static_cast<std::uint64_t>(sequence_++), 8);
        putBigEndian(out + length_at_, chunk, 4);
        std::memcpy(out + length_at_ + 4, bytes.data(), chunk);
        const auto size = static_cast<unsigned>(length_at_ + 4 + chunk);
        if (lcm_.publish(channel_, out, size) != 0) {
            all_sent = false;
            if (failures_ != nullptr) failures_->fetch_add(1, std::memory_order_relaxed);
        }
        bytes = bytes.subspan(chunk);
    } while (!bytes.empty());
    return all_sent;
}

}  // namespace maghead::daemon
