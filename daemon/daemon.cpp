#include "daemon.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>

#include "calibration_store.hpp"
#include "common/angles.hpp"
#include "device_link.hpp"
#include "estimator_pipeline.hpp"
#include "latency_stats.hpp"
#include "lcm_channel_filter.hpp"
#include "lcm_codec.hpp"
#include "lcm_publisher.hpp"
#include "maghead/applied_t.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/command_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/status_t.hpp"
#include "raw_publisher.hpp"
#include "system.hpp"
#include "wire.hpp"

namespace maghead::daemon {
namespace {

constexpr long long kNsPerSecond = 1'000'000'000LL;

// A command's argument as it may appear in a log line or a reply: printable ASCII, at most 80
// characters, the rest elided.
std::string printable(const std::string& text) {
    constexpr std::size_t kMaxShown = 80;
    std::string shown;
    for (const char c : text.substr(0, kMaxShown)) shown += (c >= 0x20 && c < 0x7f) ? c : '?';
    if (text.size() > kMaxShown) shown += "...";
    return shown;
}

// Whether two paths name the same file: the same absolute, normalised path (the file need not exist).
bool sameFile(const std::string& a, const std::string& b) {
    std::error_code error;
    const auto absolute_a = std::filesystem::absolute(a, error).lexically_normal();
    if (error) return false;
    const auto absolute_b = std::filesystem::absolute(b, error).lexically_normal();
    return !error && absolute_a == absolute_b;
}

}  // namespace

Daemon::Daemon(Config config, RunOptions run_options)
    : config_(std::move(config)), run_options_(std::move(run_options)), lcm_(config_.lcm.url) {
    parseDeviceSpec(config_.device.path, device_);  // validated before we get here
    // A replay (file:, lcm:) keeps nothing it learnt: it runs a drive again, and the calibration
    // file is the live device's.
    Config pipeline_config = config_;
    pipeline_config.calibration.save_learnt = config_.calibration.save_learnt && identifiesItself();
    pipeline_ = std::make_unique<EstimatorPipeline>(pipeline_config);
    if (device_.kind != DeviceSpec::Kind::lcm)
        link_ = std::make_unique<DeviceLink>(
            config_, device_, run_options_.fast_replay, counters_,
            [this](std::uint64_t device_id, const std::string& product, const std::string& firmware) {
                const std::uint64_t assumed = run_options_.assumed_device_id;
                if (device_id != 0 && assumed != 0 && device_id != assumed)
                    spdlog::warn(
                        "the device says it is {}, not {} as --device-id said: taking the device's word",
                        settings::formatDeviceId(device_id), settings::formatDeviceId(assumed));
                std::lock_guard lock(identity_mutex_);
                product_code_ = product;
                firmware_ = firmware;
                counters_.device_id.store(device_id != 0 ? device_id : assumed);
            });
    counters_.device_id.store(run_options_.assumed_device_id);
    // A device named on the command line is known before the first sample: its calibration is
    // applied before that (here, before any thread runs), so that a fast replay is calibrated
    // from its start.
    if (const std::uint64_t id = run_options_.assumed_device_id;
        id != 0 && config_.calibration.load_at_start) {
        applyCalibrationLookup(id, settings::findCalibration(config_.calibration.file, id));
        preloaded_device_ = id;
    }
    if (!run_options_.command_key.empty())
        authenticator_.emplace(run_options_.command_key, config_.lcm.channel_prefix + "COMMAND",
                               static_cast<std::int64_t>(config_.lcm.command_max_age_s * 1e6));
    if (run_options_.calibrate_at_start) postCommand({maghead::command_t::CMD_START_CALIBRATION, {}});
    publish_raw_.store(config_.lcm.publish_raw);
}

Daemon::~Daemon() {
    stop_.store(true);
    stopConsumer();
    for (auto& thread : threads_)
        if (thread.joinable()) thread.join();
}

int Daemon::run() {
    if (!lcm_.good()) {
        spdlog::error("cannot start LCM with '{}' (check the URL and multicast routing; see the README)",
                      config_.lcm.url);
        return 1;
    }
    if (config_.realtime.lock_memory) {
        if (const std::string refused = lockMemory(); !refused.empty())
            spdlog::warn("realtime.lock_memory: the system refused: {}; running without", refused);
    }
    const std::string command_channel = config_.lcm.channel_prefix + "COMMAND";
    if (device_.kind == DeviceSpec::Kind::lcm) {
        lcm_.subscribe(command_channel, &Daemon::onCommand, this);
        lcm_.subscribe(device_.path, &Daemon::onLcmSample, this);
        spdlog::info("reading imu_sample_t from LCM channel {}", device_.path);
        if (config_.lcm.commands_from == settings::CommandSenders::kThisHost && !authenticator_)
            spdlog::warn(
                "with an lcm: input no kernel filter is attached: commands from any host are taken (set "
                "lcm.command_key_file to take only signed ones)");
    } else {
        subscribeCommandsOnly(command_channel);
    }
    startWorkers();

    while (!estimator_done_.load()) {
        const int signal = waitForSignal(100);
        if (signal == SIGINT || signal == SIGTERM) {
            spdlog::info("{}: stopping", signal == SIGINT ? "SIGINT" : "SIGTERM");
            break;
        }
        if (signal == SIGUSR1 || signal == SIGUSR2) {
            spdlog::info("{}: ignored (magheadd takes SIGHUP to reload, SIGINT or SIGTERM to stop)",
                         signal == SIGUSR1 ? "SIGUSR1" : "SIGUSR2");
        }
        if (signal == SIGHUP) {
            spdlog::info("SIGHUP: reloading the calibration");
            postCommand({maghead::command_t::CMD_RELOAD_CONFIG, {}});
        }
    }
    stop_.store(true);
    stopConsumer();
    for (auto& thread : threads_) thread.join();
    threads_.clear();
    {
        // The LCM thread may have ended before the estimator asked for its last save.
        LcmPublisher publisher(lcm_, config_.lcm.channel_prefix);
        serveFileWork(publisher);
    }
    spdlog::info(
        "stopped: {} frames, {} samples estimated, {} checksum errors, {} bytes discarded, {} lost samples, "
        "{} queue overruns, {} reconnects",
        counters_.frames.load(), counters_.samples.load(), counters_.checksum_errors.load(),
        counters_.bytes_discarded.load(), counters_.lost_samples.load(), counters_.queue_overruns.load(),
        counters_.reconnects.load());
    return input_failure_.empty() ? 0 : 1;  // the I/O thread that wrote it has been joined
}

void Daemon::subscribeCommandsOnly(const std::string& channel) {
    const auto port = lcmMulticastPort(config_.lcm.url);
    const std::vector<int> before = port ? udpSocketsBoundTo(*port) : std::vector<int>{};
    lcm_.subscribe(channel, &Daemon::onCommand, this);
    if (!port) return;  // not UDP multicast: nothing loops back
    std::vector<int> created;
    for (int fd : udpSocketsBoundTo(*port))
        if (std::find(before.begin(), before.end(), fd) == before.end()) created.push_back(fd);
    if (created.size() != 1) {
        if (config_.lcm.commands_from == settings::CommandSenders::kThisHost)
            spdlog::warn("LCM's receive socket not identified: commands from any host are taken");
        spdlog::debug(
            "LCM's receive socket on port {} not identified: every message on the bus reaches magheadd",
            *port);
        return;
    }
    const bool this_host = config_.lcm.commands_from == settings::CommandSenders::kThisHost;
    const std::vector<std::uint32_t> allowed =
        this_host ? localIpv4Addresses() : std::vector<std::uint32_t>{};
    if (this_host && allowed.empty()) {
        spdlog::warn(
            "lcm.commands_from: this_host, but this host's addresses are unknown: commands from any host "
            "are taken");
    }
    if (const std::string error = attachLcmChannelFilter(created.front(), channel, allowed); !error.empty()) {
        spdlog::warn(
            "LCM socket filter for {}: {}; every message on the bus reaches magheadd, and commands "
            "from any host are taken",
            channel, error);
        return;
    }
    if (this_host) spdlog::debug("commands are taken only from this host's {} addresses", allowed.size());
    commands_filtered_ = true;
    spdlog::debug("LCM receive socket (port {}) filtered in the kernel: only {} reaches magheadd", *port,
                  channel);
}

void Daemon::startWorkers() {
    if (link_) threads_.emplace_back([this] { ioThread(); });
    threads_.emplace_back([this] { estimatorThread(); });
    threads_.emplace_back([this] { lcmThread(); });
    threads_.emplace_back([this] { statusThread(); });
}

void Daemon::ioThread() {
    nameThisThread("maghead-io");
    if (config_.realtime.priority > 0) {
        if (const std::string refused = setRealtimePriority(config_.realtime.priority); !refused.empty())
            spdlog::warn("realtime.priority: the system refused SCHED_FIFO for the I/O thread: {}", refused);
    }
    RawPublisher raw_publisher(lcm_, config_.lcm.channel_prefix + "RAW", config_.device.path);
    raw_publisher.countFailuresIn(counters_.publish_failures);
    link_->tapBytes([&](std::span<const std::uint8_t> bytes, const RawContext& context) {
        if (publish_raw_.load(std::memory_order_relaxed)) (void)raw_publisher.publish(bytes, context);
    });
    std::string failure =
        link_->run(stop_, [this](const QueuedSample& sample) { return queue_.tryPush(sample); });
    if (!failure.empty()) {
        spdlog::error("{}", failure);
        input_failure_ = std::move(failure);
    } else if (!stop_.load()) {
        spdlog::info("end of {}: finishing", config_.device.path);
    }
    stopConsumer();
}

void Daemon::estimatorThread() {
    nameThisThread("maghead-est");
    if (config_.realtime.priority > 0) {
        if (const std::string refused = setRealtimePriority(config_.realtime.priority); !refused.empty())
            spdlog::warn("realtime.priority: the system refused SCHED_FIFO for the estimator: {}", refused);
    }
    LcmPublisher publisher(lcm_, config_.lcm.channel_prefix);
    publisher.countFailuresIn(counters_.publish_failures);
    const std::string imu_channel = publisher.channel("IMU");
    const std::string heading_channel = publisher.channel("HEADING");
    const std::string calibration_channel = publisher.channel("CALIBRATION");

    // Loaded at start; then on SIGHUP or CMD_RELOAD_CONFIG, and whenever the device id changes. The
    // file is read on the LCM thread (never here, which may run SCHED_FIFO); the lookup comes back
    // as a kApplyCalibration command.
    std::optional<std::uint64_t> calibrated_device = preloaded_device_;
    if (preloaded_device_) pipeline_->setDeviceId(*preloaded_device_);  // what its results are saved under
    // Returns whether the file was asked.
    auto requestCalibration = [&](std::uint64_t device_id) {
        calibrated_device = device_id;
        if (!config_.calibration.load_at_start) return false;
        if (device_id == 0 && identifiesItself()) return false;  // its id comes with the identification
        if (device_id == 0) {
            // An lcm: replay names its device with its first message; a capture never does.
            if (device_.kind != DeviceSpec::Kind::file) return false;
            spdlog::warn("{} names no device: running uncalibrated (--device-id says which device it is)",
                         config_.device.path);
            return false;
        }
        requestFileWork({FileWork::Kind::load, device_id, {}, {}});
        return true;
    };
    // A new device's first samples wait in the ring for its lookup, so that none is estimated
    // without the calibration the file holds for it (the field and the heading would start from
    // the uncalibrated data, and carry that error long after).
    std::optional<std::uint64_t> awaiting_lookup;
    // What the commands changed in the estimator, published on APPLIED stamped with the sample
    // they came before (the next one processed), so that maghead-replay does it at the same place.
    struct Applied {
        std::int8_t action = 0;
        std::string argument;
    };
    std::vector<Applied> applied;
    applied.reserve(16);
    const std::string applied_channel = publisher.channel("APPLIED");
    maghead::applied_t applied_msg{};
    auto applyLookup = [&](PendingCommand& command) {
        if (command.device_id != calibrated_device) return;  // for a device that is gone
        if (command.device_id == awaiting_lookup) awaiting_lookup.reset();
        applyCalibrationLookup(command.device_id, command.lookup);
        if (command.lookup.record)
            applied.push_back({maghead::applied_t::ACTION_APPLY_CALIBRATION, std::move(command.argument)});
    };

    HeadingReport heading_report;
    CalibrationReport calibration_report;
    maghead::imu_sample_t imu_msg{};
    maghead::heading_t heading_msg{};
    maghead::calibration_t calibration_msg{};

    // Saving the result (on success, or by CMD_SAVE_CALIBRATION) is done on the LCM thread and
    // answered on CALIBRATION there: the last report again, its message saying where it was saved
    // or why it was not.
    auto requestSave = [&](std::uint64_t device_id) {
        maghead::calibration_t reply = calibration_msg;
        reply.device_id = static_cast<std::int64_t>(device_id);
        requestFileWork({FileWork::Kind::save, device_id, pipeline_->calibrationResult(), std::move(reply)});
    };
    // A command is answered on CALIBRATION: the last report again, with the answer as its message
    // (and a state, when the answer changes it).
    auto answer = [&](std::uint64_t device_id, std::string message, std::optional<std::int8_t> state = {},
                      std::int64_t refused_command_utime = 0) {
        maghead::calibration_t reply = calibration_msg;
        reply.message = std::move(message);
        reply.refused_command_utime = refused_command_utime;
        if (state) reply.state = *state;
        reply.utime = wallTimeUs();
        reply.device_id = static_cast<std::int64_t>(device_id);
        publisher.publish(calibration_channel, reply);
    };
    // A refused command is answered, counted, and logged at most once per interval.
    auto refuse = [&](std::uint64_t device_id, const PendingCommand& refused, const std::string& reason) {
        counters_.commands_refused.fetch_add(1, std::memory_order_relaxed);
        std::int64_t held_back = 0;
        if (refused_log_.admit(steadyTimeNs(), held_back))
            spdlog::warn("{} ({} more refused since the last report)", reason, held_back);
        answer(device_id, reason, {}, refused.utime);
    };
    LatencyStats latency;
    long long period_start_ns = steadyTimeNs();
    std::int64_t sample_index = 0;
    QueuedSample sample;
    PendingCommand command;

    // Commands are taken as they come, also while no sample does (a device unplugged).
    auto wake_for = [this] {
        return consumer_stop_.load(std::memory_order_acquire) ||
               has_commands_.load(std::memory_order_acquire);
    };
    auto takeCommands = [&](std::uint64_t device_id) {
        while (has_commands_.load(std::memory_order_acquire) && takeCommand(command)) {
            switch (command.command) {
                case maghead::command_t::CMD_START_CALIBRATION:
                    if (command.argument == kVehicleProcedure) {
                        spdlog::info("calibration started ({})", kVehicleProcedure);
                        pipeline_->startVehicleCalibration();
                        applied.push_back({maghead::applied_t::ACTION_START_CALIBRATION, kVehicleProcedure});
                        break;
                    }
                    if (!command.argument.empty() && command.argument != kThreeAxisProcedure) {
                        refuse(device_id, command,
                               "CMD_START_CALIBRATION refused: unknown procedure '" +
                                   printable(command.argument) + "' (magheadd has \"" + kThreeAxisProcedure +
                                   "\" and \"" + kVehicleProcedure + "\")");
                        break;
                    }
                    spdlog::info("calibration started ({})", kThreeAxisProcedure);
                    pipeline_->startCalibration();
                    applied.push_back({maghead::applied_t::ACTION_START_CALIBRATION, kThreeAxisProcedure});
                    break;
                case maghead::command_t::CMD_ABORT_CALIBRATION: {
                    const bool aborted = pipeline_->abortCalibration();
                    if (aborted) applied.push_back({maghead::applied_t::ACTION_ABORT_CALIBRATION, {}});
                    const char* words =
                        aborted ? "calibration aborted: the heading goes on with the calibration in use"
                                : "no calibration is running: nothing to abort";
                    spdlog::info("{}", words);
                    answer(
                        device_id, words,
                        aborted ? maghead::calibration_t::STATE_ABORTED : maghead::calibration_t::STATE_IDLE);
                    break;
                }
                case maghead::command_t::CMD_SAVE_CALIBRATION:
                    // Whoever is on the bus must not choose where magheadd writes: only its own file.
                    if (!command.argument.empty() && !sameFile(command.argument, config_.calibration.file)) {
                        refuse(device_id, command,
                               "CMD_SAVE_CALIBRATION refused: magheadd saves only to its configured "
                               "calibration file " +
                                   config_.calibration.file + ", not to '" + printable(command.argument) +
                                   "'");
                        break;
                    }
                    requestSave(device_id);
                    break;
                case maghead::command_t::CMD_RESET_FILTER:
                    pipeline_->resetFilter();
                    applied.push_back({maghead::applied_t::ACTION_RESET_FILTER, {}});
                    spdlog::info("heading filter reset");
                    break;
                case maghead::command_t::CMD_RELOAD_CONFIG:
                    requestCalibration(device_id);
                    break;
                case maghead::command_t::CMD_PUBLISH_RAW:
                    if (command.argument != "on" && command.argument != "off") {
                        refuse(device_id, command,
                               "CMD_PUBLISH_RAW refused: the argument is \"on\" or \"off\", not '" +
                                   printable(command.argument) + "'");
                        break;
                    }
                    if (!link_) {
                        refuse(device_id, command,
                               "CMD_PUBLISH_RAW refused: an lcm: input has no bytes to publish");
                        break;
                    }
                    publish_raw_.store(command.argument == "on");
                    spdlog::info("{}RAW: the device's bytes {}", config_.lcm.channel_prefix,
                                 command.argument == "on" ? "published" : "no longer published");
                    break;
                case kApplyCalibration:
                    applyLookup(command);
                    break;
                case kRefuseCommand:
                    refuse(device_id, command, command.argument);
                    break;
                default:
                    refuse(device_id, command,
                           "command " + std::to_string(command.command) + " refused: unknown command");
            }
        }
    };
    for (;;) {
        const bool got_sample = queue_.waitPop(sample, wake_for);
        const std::uint64_t device_id = counters_.device_id.load(std::memory_order_relaxed);
        if (calibrated_device != device_id) {
            pipeline_->setDeviceId(device_id);
            if (requestCalibration(device_id)) awaiting_lookup = device_id;
        }
        takeCommands(device_id);
        if (got_sample && awaiting_lookup) {
            // Bounded: at most kLookupHold, and never more than half the ring's samples held.
            const long long hold_until_ns = steadyTimeNs() + kLookupHold.count();
            while (awaiting_lookup && steadyTimeNs() < hold_until_ns && queue_.size() < kQueueCapacity / 2 &&
                   !consumer_stop_.load(std::memory_order_acquire)) {
                std::this_thread::sleep_for(kLookupPollInterval);
                takeCommands(device_id);
            }
            if (awaiting_lookup) {
                spdlog::warn(
                    "no answer from {} for device {} in time: estimating uncalibrated until it comes",
                    config_.calibration.file, settings::formatDeviceId(*awaiting_lookup));
                awaiting_lookup.reset();
            }
        }
        if (!got_sample) {
            // Stopped (or the replayed input ended) with nothing left in the ring, or woken for a command.
            if (consumer_stop_.load(std::memory_order_acquire)) break;
            continue;
        }
        for (Applied& change : applied) {
            applied_msg.utime = sample.host_utime;
            applied_msg.device_time_us = sample.imu.device_time_us;
            applied_msg.device_id = static_cast<std::int64_t>(device_id);
            applied_msg.action = change.action;
            applied_msg.argument = std::move(change.argument);
            publisher.publish(applied_channel, applied_msg);
        }
        applied.clear();

        if (config_.lcm.publish_imu) {
            toMessage(sample, device_id, imu_msg);
            publisher.publish(imu_channel, imu_msg);
        }
        const EstimatorPipeline::Step step = pipeline_->process(sample, heading_report, calibration_report);
        if (step.heading) {
            counters_.calibrated.store(heading_report.calibrated, std::memory_order_relaxed);
            counters_.calibration_heading_std_deg.store(step.calibration_heading_std_deg,
                                                        std::memory_order_relaxed);
            counters_.gyro_only_since_us.store(heading_report.gyro_only_since_us, std::memory_order_relaxed);
            counters_.gyro_only_reason.store(heading_report.gyro_only_reason, std::memory_order_relaxed);
            counters_.gyro_only.store(heading_report.gyro_only, std::memory_order_relaxed);
            const estimation::VehicleLearningEstimate& learnt = heading_report.learning;
            counters_.learning.store(learnt.running, std::memory_order_relaxed);
            counters_.learning_applied.store(heading_report.learning_applied, std::memory_order_relaxed);
            counters_.learning_heading_std_deg.store(radToDeg(learnt.predicted_heading_std),
                                                     std::memory_order_relaxed);
            counters_.course_observations.store(learnt.course_updates, std::memory_order_relaxed);
            counters_.misalignment_deg.store(radToDeg(learnt.misalignment), std::memory_order_relaxed);
            counters_.misalignment_std_deg.store(radToDeg(learnt.misalignment_std),
                                                 std::memory_order_relaxed);
            counters_.misalignment_applied.store(heading_report.misalignment_applied,
                                                 std::memory_order_relaxed);
        }
        if (step.heading && sample_index % config_.estimator.heading_decimation == 0) {
            toMessage(heading_report, heading_msg);
            heading_msg.device_id = device_id;
            publisher.publish(heading_channel, heading_msg);
        }
        ++sample_index;
        if (step.calibration) {
            toMessage(calibration_report, calibration_msg);
            calibration_msg.device_id = device_id;
            publisher.publish(calibration_channel, calibration_msg);
        }
        if (step.calibration_succeeded && config_.calibration.save_on_success) requestSave(device_id);
        if (step.learnt_to_save)
            requestFileWork({FileWork::Kind::save_learnt, device_id, pipeline_->learntRecord(), {}});

        const long long now_ns = steadyTimeNs();
        last_sample_ns_.store(now_ns, std::memory_order_relaxed);
        latency.add(static_cast<double>(now_ns - sample.arrival_steady_ns) / 1e3);
        counters_.samples.fetch_add(1, std::memory_order_relaxed);
        if (now_ns - period_start_ns >= kNsPerSecond) {
            const auto figures = latency.closePeriod();
            counters_.latency_p50_us.store(figures.p50_us, std::memory_order_relaxed);
            counters_.latency_p99_us.store(figures.p99_us, std::memory_order_relaxed);
            counters_.latency_max_us.store(figures.max_us, std::memory_order_relaxed);
            period_start_ns = now_ns;
        }
    }
    // What the drive taught of the car's iron, for the next start (served once the threads end).
    if (auto learnt = pipeline_->finalLearntRecord(wallTimeUs()))
        requestFileWork({FileWork::Kind::save_learnt, learnt->device_id, std::move(learnt), {}});
    estimator_done_.store(true);
}

void Daemon::lcmThread() {
    nameThisThread("maghead-lcm");
    LcmPublisher publisher(lcm_, config_.lcm.channel_prefix);
    publisher.countFailuresIn(counters_.publish_failures);
    // Each message that reaches us is for us (a sample from lcm:, or a command through the
    // kernel filter): take each at once. Without the filter the socket also gets every message
    // this daemon publishes (LCM loops them back to local subscribers), and waking for each would
    // cost more than estimating it: then wake at a fixed pace and take what has arrived.
    const bool take_each = device_.kind == DeviceSpec::Kind::lcm || commands_filtered_;
    while (!stop_.load() && !estimator_done_.load()) {
        if (take_each) {
            lcm_.handleTimeout(100);
        } else {
            std::this_thread::sleep_for(kCommandPollInterval);
            while (lcm_.handleTimeout(0) > 0) {
            }
        }
        serveFileWork(publisher);
        const long long now_ns = steadyTimeNs();
        const long long last_sample_ns = last_sample_ns_.load(std::memory_order_relaxed);
        if (run_options_.exit_when_idle_s > 0.0 && last_sample_ns != 0 &&
            static_cast<double>(now_ns - last_sample_ns) / 1e9 > run_options_.exit_when_idle_s) {
            spdlog::info("no sample on {} for {:.1f} s: the {} has ended", device_.path,
                         run_options_.exit_when_idle_s,
                         device_.kind == DeviceSpec::Kind::lcm ? "replay" : "stream");
            stopConsumer();  // the estimator drains the ring and finishes; run() then returns 0
            break;
        }
    }
    serveFileWork(publisher);  // a save asked for at the end still happens
}

void Daemon::statusThread() {
    nameThisThread("maghead-status");
    last_status_ns_ = steadyTimeNs();
    while (!stop_.load() && !estimator_done_.load()) {
        std::this_thread::sleep_for(kStatusPollInterval);
        if (steadyTimeNs() - last_status_ns_ >= kNsPerSecond) publishStatus();
    }
    publishStatus();  // the final totals
}

bool Daemon::identifiesItself() const {
    return device_.kind == DeviceSpec::Kind::serial || device_.kind == DeviceSpec::Kind::tty ||
           device_.kind == DeviceSpec::Kind::tcp;
}

void Daemon::requestFileWork(FileWork work) {
    std::lock_guard lock(file_work_mutex_);
    file_work_.push_back(std::move(work));
}

void Daemon::applyCalibrationLookup(std::uint64_t device_id, const settings::CalibrationLookup& lookup) {
    if (lookup.record) {
        pipeline_->applyCalibration(*lookup.record);
        spdlog::info("calibration for device {} loaded from {}{}", settings::formatDeviceId(device_id),
                     config_.calibration.file,
                     lookup.record->vehicle.valid ? " (with a vehicle calibration)" : "");
        // The estimator drops a vehicle calibration made under another mounting; say why.
        if (const std::string stale =
                settings::checkVehicleMounting(*lookup.record, config_.mounting.rotation_body_from_sensor);
            !stale.empty())
            spdlog::warn("{}", stale);
    } else if (pipeline_->calibrated()) {
        spdlog::warn("{}: keeping the calibration in use", lookup.reason);
    } else {
        spdlog::warn("{}: running uncalibrated", lookup.reason);
    }
}

void Daemon::serveFileWork(LcmPublisher& publisher) {
    std::vector<FileWork> work;
    {
        std::lock_guard lock(file_work_mutex_);
        work.swap(file_work_);
    }
    for (FileWork& item : work) {
        if (item.kind == FileWork::Kind::load) {
            PendingCommand apply{kApplyCalibration, {}};
            apply.device_id = item.device_id;
            apply.lookup = settings::findCalibration(config_.calibration.file, item.device_id);
            // What the estimator thread publishes on APPLIED once it has applied it.
            if (apply.lookup.record) apply.argument = settings::formatCalibrationFile(*apply.lookup.record);
            postCommand(std::move(apply));
            continue;
        }
        if (item.kind == FileWork::Kind::save_learnt) {
            saveLearnt(*item.result);
            continue;
        }
        maghead::calibration_t& reply = item.reply;
        bool saved = false;
        if (!item.result) {
            reply.state = maghead::calibration_t::STATE_IDLE;
            reply.message = "nothing to save: no calibration has succeeded since magheadd started";
        } else if (const std::string error =
                       settings::saveCalibration(config_.calibration.file, *item.result);
                   !error.empty()) {
            reply.message = "not saved: " + error;
        } else {
            reply.message = "calibration of device " + settings::formatDeviceId(item.result->device_id) +
                            " saved to " + config_.calibration.file;
            saved = true;
        }
        if (saved)
            spdlog::info("{}", reply.message);
        else
            spdlog::error("{}", reply.message);
        reply.utime = wallTimeUs();
        publisher.publish(publisher.channel("CALIBRATION"), reply);
    }
}

void Daemon::saveLearnt(const settings::CalibrationRecord& record) {
    const std::string device = settings::formatDeviceId(record.device_id);
    if (const std::string error = settings::saveCalibration(config_.calibration.file, record);
        !error.empty()) {
        spdlog::error("the vehicle correction learnt for device {} was not kept: {}", device, error);
        return;
    }
    spdlog::info("vehicle correction learnt for device {} (predicted heading error {:.2f} deg) kept in {}",
                 device, radToDeg(record.vehicle.predicted_heading_std), config_.calibration.file);
}

void Daemon::publishStatus() {
    maghead::status_t status{};
    status.utime = wallTimeUs();
    status.device_id = counters_.device_id.load();
    {
        std::lock_guard lock(identity_mutex_);
        status.product_code = product_code_;
        status.firmware = firmware_;
    }
    status.device = config_.device.path;
    status.link_state = device_.kind == DeviceSpec::Kind::lcm ? maghead::status_t::LINK_MEASURING
                                                              : counters_.link_state.load();
    const std::int64_t samples = counters_.samples.load();
    const long long now_ns = steadyTimeNs();
    const double elapsed_s = static_cast<double>(now_ns - last_status_ns_) / 1e9;
    status.sample_rate_hz =
        elapsed_s > 0.0 ? static_cast<double>(samples - last_status_samples_) / elapsed_s : 0.0;
    last_status_samples_ = samples;
    last_status_ns_ = now_ns;
    status.frames = counters_.frames.load();
    status.checksum_errors = counters_.checksum_errors.load();
    status.bytes_discarded = counters_.bytes_discarded.load();
    status.decode_errors = counters_.decode_errors.load();
    status.lost_samples = counters_.lost_samples.load();
    status.queue_overruns = counters_.queue_overruns.load();
    status.reconnects = counters_.reconnects.load();
    status.messages_malformed = counters_.messages_malformed.load();
    status.commands_refused = counters_.commands_refused.load();
    status.publish_failures = counters_.publish_failures.load();
    status.latency_p50_us = counters_.latency_p50_us.load();
    status.latency_p99_us = counters_.latency_p99_us.load();
    status.latency_max_us = counters_.latency_max_us.load();
    status.calibrated = counters_.calibrated.load();
    status.calibration_heading_std_deg = counters_.calibration_heading_std_deg.load();
    status.gyro_only = counters_.gyro_only.load();
    status.gyro_only_since_us = status.gyro_only ? counters_.gyro_only_since_us.load() : 0;
    const estimation::MagStatus gyro_only_reason = counters_.gyro_only_reason.load();
    status.gyro_only_reason = toLcm(gyro_only_reason);
    // Said once per episode, here on the status thread rather than per sample.
    if (status.gyro_only != logged_gyro_only_) {
        logged_gyro_only_ = status.gyro_only;
        if (status.gyro_only)
            spdlog::warn(
                "no magnetometer reading or GNSS course used since device time {:.1f} s ({}): the heading is "
                "from the gyro alone",
                static_cast<double>(status.gyro_only_since_us) * 1e-6,
                estimation::toString(gyro_only_reason));
        else
            spdlog::info("the heading is observed again (magnetometer or GNSS course)");
    }
    status.learning = counters_.learning.load();
    status.learning_applied = counters_.learning_applied.load();
    status.learning_heading_std_deg = counters_.learning_heading_std_deg.load();
    status.course_observations = counters_.course_observations.load();
    status.misalignment_deg = counters_.misalignment_deg.load();
    status.misalignment_std_deg = counters_.misalignment_std_deg.load();
    status.misalignment_applied = counters_.misalignment_applied.load();
    status.clock_offset_us = counters_.clock_offset_us.load();
    status.clock_drift_ppm = counters_.clock_drift_ppm.load();
    status.clock_residual_us = counters_.clock_residual_us.load();
    status.host_minus_gnss_utc_us = counters_.host_minus_gnss_utc_us.load();
    LcmPublisher publisher(lcm_, config_.lcm.channel_prefix);
    publisher.countFailuresIn(counters_.publish_failures);
    publisher.publish(publisher.channel("STATUS"), status);
}

void Daemon::stopConsumer() {
    consumer_stop_.store(true, std::memory_order_release);
    queue_.wakeConsumer();
}

void Daemon::postCommand(PendingCommand command) {
    {
        std::lock_guard lock(commands_mutex_);
        if (commands_.size() >= kMaxPendingCommands) {
            counters_.commands_refused.fetch_add(1, std::memory_order_relaxed);
            return;
        }
        commands_.push_back(std::move(command));
        has_commands_.store(true, std::memory_order_release);
    }
    queue_.wakeConsumer();
}

bool Daemon::takeCommand(PendingCommand& command) {
    std::lock_guard lock(commands_mutex_);
    if (commands_.empty()) {
        has_commands_.store(false, std::memory_order_release);
        return false;
    }
    command = std::move(commands_.front());
    commands_.erase(commands_.begin());
    return true;
}

void Daemon::onCommand(const lcm::ReceiveBuffer* buffer, const std::string& channel) {
    maghead::command_t command;
    if (!wire::decode(buffer->data, buffer->data_size, command)) {
        noteMalformed(channel, buffer->data_size);
        return;
    }
    const std::uint64_t device_id = counters_.device_id.load();
    if (command.device_id != 0 && static_cast<std::uint64_t>(command.device_id) != device_id) {
        spdlog::debug("command for device {} ignored (this is {})",
                      settings::formatDeviceId(static_cast<std::uint64_t>(command.device_id)),
                      settings::formatDeviceId(device_id));
        return;
    }
    if (authenticator_) {
        const wire::CommandVerdict verdict = authenticator_->check(command, wallTimeUs());
        if (verdict != wire::CommandVerdict::kAccepted) {
            PendingCommand refusal(kRefuseCommand, "command " + std::to_string(command.command) +
                                                       " refused: " + wire::describe(verdict));
            refusal.utime = command.utime;
            postCommand(std::move(refusal));
            return;
        }
    }
    PendingCommand pending(command.command, std::move(command.argument));
    pending.utime = command.utime;
    postCommand(std::move(pending));
}

void Daemon::onLcmSample(const lcm::ReceiveBuffer* buffer, const std::string& channel) {
    maghead::imu_sample_t msg;
    if (!wire::decode(buffer->data, buffer->data_size, msg) || !plausible(msg)) {
        noteMalformed(channel, buffer->data_size);
        return;
    }
    if (msg.device_id != 0) counters_.device_id.store(static_cast<std::uint64_t>(msg.device_id));
    counters_.lost_samples.fetch_add(msg.lost_samples, std::memory_order_relaxed);
    if (!queue_.tryPush(fromMessage(msg, steadyTimeNs())))
        counters_.queue_overruns.fetch_add(1, std::memory_order_relaxed);
}

void Daemon::noteMalformed(const std::string& channel, std::size_t size) {
    counters_.messages_malformed.fetch_add(1, std::memory_order_relaxed);
    std::int64_t held_back = 0;
    if (malformed_log_.admit(steadyTimeNs(), held_back))
        spdlog::warn("{}: dropped a malformed message of {} bytes ({} more since the last report)", channel,
                     size, held_back);
}

}  // namespace maghead::daemon
