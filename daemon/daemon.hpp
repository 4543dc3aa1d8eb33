#pragma once

// magheadd's threads and how they meet:
//
//   I/O thread        reads the device, frames, decodes, pushes QueuedSample into the ring;
//                     never waits for the estimator (a full ring is an overrun, counted).
//   estimator thread  pops samples, runs the detector and both filter stages, publishes
//                     <prefix>IMU, HEADING and CALIBRATION.
//   LCM thread        handles <prefix>COMMAND (and, for lcm:CHANNEL, the incoming samples, then it
//                     is the ring's producer instead of the I/O thread), reads and writes the
//                     calibration file for the estimator thread.
//   status thread     publishes STATUS at 1 Hz from the counters, whatever the others are doing
//                     (a save waiting for fsync on slow storage does not hold it up).
//   main thread       waits for SIGINT/SIGTERM (stop) and SIGHUP (reload the calibration).

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "byte_source.hpp"
#include "calibration_store.hpp"
#include "command_auth.hpp"
#include "config.hpp"
#include "lcm_publisher.hpp"
#include "log_limiter.hpp"
#include "maghead/calibration_t.hpp"
#include "queued_sample.hpp"
#include "spsc_queue.hpp"
#include "status_counters.hpp"

namespace maghead::daemon {

using settings::Config;

class EstimatorPipeline;
class DeviceLink;

/// A command for the estimator thread, from LCM or a signal.
struct PendingCommand {
    PendingCommand() = default;
    PendingCommand(int command_in, std::string argument_in)
        : command(command_in), argument(std::move(argument_in)) {}
    int command = 0;  ///< command_t::CMD_*, kApplyCalibration or kRefuseCommand
    std::string argument;
    std::int64_t utime = 0;              ///< the command_t's utime (named in a refusal's answer)
    std::uint64_t device_id = 0;         ///< kApplyCalibration: the device the lookup is for
    settings::CalibrationLookup lookup;  ///< kApplyCalibration: what the file held
};
/// Not a command_t value: the calibration file was read (on the LCM thread); apply what it held.
inline constexpr int kApplyCalibration = -1;
/// Not a command_t value: the LCM thread refused a command (argument: why); answer and count it.
inline constexpr int kRefuseCommand = -2;

/// File work the estimator thread hands to the LCM thread, so that no file is read or written,
/// and no fsync waited for, on the thread that may run SCHED_FIFO.
struct FileWork {
    /// save_learnt: a vehicle correction learnt while driving, kept for the next start; logged,
    /// not answered (no command asked for it).
    enum class Kind { load, save, save_learnt } kind = Kind::load;
    std::uint64_t device_id = 0;
    std::optional<settings::CalibrationRecord> result;  ///< save: what to save (none: nothing succeeded)
    maghead::calibration_t reply;                       ///< save: the report to answer with
};

/// What the command line adds to the configuration for one run.
struct RunOptions {
    bool fast_replay = false;               ///< file: sources as fast as the estimator takes them
    bool calibrate_at_start = false;        ///< start the calibration procedure with the first sample
    double exit_when_idle_s = 0.0;          ///< stop once no sample came for this long (0: never)
    std::vector<std::uint8_t> command_key;  ///< lcm.command_key_file's key; empty: commands unsigned
    std::uint64_t assumed_device_id = 0;    ///< --device-id: for a source that tells none (0: unknown)
};

class Daemon {
public:
    Daemon(Config config, RunOptions run_options);
    ~Daemon();
    Daemon(const Daemon&) = delete;
    Daemon& operator=(const Daemon&) = delete;

    /// Runs until SIGINT/SIGTERM, or until a replayed file ends. Returns the exit code.
    int run();

private:
    static constexpr std::size_t kQueueCapacity = 4096;  // about 2 s at 2 kHz
    // Without the kernel filter, how often the LCM thread takes the commands that arrived: at
    // 2 kHz about 40 of our own messages queue up meanwhile, well inside the receive buffer.
    static constexpr std::chrono::milliseconds kCommandPollInterval{10};
    // How long a new device's first samples wait for its calibration lookup (the LCM thread
    // answers within its 100 ms wait), and how often the estimator looks meanwhile.
    static constexpr std::chrono::nanoseconds kLookupHold{std::chrono::milliseconds{500}};
    static constexpr std::chrono::milliseconds kLookupPollInterval{1};
    // How often the status thread looks at the clock and at stop_: it ends within this of SIGTERM.
    static constexpr std::chrono::milliseconds kStatusPollInterval{50};

