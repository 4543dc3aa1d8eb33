// maghead-calibrate: walks a person through magheadd's hard-iron calibration. Sends
// CMD_START_CALIBRATION, then turns each calibration_t into plain instructions ("hold the device
// with its Y axis pointing up and keep still"), progress bars and the running estimate, until the
// daemon reports DONE, FAILED or ABORTED. Ctrl-C (or the timeout) sends CMD_ABORT_CALIBRATION.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "command_auth.hpp"
#include "command_key.hpp"
#include "command_line.hpp"
#include "common/angles.hpp"
#include "common/revision.hpp"
#include "config.hpp"
#include "lcm_wait.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/command_t.hpp"
#include "wire.hpp"
#include "words.hpp"

namespace maghead::tools {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "Usage: maghead-calibrate [options]\n"
    "Runs magheadd's hard-iron calibration with a person holding the device, or (--vehicle) the\n"
    "in-vehicle calibration of the car's iron with a driver driving circles.\n"
    "\n"
    "  --lcm-url URL            LCM provider (default udpm://239.255.76.67:7667?ttl=0)\n"
    "  --channel-prefix P       channel prefix of the daemon (default MAGHEAD_)\n"
    "  --procedure NAME         three-axis (the default) or vehicle\n"
    "  --vehicle                the same as --procedure vehicle: drive two circles to the left and\n"
    "                           two to the right (or any drive through every heading both ways)\n"
    "  --answer-timeout S       give up when no magheadd answers within S seconds (default 5)\n"
    "  --device-id HEX          the device to calibrate (default 0: whichever magheadd has)\n"
    "  --timeout S              give up (and abort the run) after S seconds (default 600, 0 = never)\n"
    "  --save FILE              when done, ask magheadd to save the result to FILE\n"
    "  --save-default           when done, ask magheadd to save to its configured calibration file\n"
    "  --key-file FILE          sign the commands with this key (magheadd's lcm.command_key_file)\n"
    "  --version                print the version and exit\n"
    "  -h, --help               this text\n"
    "Exit codes: 0 done (and save requested), 1 failed, 2 bad command line, 3 aborted by the\n"
    "daemon or another client, 4 timeout, 130 interrupted by SIGINT/SIGTERM (abort sent).\n";

constexpr int kExitDone = 0, kExitFailed = 1, kExitUsage = 2, kExitAborted = 3, kExitTimeout = 4,
              kExitInterrupted = 130;

// START travels by UDP: resent when the daemon shows no sign of life, a bounded number of times.
constexpr auto kStartRetryInterval = std::chrono::seconds(1);
constexpr int kStartAttempts = 5;
// After asking for a save, how long to wait for the daemon's answer on CALIBRATION.
constexpr auto kSaveReplyWait = std::chrono::milliseconds(1500);
constexpr int kBarCells = 20;

struct CalibrateOptions {
    std::string lcm_url = settings::kDefaultLcmUrl;
    std::string channel_prefix = settings::kDefaultChannelPrefix;
    std::string procedure = "three-axis";
    std::optional<std::uint64_t> device_id;  ///< only this device's messages; empty: any
    double timeout_s = 600.0;
    double answer_timeout_s = 5.0;
    std::string save_path;
    bool save_default = false;
    std::string key_file;
    std::vector<std::uint8_t> key;  ///< from key_file; empty: commands unsigned
    bool vehicle = false;
    bool help = false;
    bool version = false;
};

bool isVehicle(const calibration_t& c) {
    return c.procedure == calibration_t::PROCEDURE_VEHICLE;
}

/// The pose named by axis_up: "X axis pointing up", "Y axis points down"; empty for none.
std::string poseWords(std::int8_t axis_up, bool present = true) {
    const std::string axis(axisName(axis_up));
    if (axis.empty()) return {};
    const bool down = axis_up >= calibration_t::AXIS_X_DOWN;
    return axis.substr(0, 1) + " axis " + (present ? "pointing " : "points ") + (down ? "down" : "up");
}

bool isFinalState(std::int8_t state) {
    return state == calibration_t::STATE_DONE || state == calibration_t::STATE_FAILED ||
           state == calibration_t::STATE_ABORTED;
}

/// The instruction for the person, in plain words.
std::string instruction(const calibration_t& c) {
    if (isVehicle(c) && c.state == calibration_t::STATE_MOVE) {
        char text[128];
        if (std::isfinite(c.remaining_s))
            std::snprintf(text, sizeof text, "keep turning: %d of 8 sectors, about %.0f s more",
                          c.sectors_covered, c.remaining_s);
        else
            std::snprintf(text, sizeof text, "drive circles, two to the left and two to the right");
        return text;
    }
    const std::string pose = poseWords(c.axis_up);
    switch (c.state) {
        case calibration_t::STATE_IDLE:
            return "magheadd reports no calibration running";
        case calibration_t::STATE_WAIT_STATIC:
            return pose.empty() ? "hold the device still in the next pose"
                                : "hold the device with its " + pose + " and keep still";
        case calibration_t::STATE_HOLDING:
            return pose.empty() ? "keep still: measuring this pose"
                                : "keep still: measuring with the " + pose;
        case calibration_t::STATE_MOVE:
            return pose.empty()
                       ? "this pose is done: turn the device to a new pose"
                       : "this pose is done: turn the device so that its " + poseWords(c.axis_up, false);
        case calibration_t::STATE_DONE:
            return "calibration done";
        case calibration_t::STATE_FAILED:
            return "calibration failed";
        case calibration_t::STATE_ABORTED:
            return "calibration aborted";
        default:
            return "unknown state " + std::to_string(c.state);
    }
}

int barCells(double progress) {
    const double clamped = std::isfinite(progress) ? std::clamp(progress, 0.0, 1.0) : 0.0;
    return static_cast<int>(clamped * kBarCells + 1e-9);
}

std::string progressLine(const calibration_t& c) {
    if (isVehicle(c)) {
        const int cells = barCells(c.coverage);
        char text[160];
        std::snprintf(text, sizeof text,
                      "  coverage [%s%s] %3.0f%%  samples per sector:", std::string(cells, '#').c_str(),
                      std::string(kBarCells - cells, '-').c_str(),
                      100.0 * std::clamp(std::isfinite(c.coverage) ? c.coverage : 0.0, 0.0, 1.0));
        std::string line = text;
        for (const std::int16_t samples : c.sector_samples) line += " " + std::to_string(samples);
        return line;
    }
    std::string line = "  progress";
    const char* names[3] = {"X", "Y", "Z"};
    for (int axis = 0; axis < 3; ++axis) {
        const int cells = barCells(c.axis_progress[axis]);
        const double percent =
            std::isfinite(c.axis_progress[axis]) ? std::clamp(c.axis_progress[axis], 0.0, 1.0) * 100.0 : 0.0;
        char text[64];
        std::snprintf(text, sizeof text, "  %s [%s%s] %3.0f%%", names[axis], std::string(cells, '#').c_str(),
                      std::string(kBarCells - cells, '-').c_str(), percent);
        line += text;
    }
    return line;
}

/// Where the person is in the procedure: poses held, and the hold's count in whole seconds.
std::string poseLine(const calibration_t& c) {
    char text[160];
    if (isVehicle(c)) {
        std::snprintf(text, sizeof text, "  sectors of 45 deg covered %d of 8", c.sectors_covered);
        return text;
    }
    const int required = std::max<int>(c.poses_required, 1);
    if (c.state == calibration_t::STATE_HOLDING && c.hold_required_s > 0.0) {
        const int held = static_cast<int>(std::clamp(c.hold_elapsed_s, 0.0, c.hold_required_s));
        const int cells = barCells(c.hold_elapsed_s / c.hold_required_s);
        std::snprintf(text, sizeof text, "  pose %d of %d: held %d of %.0f s [%s%s]", c.poses_done + 1,
                      required, held, c.hold_required_s, std::string(cells, '#').c_str(),
                      std::string(kBarCells - cells, '-').c_str());
    } else {
        std::snprintf(text, sizeof text, "  poses done %d of %d", c.poses_done, required);
    }
    std::string line = text;
    if (c.interrupted_holds > 0)
        line += "  (" + std::to_string(c.interrupted_holds) + " hold(s) started over: the device moved)";
    return line;
}

std::string estimateLines(const calibration_t& c) {
    char text[512];
    if (isVehicle(c)) return {};
    std::snprintf(text, sizeof text,
                  "  hard iron x %.4f +- %.4f   y %.4f +- %.4f   z %.4f +- %.4f a.u.\n"
                  "  field |m| before %.4f, after %.4f, reference %.4f a.u. (after/reference %.4f)\n",
                  c.hard_iron[0], c.hard_iron_std[0], c.hard_iron[1], c.hard_iron_std[1], c.hard_iron[2],
                  c.hard_iron_std[2], c.field_norm_before, c.field_norm_after, c.field_norm_reference,
                  c.field_norm_reference > 0.0 ? c.field_norm_after / c.field_norm_reference : std::nan(""));
    return text;
}

/// Output for a person on a terminal (a live block redrawn in place) or for a log (lines only when
/// something changed).
class Display {
public:
    explicit Display(bool terminal) : terminal_(terminal) {}

