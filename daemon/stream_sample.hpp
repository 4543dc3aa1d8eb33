#pragma once

// From the core's sample stream to what the estimator is handed: the same in the I/O thread and
// in a replay of raw_t messages (raw_replay.hpp), so that both give the same samples.

#include <cstdint>

#include "config.hpp"
#include "queued_sample.hpp"
#include "xbus/sample_stream.hpp"

namespace maghead::daemon {

/// The device's period when magheadd set its output (then a message without SampleTimeFine can
/// take its time from PacketCounter); unknown otherwise.
xbus::SampleStreamOptions streamOptions(const settings::Config& config);

/// One streamed sample as the estimator gets it, arrived at `arrival_utime` (us since the Unix
/// epoch; also its host_utime until a clock model says when it was taken) and
/// `arrival_steady_ns`. Plain copies: no allocation.
QueuedSample toQueuedSample(const xbus::StreamSample& streamed, std::int64_t arrival_utime,
                            long long arrival_steady_ns);

}  // namespace maghead::daemon
