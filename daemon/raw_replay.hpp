#pragma once

// The daemon's own path from bytes to samples (the core's framer and sample stream, the I/O
// thread's conversion) run on raw_t messages: in their order they give the live run's samples
// and framing counts. A reopen (link_opens changes) starts the framer and the stream again, as the
// I/O thread did; while the device was being set up, MTData2 frames count only after the
// GoToMeasurement ack, as the session state machine took them.

#include <cstdint>
#include <functional>

#include "config.hpp"
#include "maghead/raw_t.hpp"
#include "queued_sample.hpp"
#include "xbus/framer.hpp"
#include "xbus/sample_stream.hpp"

namespace maghead::daemon {

class RawReplay {
public:
    using OnSample = std::function<void(const QueuedSample&)>;

    explicit RawReplay(const settings::Config& config);

    /// One message, in sequence order.
    void feed(const maghead::raw_t& raw, const OnSample& on_sample);

    const xbus::FramerStats& framerStats() const { return framer_.stats(); }
    const xbus::SampleStreamCounters& streamCounters() const { return stream_.counters(); }
    /// Messages missing between those fed (sequence gaps), and messages fed out of order.
    std::int64_t missingMessages() const { return missing_messages_; }

private:
    xbus::Framer framer_;
    xbus::SampleStream stream_;
    bool started_ = false;
    std::int64_t next_sequence_ = 0;
    std::int32_t link_opens_ = 0;
    bool measuring_ = false;  // in this open, the GoToMeasurement ack has been seen
    std::int64_t missing_messages_ = 0;
};

}  // namespace maghead::daemon
