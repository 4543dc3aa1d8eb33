#pragma once
// Device time to host time, from arrival stamps: a sample can arrive late (a USB adapter's
// latency timer, the kernel, the scheduler), never early. So the earliest arrivals are the
// truth: the model keeps, per block of device time, the sample that arrived earliest against
// the current line, and fits the line host = a + s * device under all of them (the lower convex
// hull's support line at the window's middle, which minimises the total distance of the points
// above it). A burst only adds late points, which the fit never touches. s gives the drift of
// the device's crystal against the host's. The host time it gives is that of the earliest
// arrival the link allows: what the transport adds at its fastest and the device's own output
// delay are constants the caller subtracts.
//
// I/O-free, no clock of its own, no allocation: the caller hands it both times.

#include <array>
#include <cstdint>

namespace maghead::timing {

struct ClockModelParams {
    /// us of device time per block: each block keeps its earliest arrival. Default 1000000
    std::int64_t block_us = 1'000'000;
    /// Blocks in the window the line is fitted over (at most ClockModel::kMaxBlocks). A link that
    /// delivers in bursts on its own timer (an FTDI adapter's 16 ms) shows its fastest latency
    /// only at the bottoms of a sawtooth whose period is the beat of the two clocks (40 s at
    /// 100 Hz and 50 ppm), and that fastest latency itself wanders with the host's load by tens
    /// of us from one bottom to the next. The drift's error is that wander over the distance
    /// between the two bottoms the line rests on, carried to the newest sample: a longer window
    /// holds more bottoms, the hull rests on the lowest of them, further apart; too long a window
    /// would bend with the crystal's own slow wander. 256 s holds six bottoms at 50 ppm and two
    /// at 16 ppm, below which a burst link's drift cannot be told from its sawtooth.
    /// Default 256
    int window_blocks = 256;
    /// ppm: the fitted drift is held within this (a crystal is within 100 ppm). Default 500
    double max_drift_ppm = 500.0;
    /// us: an arrival this much earlier than the line can only be a jump of either clock (a
    /// host clock step, an unreported device restart): the model starts again. Default 100000
    std::int64_t restart_early_us = 100'000;
};

/// The model's view after a sample.
struct ClockEstimate {
    std::int64_t host_us = 0;  ///< host time of the sample: the line at its device time, us
    double residual_us = 0.0;  ///< arrival minus host_us (>= 0): the latency above the envelope
};

class ClockModel {
public:
    static constexpr int kMaxBlocks = 256;

    explicit ClockModel(const ClockModelParams& params = {});

    /// One sample: its device time (monotonic within a session) and when it arrived, both us.
    /// `discontinuity`: the device session changed (a reopen, a restart, a gap): start again.
    ClockEstimate update(std::int64_t device_us, std::int64_t arrival_us, bool discontinuity = false);

    /// Host time of a device time, us (the current line); the device time itself before any sample.
    std::int64_t hostTimeUs(std::int64_t device_us) const;

    /// Device clock against the host's, ppm: > 0 when the device's clock runs fast.
    double driftPpm() const;
    /// Host time minus device time at the newest sample, us.
    std::int64_t offsetUs() const;
    /// RMS distance of the blocks' earliest arrivals above the line, us: how well one straight
    /// line fits the envelope (0 with fewer than three blocks).
    double envelopeResidualUs() const { return envelope_residual_us_; }
    /// The drift is fitted (at least two blocks are closed).
    bool converged() const { return closed_count_ >= 2; }
    std::uint64_t restarts() const { return restarts_; }
    /// Samples since the last (re)start.
    std::uint64_t samples() const { return samples_; }

    void reset();
    const ClockModelParams& params() const { return params_; }

private:
    struct Point {
        double x = 0.0;  ///< device time since the session's first sample, us
        double y = 0.0;  ///< arrival since the session's first sample, us
    };
    void closeBlock();
    void fit();

    ClockModelParams params_;
    bool started_ = false;
    std::int64_t device_origin_us_ = 0;
    std::int64_t host_origin_us_ = 0;
    std::array<Point, kMaxBlocks> blocks_{};  ///< a ring of the closed blocks' earliest arrivals
    int closed_count_ = 0;                    ///< closed blocks in the ring
    int oldest_ = 0;                          ///< the ring's oldest index
    Point current_{};                         ///< the open block's earliest arrival so far
    double current_block_start_x_ = 0.0;
    std::array<Point, kMaxBlocks + 1> hull_{};  ///< scratch: the lower hull
    double slope_ = 1.0;                        ///< host us per device us
    double intercept_ = 0.0;                    ///< host time at x = 0, us since host_origin_us_
    double closed_intercept_ = 0.0;             ///< the same, under the closed blocks only
    double last_x_ = 0.0;
    double envelope_residual_us_ = 0.0;
    std::uint64_t restarts_ = 0;
    std::uint64_t samples_ = 0;
};

}  // namespace maghead::timing