    void ioThread();
    void estimatorThread();
    void lcmThread();
    void statusThread();
    /// On the status thread (and once at the end): the counters as status_t on <prefix>STATUS.
    void publishStatus();
    void stopConsumer();
    void postCommand(PendingCommand command);
    bool takeCommand(PendingCommand& command);
    void onCommand(const lcm::ReceiveBuffer* buffer, const std::string& channel);
    void onLcmSample(const lcm::ReceiveBuffer* buffer, const std::string& channel);
    /// A live device (serial, tty, tcp): it says which device it is, and what is learnt on it is kept.
    bool identifiesItself() const;
    void requestFileWork(FileWork work);
    /// On the LCM thread: reads or saves the calibration file as asked, answers saves.
    void serveFileWork(LcmPublisher& publisher);
    /// Keeps a learnt vehicle correction in the calibration file, and logs how that went.
    void saveLearnt(const settings::CalibrationRecord& record);
    /// Applies what the calibration file holds for the device (or says why nothing), logged.
    void applyCalibrationLookup(std::uint64_t device_id, const settings::CalibrationLookup& lookup);
    /// Counts a message that was not well-formed, and logs it (rate-limited).
    void noteMalformed(const std::string& channel, std::size_t size);
    void startWorkers();
    /// Subscribes to the command channel, and lets the kernel drop every other LCM message on
    /// the receive socket this creates (lcm_channel_filter.hpp).
    void subscribeCommandsOnly(const std::string& channel);

    Config config_;
    RunOptions run_options_;
    DeviceSpec device_;
    lcm::LCM lcm_;

    SpscQueue<QueuedSample, kQueueCapacity> queue_;
    StatusCounters counters_;
    std::atomic<bool> stop_{false};           // SIGINT/SIGTERM: everyone stops
    std::atomic<bool> consumer_stop_{false};  // no more samples will come: drain the ring, then stop
    std::atomic<bool> estimator_done_{false};
    std::atomic<bool> publish_raw_{false};      // <prefix>RAW: lcm.publish_raw, then CMD_PUBLISH_RAW
    std::atomic<long long> last_sample_ns_{0};  // the last sample estimated, for RunOptions::exit_when_idle_s
    bool commands_filtered_ = false;            // the kernel passes only commands to our LCM socket
    std::optional<std::uint64_t> preloaded_device_;  // whose calibration the constructor applied

    // Checks signed commands (lcm.command_key_file); LCM thread only.
    std::optional<wire::CommandAuthenticator> authenticator_;

    // A flood of commands must not grow memory: beyond this many waiting, more are dropped.
    static constexpr std::size_t kMaxPendingCommands = 64;
    std::mutex commands_mutex_;
    std::vector<PendingCommand> commands_;  // rare: guarded by a mutex, flagged by an atomic
    std::atomic<bool> has_commands_{false};

    LogLimiter malformed_log_;  // LCM thread only
    LogLimiter refused_log_;    // estimator thread only

    std::mutex file_work_mutex_;
    std::vector<FileWork> file_work_;

    std::mutex identity_mutex_;  // product code and firmware, written by the I/O thread
    std::string product_code_;
    std::string firmware_;
    // Why a capture could not be replayed (then magheadd exits 1): written by the I/O thread, read
    // by run() after joining it.
    std::string input_failure_;

    std::unique_ptr<EstimatorPipeline> pipeline_;
    std::unique_ptr<DeviceLink> link_;
    std::vector<std::thread> threads_;
    long long last_status_ns_ = 0;  // status thread only
    std::int64_t last_status_samples_ = 0;
    bool logged_gyro_only_ = false;  // the gyro-only episode publishStatus last logged
};

}  // namespace maghead::daemon
