#pragma once
// The host's conversation with an MTi from connect to measurement, as an I/O-free state machine:
// the caller feeds it frames (from the Framer) and the time, and sends the bytes it hands out.
//
//   GoToConfig -> ReqDID -> ReqProductCode -> ReqFWRev -> [SetOutputConfiguration] ->
//   GoToMeasurement -> Measuring
//
// Each request is retried on timeout; a device that keeps streaming MTData2 meanwhile is normal.
// Each failure is said in words a user can act on.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "xbus/frame.hpp"
#include "xbus/messages.hpp"

namespace maghead::xbus {

struct SessionOptions {
    std::int64_t reply_timeout_us = 1'000'000;  ///< per attempt; a streaming device at 115200 bps can be slow
    int attempts = 3;                           ///< per request, the first one included
    int go_to_config_attempts = 5;              ///< GoToConfig has to get through a busy link
    /// Written to the device after identification when set; its reply must echo it.
    std::optional<OutputConfiguration> output_configuration;
    bool go_to_measurement = true;  ///< false: stay in config mode after identification
};

enum class SessionState {
    Idle,
    EnteringConfig,
    ReadingDeviceId,
    ReadingProductCode,
    ReadingFirmware,
    WritingOutputConfiguration,
    EnteringMeasurement,
    Configured,  ///< identified, in config mode (go_to_measurement false)
    Measuring,
    Failed,
};
const char* stateName(SessionState state);

struct DeviceIdentity {
    std::optional<std::uint64_t> device_id;
    std::string device_id_text;  ///< "037003F8"
    std::optional<std::string> product_code;
    std::optional<FirmwareRevision> firmware;
    std::optional<OutputConfiguration> output_configuration;  ///< as the device confirmed it
};

struct SessionStats {
    std::uint64_t data_frames_during_config = 0;  ///< MTData2 skipped while configuring
    std::uint64_t retries = 0;
    std::uint64_t device_restarts = 0;  ///< WakeUp seen: the device reset or was power-cycled
    std::uint64_t device_errors = 0;    ///< Error messages seen
};

class DeviceSession {
public:
    explicit DeviceSession(SessionOptions options = {});

    /// Starts (or restarts) the conversation: queues GoToConfig.
    void start(std::int64_t now_us);
    /// A frame from the device.
    void onFrame(const Frame& frame, std::int64_t now_us);
    /// The time has moved on; resends or fails on timeout. Call at least by nextDeadlineUs().
    void onTime(std::int64_t now_us);

    /// Bytes to send to the device now; the caller sends them and then calls clearOutput().
    std::span<const std::uint8_t> output() const { return outbox_; }
    void clearOutput() { outbox_.clear(); }

    SessionState state() const { return state_; }
    bool measuring() const { return state_ == SessionState::Measuring; }
    bool failed() const { return state_ == SessionState::Failed; }
    /// Why the session failed, for the user ("device rejected the output configuration: ...").
    const std::string& failure() const { return failure_; }
    /// Things that went wrong but did not stop the session (an old firmware without a product code).
    const std::vector<std::string>& notes() const { return notes_; }
    /// The last Error the device sent while measuring (timer overflow, data overflow), if any.
    const std::optional<DeviceError>& lastDeviceError() const { return last_device_error_; }

    const DeviceIdentity& identity() const { return identity_; }
    const SessionStats& stats() const { return stats_; }
    /// When onTime must be called next; nullopt when nothing is waiting for a reply.
    std::optional<std::int64_t> nextDeadlineUs() const;

private:
    void enter(SessionState state, std::int64_t now_us);
    void sendRequest(std::int64_t now_us);
    void advanceAfter(SessionState finished, std::int64_t now_us);
    void fail(std::string reason);
    void handleError(const DeviceError& error, std::int64_t now_us);
    void handleReply(const Frame& frame, std::int64_t now_us);
    int attemptsFor(SessionState state) const;
    std::string timeoutMessage() const;

    SessionOptions options_;
    SessionState state_ = SessionState::Idle;
    int attempt_ = 0;
    std::int64_t deadline_us_ = 0;
    std::uint64_t frames_seen_ = 0;  ///< any frame at all, to tell "silent" from "busy"
    std::vector<std::uint8_t> outbox_;
    std::string failure_;
    std::vector<std::string> notes_;
    std::optional<DeviceError> last_device_error_;
    DeviceIdentity identity_;
    SessionStats stats_;
};

}  // namespace maghead::xbus
