#include "device_link.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <thread>

#include "maghead/imu_sample_t.hpp"
#include "maghead/status_t.hpp"
#include "system.hpp"
#include "xbus/framer.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/protocol.hpp"

namespace maghead::daemon {
namespace {

constexpr int kReadTimeoutMs = 100;  // how long a read waits: bounds the reaction to a stop

// Sleeps up to `seconds`, waking early when stopped.
void sleepUnlessStopped(double seconds, const std::atomic<bool>& stop) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (!stop.load() && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

std::int8_t lcmFrame(xbus::CoordinateFrame frame) {
    switch (frame) {
        case xbus::CoordinateFrame::Enu: return maghead::imu_sample_t::FRAME_ENU;
        case xbus::CoordinateFrame::Ned: return maghead::imu_sample_t::FRAME_NED;
        case xbus::CoordinateFrame::Nwu: return maghead::imu_sample_t::FRAME_NWU;
    }
    return maghead::imu_sample_t::FRAME_ENU;
}

}  // namespace

struct DeviceLink::Impl {
    enum class MeasureEnd { stopped, gone, silent, end_of_file };

    Impl(const Config& config_in, DeviceSpec spec_in, bool fast_in, StatusCounters& counters_in,
         OnIdentified on_identified_in)
        : config(config_in),
          spec(std::move(spec_in)),
          fast_replay(fast_in),
          counters(counters_in),
          on_identified(std::move(on_identified_in)),
          source(makeByteSource(spec, config.device.baud)) {}

    void run(const std::atomic<bool>& stop, const Deliver& deliver);
    MeasureEnd measure(const std::atomic<bool>& stop, const Deliver& deliver, std::string& reason);
    void onFrame(const xbus::Frame& frame, const Deliver& deliver, const std::atomic<bool>& stop);
    void publishFramerStats();
    void paceReplay(std::int64_t device_time_us, const std::atomic<bool>& stop);

    const Config& config;
    DeviceSpec spec;
    bool fast_replay;
    StatusCounters& counters;
    OnIdentified on_identified;
    std::unique_ptr<ByteSource> source;

    xbus::Framer framer;
    xbus::MtData2 decoded;  // reused for every message: no allocation per frame
    std::array<std::uint8_t, 4096> read_buffer{};
    long long arrival_steady_ns = 0;  // when the chunk holding the current frame arrived
    long long arrival_wall_us = 0;