    void show(const calibration_t& c) {
        const bool step_changed = !last_ || last_->state != c.state || last_->axis_up != c.axis_up;
        const bool message_changed = !last_ || last_->message != c.message;
        int cells[3];
        bool progress_changed = !last_ || (isVehicle(c) && last_->sectors_covered != c.sectors_covered);
        for (int axis = 0; axis < 3; ++axis) {
            cells[axis] = barCells(c.axis_progress[axis]);
            progress_changed = progress_changed || cells[axis] != last_cells_[axis];
            last_cells_[axis] = cells[axis];
        }
        last_ = c;
        if (terminal_) {
            std::string block = poseLine(c) + "\n" + progressLine(c) + "\n" + estimateLines(c);
            if (!step_changed && !message_changed && block == last_block_) return;  // nothing new to see
            eraseBlock();
            if (step_changed && c.state != calibration_t::STATE_FAILED)
                std::printf(">> %s\n", instruction(c).c_str());
            if (message_changed && !c.message.empty() && c.state != calibration_t::STATE_FAILED)
                std::printf("   magheadd: %s\n", c.message.c_str());
            std::fputs(block.c_str(), stdout);
            last_block_ = std::move(block);
            block_lines_ = static_cast<int>(std::count(last_block_.begin(), last_block_.end(), '\n'));
        } else {
            if (step_changed && c.state != calibration_t::STATE_FAILED)
                std::printf(">> %s\n", instruction(c).c_str());
            if (message_changed && !c.message.empty() && c.state != calibration_t::STATE_FAILED)
                std::printf("   magheadd: %s\n", c.message.c_str());
            const int held_s = static_cast<int>(c.hold_elapsed_s);
            const bool hold_counted = c.state == calibration_t::STATE_HOLDING && held_s != last_held_s_;
            last_held_s_ = held_s;
            if (step_changed || progress_changed || hold_counted) {
                if (isVehicle(c) && !step_changed) std::printf(">> %s\n", instruction(c).c_str());
                std::printf("%s\n%s\n%s", poseLine(c).c_str(), progressLine(c).c_str(),
                            estimateLines(c).c_str());
            }
        }
        std::fflush(stdout);
    }

