#include "raw_replay.hpp"

#include <optional>
#include <span>

#include "stream_sample.hpp"
#include "xbus/protocol.hpp"

namespace maghead::daemon {

RawReplay::RawReplay(const settings::Config& config) : stream_(streamOptions(config)) {}

void RawReplay::feed(const maghead::raw_t& raw, const OnSample& on_sample) {
    if (started_ && raw.sequence != next_sequence_)
        missing_messages_ += raw.sequence > next_sequence_ ? raw.sequence - next_sequence_ : 1;
    next_sequence_ = raw.sequence + 1;
    if (!started_ || raw.link_opens != link_opens_) {
        started_ = true;
        link_opens_ = raw.link_opens;
        framer_.reset();
        stream_.onReopen();
        measuring_ = false;
    }
    if (raw.phase == maghead::raw_t::PHASE_MEASURING) measuring_ = true;
    // A capture replayed by the daemon (file:) gave the stream no clock; a live device did.
    const bool from_file = raw.device.rfind("file:", 0) == 0;
    const std::optional<std::int64_t> arrival_us =
        from_file ? std::nullopt : std::optional<std::int64_t>(raw.arrival_steady_us);
    framer_.feed(std::span<const std::uint8_t>(raw.data.data(), raw.data.size()),
                 [&](const xbus::Frame& frame) {
                     if (!measuring_) {
                         if (frame.mid == xbus::mid::kGoToMeasurementAck) measuring_ = true;
                         return;
                     }
                     if (frame.mid != xbus::mid::kMtData2) return;
                     const xbus::StreamSample* streamed = stream_.onMtData2(frame.payload, arrival_us);
                     if (streamed != nullptr)
                         on_sample(toQueuedSample(*streamed, raw.utime, raw.arrival_steady_us * 1000));
                 });
}

}  // namespace maghead::daemon
