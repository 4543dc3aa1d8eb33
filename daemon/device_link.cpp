#include "device_link.hpp"

#include "usb_latency.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <thread>

#include "maghead/imu_sample_t.hpp"
#include "maghead/raw_t.hpp"
#include "maghead/status_t.hpp"
#include "stream_sample.hpp"
#include "system.hpp"
#include "timing/clock_model.hpp"
#include "timing/utc_mapping.hpp"
#include "xbus/framer.hpp"
#include "xbus/imu_sample.hpp"
#include "xbus/messages.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/protocol.hpp"
#include "xbus/sample_stream.hpp"
#include "xbus/session.hpp"

namespace maghead::daemon {
namespace {

constexpr int kReadTimeoutMs = 100;  // how long a read waits: bounds the reaction to a stop

// Sleeps up to `seconds`, waking early when stopped.
void sleepUnlessStopped(double seconds, const std::atomic<bool>& stop) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (!stop.load() && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

// What the estimator needs from the device, at the configured rates and precision. The device's
// own orientation (the paper's reference), its GNSS position (for the World Magnetic Model), its
// GNSS velocity (the course that learning while driving holds the car's iron against) and UTC
// come along when the product has them; a device without a GNSS ignores those ids.
xbus::OutputConfiguration outputConfiguration(const settings::DeviceConfig& device) {
    const auto precision = static_cast<std::uint16_t>(device.precision);
    const auto rate = static_cast<std::uint16_t>(device.sample_rate_hz);
    const auto mag_rate = static_cast<std::uint16_t>(device.mag_rate_hz);
    constexpr std::uint16_t kGnssRateHz = 4;
    xbus::OutputConfiguration configuration;
    auto add = [&](xbus::DataId id, std::uint16_t format, std::uint16_t rate_hz) {
        configuration.add({static_cast<std::uint16_t>(static_cast<std::uint16_t>(id) | format), rate_hz});
    };
    add(xbus::DataId::PacketCounter, 0, xbus::OutputSetting::kEveryPacket);
    add(xbus::DataId::SampleTimeFine, 0, xbus::OutputSetting::kEveryPacket);
    add(xbus::DataId::StatusWord, 0, xbus::OutputSetting::kEveryPacket);
    add(xbus::DataId::Acceleration, precision, rate);
    add(xbus::DataId::RateOfTurn, precision, rate);
    add(xbus::DataId::MagneticField, precision, mag_rate);
    add(xbus::DataId::Quaternion, precision, rate);  // ENU, as the device's own filter reports it
    if (device.gnss_outputs) {
        add(xbus::DataId::LatLon, precision, kGnssRateHz);
        add(xbus::DataId::VelocityXYZ, precision, kGnssRateHz);  // ENU, as the device reports it by default
        add(xbus::DataId::UtcTime, 0, kGnssRateHz);
    }
    return configuration;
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
          source(makeByteSource(spec, config.device.baud)),
          stream(streamOptions(config)) {}

    std::string run(const std::atomic<bool>& stop, const Deliver& deliver);
    std::string setUp(const std::atomic<bool>& stop, const Deliver& deliver);
    void sendSessionOutput(xbus::DeviceSession& session);
    MeasureEnd measure(const std::atomic<bool>& stop, const Deliver& deliver, std::string& reason);
    void onFrame(const xbus::Frame& frame, const Deliver& deliver, const std::atomic<bool>& stop);
    void publishFramerStats();
    void paceReplay(std::int64_t device_time_us, const std::atomic<bool>& stop);
    void tap(std::size_t bytes, std::int8_t phase) {
        if (on_bytes)
            on_bytes(std::span<const std::uint8_t>(read_buffer.data(), bytes),
                     RawContext{arrival_wall_us, arrival_steady_ns / 1000, link_opens, phase});
    }
    std::int64_t sampleTimeUs(const xbus::StreamSample& streamed, std::size_t wire_size);

    const Config& config;
    DeviceSpec spec;
    bool fast_replay;
    StatusCounters& counters;
    OnIdentified on_identified;
    std::unique_ptr<ByteSource> source;

    xbus::Framer framer;
    xbus::SampleStream stream;  // one policy for duplicates, time-less samples, discontinuities
    timing::ClockModel clock;   // device time to the steady clock, from the arrivals
    timing::UtcMapping utc;     // device time to GNSS UTC, from the device's UtcTime
    const bool stamp_in_utc = config.device.utime_source == settings::UtimeSource::kGnssUtc;
    std::array<std::uint8_t, 4096> read_buffer{};
    long long arrival_steady_ns = 0;  // when the chunk holding the current frame arrived
    long long arrival_wall_us = 0;
    std::string latency_note;  // what was said of the USB adapter's latency timer
    OnBytes on_bytes;
    std::int32_t link_opens = 0;  // successful opens so far: a raw_t's link_opens

    // Replay pacing: device time against the steady clock at the first sample.
    bool pacing_started = false;
    std::int64_t pacing_device_us = 0;
    long long pacing_steady_ns = 0;
};

DeviceLink::DeviceLink(const Config& config, DeviceSpec spec, bool fast_replay, StatusCounters& counters,
                       OnIdentified on_identified)
    : impl_(
          std::make_unique<Impl>(config, std::move(spec), fast_replay, counters, std::move(on_identified))) {}

DeviceLink::~DeviceLink() = default;

std::string DeviceLink::run(const std::atomic<bool>& stop, const Deliver& deliver) {
    return impl_->run(stop, deliver);
}

void DeviceLink::tapBytes(OnBytes on_bytes) {
    impl_->on_bytes = std::move(on_bytes);
}

std::string DeviceLink::Impl::run(const std::atomic<bool>& stop, const Deliver& deliver) {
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
            if (replay) return error;  // a capture that cannot be opened will not appear by waiting
            sleepUnlessStopped(backoff_s, stop);
            backoff_s = std::min(2.0 * backoff_s, config.device.reconnect_max_s);
            continue;
        }
        ++link_opens;
        framer.reset();
        stream.onReopen();
        if (spec.kind == DeviceSpec::Kind::serial || spec.kind == DeviceSpec::Kind::tty) {
            // Said once; after a reconnect only when it changes.
            const std::string said = describe(lowerLatencyTimer(spec.path), config.device.path);
            if (!said.empty() && said != latency_note) spdlog::info("{}", said);
            latency_note = said;
        }
        if (!replay && !config.device.read_only) {
            counters.link_state.store(maghead::status_t::LINK_CONFIGURING);
            if (std::string failure = setUp(stop, deliver); !failure.empty()) {
                if (stop.load()) return {};
                if (failed_opens++ == 0)
                    spdlog::warn("{}: setup failed: {}; retrying with backoff", config.device.path, failure);
                else
                    spdlog::debug("{}: setup failed: {} (attempt {})", config.device.path, failure,
                                  failed_opens);
                source->close();
                sleepUnlessStopped(backoff_s, stop);
                backoff_s = std::min(2.0 * backoff_s, config.device.reconnect_max_s);
                continue;
            }
        }
        if (down_since_ns != 0)
            spdlog::info("{} is back after {:.1f} s", config.device.path,
                         static_cast<double>(steadyTimeNs() - down_since_ns) / 1e9);
        failed_opens = 0;
        backoff_s = config.device.reconnect_min_s;

        counters.link_state.store(maghead::status_t::LINK_MEASURING);
        std::string reason;
        const MeasureEnd end = measure(stop, deliver, reason);
        source->close();
        publishFramerStats();
        if (end == MeasureEnd::end_of_file && counters.frames.load() == 0)
            return "no Xbus frame in the capture " + spec.path + " (is it a raw Xbus byte stream?)";
        if (end == MeasureEnd::stopped || end == MeasureEnd::end_of_file) return {};
        counters.reconnects.fetch_add(1);
        counters.link_state.store(end == MeasureEnd::silent ? maghead::status_t::LINK_SILENT
                                                            : maghead::status_t::LINK_DISCONNECTED);
        spdlog::warn("{}: {}; reopening", config.device.path, reason);
        down_since_ns = steadyTimeNs();
        sleepUnlessStopped(backoff_s, stop);
    }
    return {};
}

void DeviceLink::Impl::sendSessionOutput(xbus::DeviceSession& session) {
    if (session.output().empty()) return;
    source->write(session.output());  // a failed write shows as a timeout, then as a retry
    session.clearOutput();
}

// Runs the core's session state machine on the live link: identify the device, write the output
// configuration if asked, go to measurement. Returns why it failed, empty when measuring.
std::string DeviceLink::Impl::setUp(const std::atomic<bool>& stop, const Deliver& deliver) {
    xbus::SessionOptions options;
    options.reply_timeout_us = static_cast<std::int64_t>(config.device.setup_timeout_s * 1e6);
    options.attempts = config.device.setup_retries;
    options.go_to_config_attempts = std::max(5, config.device.setup_retries);
    if (config.device.configure_output) options.output_configuration = outputConfiguration(config.device);
    xbus::DeviceSession session(options);
    auto nowUs = [] { return steadyTimeNs() / 1000; };
    session.start(nowUs());
    sendSessionOutput(session);
    while (!stop.load() && !session.measuring() && !session.failed()) {
        const ReadOutcome outcome = source->read(read_buffer, 20);
        arrival_steady_ns = steadyTimeNs();
        arrival_wall_us = arrival_steady_ns / 1000 + wallMinusSteadyUs();
        if (outcome.kind == ReadOutcome::Kind::gone) return "the device went away: " + source->lastError();
        if (outcome.kind == ReadOutcome::Kind::data) {
            framer.feed(std::span<const std::uint8_t>(read_buffer.data(), outcome.bytes),
                        [&](const xbus::Frame& frame) {
                            // Samples right behind the GoToMeasurement ack are already measurements.
                            if (session.measuring())
                                onFrame(frame, deliver, stop);
                            else
                                session.onFrame(frame, nowUs());
                        });
            tap(outcome.bytes, maghead::raw_t::PHASE_SETUP);
            publishFramerStats();
        }
        session.onTime(nowUs());
        sendSessionOutput(session);
    }
    if (session.failed()) return session.failure();
    if (!session.measuring()) return "stopped";
    for (const auto& note : session.notes()) spdlog::info("{}: {}", config.device.path, note);
    const auto& identity = session.identity();
    const std::uint64_t device_id = identity.device_id.value_or(0);
    const std::string product = identity.product_code.value_or("");
    const std::string firmware = identity.firmware ? identity.firmware->text() : std::string();
    spdlog::info("{}: {} device {} firmware {}, measuring", config.device.path,
                 product.empty() ? "Xsens" : product, identity.device_id_text, firmware);
    on_identified(device_id, product, firmware);
    return {};
}

DeviceLink::Impl::MeasureEnd DeviceLink::Impl::measure(const std::atomic<bool>& stop, const Deliver& deliver,
                                                       std::string& reason) {
    const long long silence_ns = static_cast<long long>(config.device.silence_timeout_s * 1e9);
    long long last_frame_ns = steadyTimeNs();
    while (!stop.load()) {
        const ReadOutcome outcome = source->read(read_buffer, kReadTimeoutMs);
        arrival_steady_ns = steadyTimeNs();
        arrival_wall_us = arrival_steady_ns / 1000 + wallMinusSteadyUs();
        switch (outcome.kind) {
            case ReadOutcome::Kind::data: {
                const std::uint64_t frames_before = framer.stats().frames;
                framer.feed(std::span<const std::uint8_t>(read_buffer.data(), outcome.bytes),
                            [&](const xbus::Frame& frame) { onFrame(frame, deliver, stop); });
                // After the samples are on their way: the RAW message costs them no latency.
                tap(outcome.bytes, maghead::raw_t::PHASE_MEASURING);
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
    counters.checksum_errors.store(static_cast<std::int64_t>(stats.checksum_errors),
                                   std::memory_order_relaxed);
    counters.bytes_discarded.store(static_cast<std::int64_t>(stats.bytes_discarded),
                                   std::memory_order_relaxed);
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

// The host time at which the sample was taken. The model runs on the steady clock, so that a step
// of the wall clock is not taken for a jump of the device's; its answer is moved onto the wall
// clock by the two clocks' difference at this arrival.
std::int64_t DeviceLink::Impl::sampleTimeUs(const xbus::StreamSample& streamed, std::size_t wire_size) {
    std::int64_t arrival_us = arrival_steady_ns / 1000;
    // On a UART the last byte comes a frame's length after the first (a pty or a bridge: at once).
    if (spec.kind == DeviceSpec::Kind::serial && config.device.baud > 0)
        arrival_us -= static_cast<std::int64_t>(wire_size) * 10 * 1'000'000 / config.device.baud;
    const timing::ClockEstimate estimate =
        clock.update(streamed.imu.device_time_us, arrival_us, streamed.imu.time_gap_us != 0);
    const std::int64_t wall_minus_steady_us = arrival_wall_us - arrival_steady_ns / 1000;
    counters.clock_offset_us.store(clock.offsetUs() + wall_minus_steady_us, std::memory_order_relaxed);
    counters.clock_drift_ppm.store(clock.driftPpm(), std::memory_order_relaxed);
    counters.clock_residual_us.store(clock.envelopeResidualUs(), std::memory_order_relaxed);
    const std::int64_t host_us = estimate.host_us + wall_minus_steady_us - config.device.output_delay_us;

    if (streamed.imu.time_gap_us != 0) utc.reset();
    if (streamed.utc_us) {
        utc.add(streamed.imu.device_time_us, *streamed.utc_us);
        counters.host_minus_gnss_utc_us.store(static_cast<double>(host_us - *streamed.utc_us),
                                              std::memory_order_relaxed);
    }
    const std::optional<std::int64_t> utc_us = utc.utcUs(streamed.imu.device_time_us);
    if (stamp_in_utc && utc_us) return *utc_us;
    return host_us;
}

void DeviceLink::Impl::onFrame(const xbus::Frame& frame, const Deliver& deliver,
                               const std::atomic<bool>& stop) {
    if (frame.mid != xbus::mid::kMtData2) return;
    // A replayed capture's arrival times are the replay's (read at once, or paced by the device's
    // own time), not the outage's: a file gives the stream no clock, as maghead-offline does.
    const bool replay = spec.kind == DeviceSpec::Kind::file;
    const xbus::StreamSample* streamed = stream.onMtData2(
        frame.payload, replay ? std::nullopt : std::optional<std::int64_t>(arrival_steady_ns / 1000));
    counters.decode_errors.store(static_cast<std::int64_t>(stream.counters().decode_errors),
                                 std::memory_order_relaxed);
    if (streamed == nullptr) return;

    QueuedSample sample = toQueuedSample(*streamed, arrival_wall_us, arrival_steady_ns);
    sample.host_utime = replay ? arrival_wall_us : sampleTimeUs(*streamed, frame.wire_size);
    counters.lost_samples.fetch_add(sample.lost_samples, std::memory_order_relaxed);

    if (spec.kind == DeviceSpec::Kind::file) {
        if (!fast_replay) paceReplay(sample.imu.device_time_us, stop);
        // A file is no real-time device: wait for room rather than lose a sample.
        while (!deliver(sample) && !stop.load()) std::this_thread::sleep_for(std::chrono::microseconds(200));
        return;
    }
    // Never wait for the estimator: count the overrun (the status publisher reports it).
    if (!deliver(sample)) counters.queue_overruns.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace maghead::daemon