    /// A line outside the live block (it stays on the screen).
    void note(const std::string& text) {
        eraseBlock();
        std::printf("%s\n", text.c_str());
        std::fflush(stdout);
    }

private:
    void eraseBlock() {
        if (terminal_ && block_lines_ > 0) std::printf("\033[%dA\033[J", block_lines_);
        block_lines_ = 0;
    }

    bool terminal_;
    std::optional<calibration_t> last_;
    int last_cells_[3] = {0, 0, 0};
    int block_lines_ = 0;
    int last_held_s_ = -1;
    std::string last_block_;
};

void printResult(const calibration_t& c) {
    std::printf("result for device %08" PRIX64 ":\n", static_cast<std::uint64_t>(c.device_id));
    if (isVehicle(c)) {
        std::printf("  the car's iron: residual %.2f %% of the field, predicted heading error %.2f deg\n",
                    100.0 * c.residual_rel, c.predicted_heading_std_deg);
        return;
    }
    std::printf("  hard iron   x %.4f +- %.4f   y %.4f +- %.4f   z %.4f +- %.4f a.u. (sensor frame)\n",
                c.hard_iron[0], c.hard_iron_std[0], c.hard_iron[1], c.hard_iron_std[1], c.hard_iron[2],
                c.hard_iron_std[2]);
    std::printf("  accel bias  x %.4f   y %.4f   z %.4f m/s^2\n", c.accel_bias[0], c.accel_bias[1],
                c.accel_bias[2]);
    std::printf("  gyro bias   x %.4f   y %.4f   z %.4f deg/s\n", radToDeg(c.gyro_bias[0]),
                radToDeg(c.gyro_bias[1]), radToDeg(c.gyro_bias[2]));
    std::printf("  field |m|   before %.4f, after %.4f, reference %.4f a.u. (after/reference %.4f)\n",
                c.field_norm_before, c.field_norm_after, c.field_norm_reference,
                c.field_norm_reference > 0.0 ? c.field_norm_after / c.field_norm_reference : std::nan(""));
}

class Calibrator {
public:
    Calibrator(const CalibrateOptions& options, lcm::LCM& lcm)
        : options_(options), lcm_(lcm), display_(isatty(STDOUT_FILENO) == 1) {}

