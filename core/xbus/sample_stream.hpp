#pragma once
// From MTData2 messages to the samples the estimators take: the one policy, after the framer, that
// the daemon, maghead-offline, maghead-dump and the latency floor share.
//
// - Inertial messages become samples; GNSS-only messages only update the position and the
//   velocity, which the next sample carries (once per fix; ImuSample::gnss_velocity_ne).
// - A repeated PacketCounter (a duplicate) and a sample older than the newest (out of order) are
//   dropped and counted: a filter never sees time go backwards.
// - A message without SampleTimeFine gets its time from PacketCounter at the nominal period when
//   that is known; otherwise it is dropped and counted.
// - A discontinuity (the device restarted, the link was down: SampleTracker says so, or the
//   caller reports a reopen) keeps the sample time monotonic and marks the sample with the gap's
//   real length, so that the filters grow their uncertainty by it. The length comes from the
//   caller's arrival clock when it has one, else from valid UtcTime on the samples either side,
//   else from SampleTimeFine's own step when the device's clock ran on (a forward jump). A
//   restart in a file (SampleTimeFine and PacketCounter from 0, no clock, no UTC) has no length:
//   the sample says kUnknownTimeGapUs and the time moves on by one period. A restarted
//   PacketCounter is not counted as lost messages.
// No I/O and no clock of its own; no allocation per message.

#include <array>
#include <cstdint>
#include <optional>
#include <span>

#include "common/imu_sample.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/sample_tracker.hpp"

namespace maghead::xbus {

struct SampleStreamOptions {
    /// The device's output period, us; 0: unknown (then a message without SampleTimeFine is dropped).
    std::int64_t nominal_period_us = 0;
    SampleTrackerOptions tracker;
};

struct StreamSample {
    ImuSample imu;                   ///< device_time_us monotonic; time_gap_us > 0 after a discontinuity
    bool time_from_counter = false;  ///< no SampleTimeFine: the time is PacketCounter x nominal period
    std::optional<std::uint16_t> packet_counter;
    std::uint32_t lost_before = 0;  ///< messages missing before this one (PacketCounter gap; 0 at a restart)
    std::optional<std::uint32_t> status_word;
    std::optional<Reals<4>> quaternion;  ///< the device's own orientation, in its frame
    /// A GNSS position that arrived since the previous sample (lat, lon, deg).
    std::optional<std::array<double, 2>> position;
    std::optional<std::int64_t> utc_us;  ///< the device's valid UtcTime of this sample, us since 1970
};

struct SampleStreamCounters {
    std::uint64_t messages = 0;       ///< MTData2 messages seen
    std::uint64_t samples = 0;        ///< samples delivered
    std::uint64_t decode_errors = 0;  ///< malformed packets, truncated messages
    std::uint64_t duplicates = 0;
    std::uint64_t out_of_order = 0;
    std::uint64_t without_time = 0;  ///< inertial messages dropped for want of a time
    std::uint64_t discontinuities = 0;
    std::uint64_t unknown_gaps = 0;  ///< discontinuities of unknown length (kUnknownTimeGapUs)
    std::uint64_t lost = 0;          ///< from PacketCounter gaps
};

/// A valid UtcTime (flags bit 0x04) as microseconds since 1970-01-01 UTC; nullopt if absent,
/// not valid, or out of range.
std::optional<std::int64_t> utcMicroseconds(const std::optional<UtcTime>& utc);
/// The UtcTime of microseconds since 1970-01-01 UTC (>= 0), with these flags.
UtcTime utcTimeOf(std::int64_t utc_us, std::uint8_t flags);

class SampleStream {
public:
    explicit SampleStream(SampleStreamOptions options = {});

    /// One MTData2 payload that arrived at `arrival_us` (host clock, any epoch; nullopt when the
    /// caller has no clock, as for a file read offline). The sample, or nullptr when the message
    /// gives none. The pointer is valid until the next call.
    const StreamSample* onMtData2(std::span<const std::uint8_t> payload,
                                  std::optional<std::int64_t> arrival_us);

    /// The link was closed and opened again: the next sample is a discontinuity, and the device's
    /// counters may have restarted.
    void onReopen();

    /// Totals over the stream's life, reopens included.
    const SampleStreamCounters& counters() const { return counters_; }

private:
    SampleStreamOptions options_;
    SampleTracker tracker_;
    MtData2 message_;
    StreamSample sample_;
    SampleStreamCounters counters_;
    std::optional<std::array<double, 2>> pending_position_;
    std::optional<Eigen::Vector2d> pending_velocity_;  ///< north, east, m/s
    bool reopened_ = false;
    bool started_ = false;
    std::int64_t offset_us_ = 0;     ///< added to the tracker's time: keeps the output monotonic
    std::int64_t last_time_us_ = 0;  ///< the last sample's output time
    std::optional<std::int64_t> last_arrival_us_;
    std::optional<std::int64_t> last_utc_us_;         ///< the newest sample's valid UTC, us since 1970
    std::int64_t last_utc_output_us_ = 0;             ///< that sample's output time
    std::optional<std::uint32_t> counter_unwrapped_;  ///< for times from PacketCounter
    std::uint16_t last_counter_ = 0;
};

}  // namespace maghead::xbus