    // Replay pacing: device time against the steady clock at the first sample.
    bool pacing_started = false;
    std::int64_t pacing_device_us = 0;
    long long pacing_steady_ns = 0;

};

DeviceLink::DeviceLink(const Config& config, DeviceSpec spec, bool fast_replay, StatusCounters& counters,
                       OnIdentified on_identified)
    : impl_(std::make_unique<Impl>(config, std::move(spec), fast_replay, counters, std::move(on_identified))) {}

DeviceLink::~DeviceLink() = default;

void DeviceLink::run(const std::atomic<bool>& stop, const Deliver& deliver) { impl_->run(stop, deliver); }

void DeviceLink::Impl::run(const std::atomic<bool>& stop, const Deliver& deliver) {
    const bool replay = spec.kind == DeviceSpec::Kind::file;
    double backoff_s = config.device.reconnect_min_s;
    int failed_opens = 0;
    long long down_since_ns = 0;
    while (!stop.load()) {
        counters.link_state.store(maghead::status_t::LINK_DISCONNECTED);
        if (std::string error = source->open(); !error.empty()) {
            // One warning per episode; the retries are debug lines.
            if (failed_opens++ == 0)
                spdlog::warn("{}; retrying with backoff up to {} s", error, config.device.reconnect_max_s);
            else
                spdlog::debug("{} (attempt {})", error, failed_opens);
            if (replay) return;  // a capture that cannot be opened will not appear by waiting
            sleepUnlessStopped(backoff_s, stop);
            backoff_s = std::min(2.0 * backoff_s, config.device.reconnect_max_s);
            continue;
        }
        framer.reset();
        if (down_since_ns != 0)
            spdlog::info("{} is back after {:.1f} s", config.device.device,
                         static_cast<double>(steadyTimeNs() - down_since_ns) / 1e9);
        failed_opens = 0;
        backoff_s = config.device.reconnect_min_s;

        counters.link_state.store(maghead::status_t::LINK_MEASURING);
        std::string reason;
        const MeasureEnd end = measure(stop, deliver, reason);
        source->close();
        publishFramerStats();
        if (end == MeasureEnd::stopped || end == MeasureEnd::end_of_file) return;
        counters.reconnects.fetch_add(1);
        counters.link_state.store(end == MeasureEnd::silent ? maghead::status_t::LINK_SILENT
                                                            : maghead::status_t::LINK_DISCONNECTED);
        spdlog::warn("{}: {}; reopening", config.device.device, reason);
        down_since_ns = steadyTimeNs();
        sleepUnlessStopped(backoff_s, stop);
    }
}

DeviceLink::Impl::MeasureEnd DeviceLink::Impl::measure(const std::atomic<bool>& stop, const Deliver& deliver,
                                                       std::string& reason) {
    const long long silence_ns = static_cast<long long>(config.device.silence_timeout_s * 1e9);
    long long last_frame_ns = steadyTimeNs();
    while (!stop.load()) {
        const ReadOutcome outcome = source->read(read_buffer, kReadTimeoutMs);
        arrival_steady_ns = steadyTimeNs();
        arrival_wall_us = wallTimeUs();
        switch (outcome.kind) {
            case ReadOutcome::Kind::data: {
                const std::uint64_t frames_before = framer.stats().frames;
                framer.feed(std::span<const std::uint8_t>(read_buffer.data(), outcome.bytes),
                            [&](const xbus::Frame& frame) { onFrame(frame, deliver, stop); });
                if (framer.stats().frames != frames_before) last_frame_ns = arrival_steady_ns;
                publishFramerStats();
                if (arrival_steady_ns - last_frame_ns > silence_ns) {
                    reason = "only garbage for " + std::to_string(config.device.silence_timeout_s) + " s";
                    return MeasureEnd::silent;
                }
                break;
            }
            case ReadOutcome::Kind::timeout:
                if (arrival_steady_ns - last_frame_ns > silence_ns) {
                    reason = "silent for " + std::to_string(config.device.silence_timeout_s) + " s";
                    return MeasureEnd::silent;
                }
                break;
            case ReadOutcome::Kind::gone:
                reason = source->lastError();
                return MeasureEnd::gone;
            case ReadOutcome::Kind::end:
                framer.finish([&](const xbus::Frame& frame) { onFrame(frame, deliver, stop); });
                return MeasureEnd::end_of_file;
        }
    }
    return MeasureEnd::stopped;
}

void DeviceLink::Impl::publishFramerStats() {
    const auto& stats = framer.stats();
    counters.frames.store(static_cast<std::int64_t>(stats.frames), std::memory_order_relaxed);
    counters.checksum_errors.store(static_cast<std::int64_t>(stats.checksum_errors), std::memory_order_relaxed);
    counters.bytes_discarded.store(static_cast<std::int64_t>(stats.bytes_discarded), std::memory_order_relaxed);
}

void DeviceLink::Impl::paceReplay(std::int64_t device_time_us, const std::atomic<bool>& stop) {
    if (!pacing_started) {
        pacing_started = true;
        pacing_device_us = device_time_us;
        pacing_steady_ns = steadyTimeNs();
        return;
    }
    const long long due_ns = pacing_steady_ns + (device_time_us - pacing_device_us) * 1000;
    while (!stop.load()) {
        const long long wait_ns = due_ns - steadyTimeNs();
        if (wait_ns <= 0) return;
        std::this_thread::sleep_for(std::chrono::nanoseconds(std::min(wait_ns, 50'000'000LL)));
    }
}

void DeviceLink::Impl::onFrame(const xbus::Frame& frame, const Deliver& deliver, const std::atomic<bool>& stop) {
    if (frame.mid != xbus::mid::kMtData2) return;
    xbus::decodeMtData2(frame.payload, decoded);
    if (decoded.malformed_packets > 0 || decoded.truncated)
        counters.decode_errors.fetch_add(decoded.malformed_packets + (decoded.truncated ? 1 : 0),
                                         std::memory_order_relaxed);
    if (!decoded.acceleration && !decoded.rate_of_turn && !decoded.magnetic_field) return;  // e.g. GNSS only

    QueuedSample sample;
    sample.host_utime = arrival_wall_us;
    sample.arrival_steady_ns = arrival_steady_ns;
    // TODO(xbus tracker): unwrapped device time and lost samples from the core's sample tracker.
    if (decoded.packet_counter) sample.packet_counter = *decoded.packet_counter;
    auto copy3 = [](const xbus::Reals<3>& reals, Eigen::Vector3d& out) {
        out = Eigen::Vector3d(reals[0], reals[1], reals[2]);
    };
    if (decoded.acceleration) {
        copy3(*decoded.acceleration, sample.imu.acc);
        sample.imu.has_acc = true;
    }
    if (decoded.rate_of_turn) {
        copy3(*decoded.rate_of_turn, sample.imu.gyr);
        sample.imu.has_gyr = true;
    }
    if (decoded.magnetic_field) {
        copy3(*decoded.magnetic_field, sample.imu.mag);
        sample.imu.has_mag = true;
    }
    if (decoded.status_word) {
        sample.has_status = true;
        sample.status_word = *decoded.status_word;
    }
    if (decoded.quaternion) {
        sample.has_orientation = true;
        for (std::size_t i = 0; i < 4; ++i) sample.device_q[i] = (*decoded.quaternion)[i];
        sample.device_frame = lcmFrame(decoded.quaternion->frame);
    }
    if (decoded.lat_lon) {
        sample.has_position = true;
        sample.latitude_deg = (*decoded.lat_lon)[0];
        sample.longitude_deg = (*decoded.lat_lon)[1];
    }
    counters.lost_samples.fetch_add(sample.lost_samples, std::memory_order_relaxed);

    if (spec.kind == DeviceSpec::Kind::file) {
        if (!fast_replay && sample.has_device_time) paceReplay(sample.imu.device_time_us, stop);
        // A file is no real-time device: wait for room rather than lose a sample.
        while (!deliver(sample) && !stop.load()) std::this_thread::sleep_for(std::chrono::microseconds(200));
        return;
    }
    // Never wait for the estimator: count the overrun (the status publisher reports it).
    if (!deliver(sample)) counters.queue_overruns.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace maghead::daemon