    void onCalibration(const lcm::ReceiveBuffer* buffer, const std::string&) {
        calibration_t message;
        if (!maghead::wire::decode(buffer->data, buffer->data_size, message)) {
            if (!warned_malformed_) {
                std::fprintf(stderr, "maghead-calibrate: ignoring malformed calibration messages\n");
                warned_malformed_ = true;
            }
            return;
        }
        const calibration_t* c = &message;
        if (options_.device_id && c->device_id != 0 &&
            static_cast<std::uint64_t>(c->device_id) != *options_.device_id) {
            if (!warned_foreign_) {
                std::fprintf(stderr,
                             "maghead-calibrate: ignoring calibration messages of device %08" PRIX64 "\n",
                             static_cast<std::uint64_t>(c->device_id));
                warned_foreign_ = true;
            }
            return;
        }
        heard_ = true;
        if (c->refused_command_utime != 0) {
            // An answer to one command: ours ends the run; another client's is not ours to show.
            if (std::find(sent_utimes_.begin(), sent_utimes_.end(), c->refused_command_utime) !=
                sent_utimes_.end())
                refusal_ = c->message;
            return;
        }
        latest_ = *c;
        display_.show(*c);
    }

    bool sendCommand(std::int8_t command, const std::string& argument) {
        command_t message{};
        // Strictly increasing: a signed command is taken only when newer than the last one.
        message.utime = std::max(unixTimeUs(), last_utime_ + 1);
        last_utime_ = message.utime;
        sent_utimes_.push_back(message.utime);
        message.device_id = static_cast<std::int64_t>(options_.device_id.value_or(0));
        message.command = command;
        message.argument = argument;
        const std::string channel = options_.channel_prefix + "COMMAND";
        if (!options_.key.empty()) maghead::wire::signCommand(message, channel, options_.key);
        return lcm_.publish(channel, &message) == 0;
    }

