#include "xbus/session.hpp"

#include <cstdio>

#include "xbus/protocol.hpp"

namespace maghead::xbus {

const char* stateName(SessionState state) {
    switch (state) {
        case SessionState::Idle:
            return "idle";
        case SessionState::EnteringConfig:
            return "entering config mode";
        case SessionState::ReadingDeviceId:
            return "reading the device id";
        case SessionState::ReadingProductCode:
            return "reading the product code";
        case SessionState::ReadingFirmware:
            return "reading the firmware revision";
        case SessionState::WritingOutputConfiguration:
            return "writing the output configuration";
        case SessionState::EnteringMeasurement:
            return "entering measurement mode";
        case SessionState::Configured:
            return "configured";
        case SessionState::Measuring:
            return "measuring";
        case SessionState::Failed:
            return "failed";
    }
    return "?";
}

namespace {

// The request each waiting state sends, its name, and the MID of its reply.
struct Request {
    const char* name;
    std::uint8_t reply_mid;
};

std::optional<Request> requestOf(SessionState state) {
    switch (state) {
        case SessionState::EnteringConfig:
            return Request{"GoToConfig", mid::kGoToConfigAck};
        case SessionState::ReadingDeviceId:
            return Request{"ReqDID", mid::kDeviceId};
        case SessionState::ReadingProductCode:
            return Request{"ReqProductCode", mid::kProductCode};
        case SessionState::ReadingFirmware:
            return Request{"ReqFWRev", mid::kFirmwareRev};
        case SessionState::WritingOutputConfiguration:
            return Request{"SetOutputConfiguration", mid::kOutputConfiguration};
        case SessionState::EnteringMeasurement:
            return Request{"GoToMeasurement", mid::kGoToMeasurementAck};
        default:
            return std::nullopt;
    }
}

std::string seconds(std::int64_t us) {
    char text[32];
    std::snprintf(text, sizeof text, "%.1f s", static_cast<double>(us) / 1e6);
    return text;
}

}  // namespace

DeviceSession::DeviceSession(SessionOptions options) : options_(std::move(options)) {}

void DeviceSession::start(std::int64_t now_us) {
    failure_.clear();
    notes_.clear();
    last_device_error_.reset();
    identity_ = {};
    enter(SessionState::EnteringConfig, now_us);
}

int DeviceSession::attemptsFor(SessionState state) const {
    const int attempts =
        state == SessionState::EnteringConfig ? options_.go_to_config_attempts : options_.attempts;
    return attempts < 1 ? 1 : attempts;
}

void DeviceSession::enter(SessionState state, std::int64_t now_us) {
    state_ = state;
    attempt_ = 0;
    if (requestOf(state)) sendRequest(now_us);
}

void DeviceSession::sendRequest(std::int64_t now_us) {
    FrameBytes frame;
    switch (state_) {
        case SessionState::EnteringConfig:
            frame = goToConfig();
            break;
        case SessionState::ReadingDeviceId:
            frame = reqDeviceId();
            break;
        case SessionState::ReadingProductCode:
            frame = reqProductCode();
            break;
        case SessionState::ReadingFirmware:
            frame = reqFirmwareRevision();
            break;
        case SessionState::WritingOutputConfiguration:
            frame = setOutputConfiguration(*options_.output_configuration);
            break;
        case SessionState::EnteringMeasurement:
            frame = goToMeasurement();
            break;
        default:
            return;
    }
    const auto bytes = frame.bytes();
    outbox_.insert(outbox_.end(), bytes.begin(), bytes.end());
    if (attempt_ > 0) ++stats_.retries;
    ++attempt_;
    deadline_us_ = now_us + options_.reply_timeout_us;
}

void DeviceSession::advanceAfter(SessionState finished, std::int64_t now_us) {
    switch (finished) {
        case SessionState::EnteringConfig:
            enter(SessionState::ReadingDeviceId, now_us);
            return;
        case SessionState::ReadingDeviceId:
            enter(SessionState::ReadingProductCode, now_us);
            return;
        case SessionState::ReadingProductCode:
            enter(SessionState::ReadingFirmware, now_us);
            return;
        case SessionState::ReadingFirmware:
            if (options_.output_configuration) {
                enter(SessionState::WritingOutputConfiguration, now_us);
                return;
            }
            [[fallthrough]];
        case SessionState::WritingOutputConfiguration:
            enter(options_.go_to_measurement ? SessionState::EnteringMeasurement : SessionState::Configured,
                  now_us);
            return;
        case SessionState::EnteringMeasurement:
            enter(SessionState::Measuring, now_us);
            return;
        default:
            return;
    }
}

void DeviceSession::fail(std::string reason) {
    state_ = SessionState::Failed;
    failure_ = std::move(reason);
}

std::string DeviceSession::timeoutMessage() const {
    const auto request = requestOf(state_);
    const std::string tries = std::to_string(attempt_) + " attempt" + (attempt_ == 1 ? "" : "s") + " of " +
                              seconds(options_.reply_timeout_us);
    if (state_ == SessionState::EnteringConfig) {
        if (frames_seen_ == 0) {
            return "no reply from the device to GoToConfig (" + tries +
                   "): check the serial port, the baud rate (an MTi starts at 115200 bps) and the cable";
        }
        return "the device sends data but did not acknowledge GoToConfig (" + tries +
               "): is another program talking to it, or is the host's transmit line not connected?";
    }
    return std::string("no reply from the device to ") + request->name + " (" + tries + ") while " +
           stateName(state_);
}

void DeviceSession::onTime(std::int64_t now_us) {
    if (!requestOf(state_) || now_us < deadline_us_) return;
    if (attempt_ >= attemptsFor(state_)) {
        // Product code and firmware are for the record only: a device that does not answer them
        // can still measure.
        if (state_ == SessionState::ReadingProductCode || state_ == SessionState::ReadingFirmware) {
            notes_.push_back(timeoutMessage());
            advanceAfter(state_, now_us);
            return;
        }
        fail(timeoutMessage());
        return;
    }
    sendRequest(now_us);
}

std::optional<std::int64_t> DeviceSession::nextDeadlineUs() const {
    if (!requestOf(state_)) return std::nullopt;
    return deadline_us_;
}

void DeviceSession::handleError(const DeviceError& error, std::int64_t now_us) {
    ++stats_.device_errors;
    switch (state_) {
        case SessionState::WritingOutputConfiguration:
            fail("device rejected the output configuration: " + error.text());
            return;
        case SessionState::ReadingProductCode:
        case SessionState::ReadingFirmware:
            notes_.push_back(std::string("device rejected ") + requestOf(state_)->name + ": " + error.text());
            advanceAfter(state_, now_us);
            return;
        case SessionState::EnteringConfig:
        case SessionState::ReadingDeviceId:
        case SessionState::EnteringMeasurement:
            fail(std::string("device rejected ") + requestOf(state_)->name + ": " + error.text());
            return;
        default:
            // While measuring: timer or data overflow and the like; the caller decides what to say.
            last_device_error_ = error;
            return;
    }
}

void DeviceSession::handleReply(const Frame& frame, std::int64_t now_us) {
    const auto payload = frame.payload;
    switch (state_) {
        case SessionState::ReadingDeviceId: {
            const auto id = decodeDeviceId(payload);
            if (!id) {
                fail("the device's DeviceID reply has " + std::to_string(payload.size()) +
                     " bytes where 4 or 8 were expected: is this an Xsens MTi?");
                return;
            }
            identity_.device_id = *id;
            identity_.device_id_text = formatDeviceId(*id, payload.size());
            break;
        }
        case SessionState::ReadingProductCode:
            identity_.product_code = decodeProductCode(payload);
            if (!identity_.product_code) notes_.push_back("the device sent an unreadable product code");
            break;
        case SessionState::ReadingFirmware:
            identity_.firmware = decodeFirmwareRevision(payload);
            if (!identity_.firmware) notes_.push_back("the device sent an unreadable firmware revision");
            break;
        case SessionState::WritingOutputConfiguration: {
            const auto confirmed = decodeOutputConfiguration(payload);
            const OutputConfiguration& asked = *options_.output_configuration;
            if (!confirmed) {
                fail("the device's reply to the output configuration is malformed (" +
                     std::to_string(payload.size()) + " bytes)");
                return;
            }
            if (!(*confirmed == asked)) {
                std::string reason = "device changed the output configuration: asked for";
                for (std::size_t i = 0; i < asked.count; ++i)
                    reason += (i == 0 ? " " : ", ") + describeOutputSetting(asked.settings[i]);
                reason += "; the device set";
                for (std::size_t i = 0; i < confirmed->count; ++i)
                    reason += (i == 0 ? " " : ", ") + describeOutputSetting(confirmed->settings[i]);
                if (confirmed->count == 0) reason += " nothing";
                fail(reason + ". Check the rates against the device's maximum output rates");
                return;
            }
            identity_.output_configuration = *confirmed;
            break;
        }
        default:
            break;
    }
    advanceAfter(state_, now_us);
}

void DeviceSession::onFrame(const Frame& frame, std::int64_t now_us) {
    ++frames_seen_;
    if (state_ == SessionState::Idle || state_ == SessionState::Failed) return;

    if (frame.mid == mid::kWakeUp) {
        // The device has (re)started: acknowledging keeps it in config mode, where we go on.
        const FrameBytes ack = wakeUpAck();
        outbox_.insert(outbox_.end(), ack.bytes().begin(), ack.bytes().end());
        ++stats_.device_restarts;
        enter(SessionState::ReadingDeviceId, now_us);
        return;
    }
    if (frame.mid == mid::kError) {
        const auto error = decodeError(frame.payload);
        handleError(error.value_or(DeviceError{}), now_us);
        return;
    }
    const auto request = requestOf(state_);
    if (!request) return;  // measuring or configured: data frames are the caller's
    if (frame.mid == mid::kMtData2) {
        ++stats_.data_frames_during_config;
        return;
    }
    if (frame.mid == request->reply_mid) handleReply(frame, now_us);
    // Anything else (a late reply to an earlier attempt) is ignored.
}

}  // namespace maghead::xbus