    bool heard() const { return heard_; }
    /// Why magheadd refused one of our commands; empty while none was.
    const std::string& refusal() const { return refusal_; }
    const std::optional<calibration_t>& latest() const { return latest_; }
    Display& display() { return display_; }

private:
    const CalibrateOptions& options_;
    lcm::LCM& lcm_;
    Display display_;
    bool heard_ = false;
    bool warned_malformed_ = false;
    bool warned_foreign_ = false;
    std::optional<calibration_t> latest_;
    std::int64_t last_utime_ = 0;
    std::vector<std::int64_t> sent_utimes_;
    std::string refusal_;
};

int run(int argc, const char* const* argv) {
    CalibrateOptions options;
    settings::CommandLine command_line;
    command_line.text("--lcm-url", &options.lcm_url);
    command_line.text("--channel-prefix", &options.channel_prefix);
    command_line.text("--procedure", &options.procedure);
    command_line.flag("--vehicle", &options.vehicle);
    command_line.deviceId("--device-id", &options.device_id);
    command_line.number("--timeout", &options.timeout_s, 0.0, 1e9);
    command_line.number("--answer-timeout", &options.answer_timeout_s, 0.1, 1e9);
    command_line.text("--save", &options.save_path);
    command_line.flag("--save-default", &options.save_default);
    command_line.text("--key-file", &options.key_file);
    command_line.versionAndHelp(&options.version, &options.help);
    if (!command_line.parse(argc, argv)) {
        std::fprintf(stderr, "maghead-calibrate: %s (see --help)\n", command_line.error().c_str());
        return kExitUsage;
    }
    if (options.help) {
        std::fputs(kUsage, stdout);
        return 0;
    }
    if (options.version) {
        std::puts(versionLine("maghead-calibrate").c_str());
        return 0;
    }
    if (options.vehicle) options.procedure = "vehicle";
    if (options.procedure != "three-axis" && options.procedure != "vehicle") {
        std::fprintf(stderr,
                     "maghead-calibrate: --procedure: '%s': magheadd has 'three-axis' and 'vehicle'\n",
                     options.procedure.c_str());
        return kExitUsage;
    }
    if (!options.save_path.empty() && options.save_default) {
        std::fprintf(stderr, "maghead-calibrate: --save and --save-default exclude each other\n");
        return kExitUsage;
    }
    // The daemon runs elsewhere (another working directory): give it an absolute path.
    if (!options.save_path.empty()) {
        std::error_code error;
        const std::filesystem::path absolute = std::filesystem::absolute(options.save_path, error);
        if (error) {
            std::fprintf(stderr, "maghead-calibrate: --save: %s: %s\n", options.save_path.c_str(),
                         error.message().c_str());
            return kExitUsage;
        }
        options.save_path = absolute.lexically_normal().string();
    }

    if (!options.key_file.empty()) {
        settings::CommandKeyFile key = settings::loadCommandKey(options.key_file);
        if (!key.error.empty()) {
            std::fprintf(stderr, "maghead-calibrate: --key-file: %s\n", key.error.c_str());
            return kExitUsage;
        }
        options.key = std::move(key.key);
    }

    SignalWatch signals;  // before lcm::LCM: its threads must not take SIGINT/SIGTERM
    if (!signals.good()) {
        std::perror("maghead-calibrate: signalfd");
        return kExitFailed;
    }
    lcm::LCM lcm(options.lcm_url);
    if (!lcm.good()) {
        std::fprintf(stderr, "maghead-calibrate: cannot open LCM at '%s'\n", options.lcm_url.c_str());
        return kExitFailed;
    }
    Calibrator calibrator(options, lcm);
    const std::string calibration_channel = options.channel_prefix + "CALIBRATION";
    lcm.subscribe(calibration_channel, &Calibrator::onCalibration, &calibrator);

    const Clock::time_point start = Clock::now();
    const auto deadline =
        start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options.timeout_s));
    std::printf("starting the %s calibration (on %sCOMMAND)\n", options.procedure.c_str(),
                options.channel_prefix.c_str());
    std::fflush(stdout);
    int start_attempts = 0;
    Clock::time_point next_start = start;
    int exit_code = kExitTimeout;
    while (true) {
        const Clock::time_point now = Clock::now();
        if (options.timeout_s > 0.0 && now >= deadline) {
            calibrator.sendCommand(command_t::CMD_ABORT_CALIBRATION, "");
            char text[96];
            std::snprintf(text, sizeof text, "no result within %g s: sent abort to magheadd",
                          options.timeout_s);
            calibrator.display().note(text);
            return kExitTimeout;
        }
        const auto answer_deadline = start + std::chrono::duration_cast<Clock::duration>(
                                                 std::chrono::duration<double>(options.answer_timeout_s));
        if (!calibrator.heard() && now >= answer_deadline) {
            calibrator.sendCommand(command_t::CMD_ABORT_CALIBRATION, "");
            char text[256];
            std::snprintf(
                text, sizeof text,
                "no answer from magheadd on %s within %g s: is it running, with the same --lcm-url and "
                "--channel-prefix?",
                calibration_channel.c_str(), options.answer_timeout_s);
            calibrator.display().note(text);
            return kExitTimeout;
        }
        if (!calibrator.heard() && start_attempts < kStartAttempts && now >= next_start) {
            if (start_attempts == 1) {
                std::fprintf(stderr, "maghead-calibrate: waiting for magheadd on %s ...\n",
                             calibration_channel.c_str());
            }
            calibrator.sendCommand(command_t::CMD_START_CALIBRATION, options.procedure);
            ++start_attempts;
            next_start = now + kStartRetryInterval;
        }
        Clock::time_point wake = options.timeout_s > 0.0 ? deadline : now + std::chrono::hours(1);
        if (!calibrator.heard() && start_attempts < kStartAttempts) wake = std::min(wake, next_start);
        if (!calibrator.heard()) wake = std::min(wake, answer_deadline);
        const auto wait =
            std::chrono::duration_cast<std::chrono::milliseconds>(wake - now) + std::chrono::milliseconds(1);
        const Wake woke = waitAndHandle(lcm, signals, wait);
        if (woke == Wake::signal) {
            calibrator.sendCommand(command_t::CMD_ABORT_CALIBRATION, "");
            calibrator.display().note("interrupted: sent abort to magheadd");
            return kExitInterrupted;
        }
        if (!calibrator.refusal().empty()) {
            std::printf("magheadd refused: %s\n", calibrator.refusal().c_str());
            exit_code = kExitFailed;
            break;
        }
        if (woke == Wake::message && calibrator.latest() && isFinalState(calibrator.latest()->state)) {
            const calibration_t& c = *calibrator.latest();
            if (c.state == calibration_t::STATE_DONE) {
                printResult(c);
                exit_code = kExitDone;
            } else if (c.state == calibration_t::STATE_FAILED) {
                std::printf("calibration failed: %s\n",
                            c.message.empty() ? "(no reason given)" : c.message.c_str());
                exit_code = kExitFailed;
            } else {
                std::printf("calibration aborted: %s\n",
                            c.message.empty() ? "(no reason given)" : c.message.c_str());
                exit_code = kExitAborted;
            }
            break;
        }
    }
    if (exit_code == kExitDone && (!options.save_path.empty() || options.save_default)) {
        calibrator.sendCommand(command_t::CMD_SAVE_CALIBRATION, options.save_path);
        std::printf("asked magheadd to save the calibration to %s\n",
                    options.save_default ? "its configured file" : options.save_path.c_str());
        std::fflush(stdout);
        // The daemon may answer with a calibration_t (its message says where it saved, or why not).
        const Clock::time_point reply_deadline = Clock::now() + kSaveReplyWait;
        const std::string done_message = calibrator.latest()->message;
        while (Clock::now() < reply_deadline) {
            const auto wait =
                std::chrono::duration_cast<std::chrono::milliseconds>(reply_deadline - Clock::now()) +
                std::chrono::milliseconds(1);
            const Wake woke = waitAndHandle(lcm, signals, wait);
            if (woke == Wake::signal) break;
            if (!calibrator.refusal().empty()) {
                std::printf("magheadd refused: %s\n", calibrator.refusal().c_str());
                exit_code = kExitFailed;
                break;
            }
            if (woke == Wake::message && calibrator.latest()->message != done_message) break;
        }
    }
    std::fflush(stdout);
    return exit_code;
}

}  // namespace
}  // namespace maghead::tools

int main(int argc, char** argv) {
    return maghead::tools::run(argc, argv);
}
