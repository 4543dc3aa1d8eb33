// maghead-log: records a session of a running magheadd into a folder, without touching the
// daemon: an LCM event log (lcm-logplayer plays it) of <prefix>RAW, IMU, HEADING, CALIBRATION,
// STATUS and APPLIED, copies of the configuration and calibration file in use, and session.yaml. Every file
// is written under a temporary name and renamed when complete, session.yaml last: a folder with
// session.yaml is a complete session.
#include <fcntl.h>
#include <unistd.h>

#include <lcm/lcm-cpp.hpp>

#include <array>
#include <cerrno>
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "calibration_store.hpp"
#include "command_line.hpp"
#include "common/revision.hpp"
#include "config.hpp"
#include "lcm_wait.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/raw_t.hpp"
#include "maghead/status_t.hpp"
#include "session_files.hpp"
#include "user_file.hpp"
#include "wire.hpp"

namespace maghead::tools {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "Usage: maghead-log SESSION_DIR [options]\n"
    "Records a session of a running magheadd into SESSION_DIR (created; an existing one must be\n"
    "empty): log-NNN.lcmlog (LCM event logs of <prefix>RAW, IMU, HEADING, CALIBRATION, STATUS\n"
    "and APPLIED), magheadd.yaml and calibration.yaml (copies of the files given), and\n"
    "session.yaml (device, firmware, versions, start and end, sample and loss counts), written last.\n"
    "\n"
    "  --lcm-url URL          LCM provider (default udpm://239.255.76.67:7667?ttl=0)\n"
    "  --channel-prefix P     channel prefix (default MAGHEAD_)\n"
    "  --config FILE          magheadd's configuration in use, copied into the session\n"
    "  --calibration FILE     its calibration file in use, copied into the session\n"
    "  --rotate-mb N          start a new log file after N MB (default 0: never)\n"
    "  --rotate-s S           start a new log file after S seconds (default 0: never)\n"
    "  --duration S           stop after S seconds (default: at SIGINT or SIGTERM)\n"
    "  --exit-when-idle S     stop once no IMU message came for S seconds after the first (the\n"
    "                         end of the drive; default: at SIGINT or SIGTERM)\n"
    "  --quiet                no progress line on stderr\n"
    "  --version              print the version and exit\n"
    "  -h, --help             this text\n"
    "A progress line on stderr: duration, samples, lost samples, disk used. magheadd publishes RAW\n"
    "only with lcm.publish_raw or after CMD_PUBLISH_RAW; without it the session holds IMU messages.\n"
    "Exit codes: 0 a complete session, 1 LCM or a write failed, 2 bad command line or folder.\n";

// The channels recorded, after the prefix.
constexpr std::array kChannels{"RAW", "IMU", "HEADING", "CALIBRATION", "STATUS", "APPLIED"};
constexpr int kQueueCapacity = 1 << 16;  // messages; about 50 s of a 400 Hz daemon

struct LogOptions {
    std::string session_dir;
    std::string lcm_url = settings::kDefaultLcmUrl;
    std::string channel_prefix = settings::kDefaultChannelPrefix;
    std::string config_path;
    std::string calibration_path;
    double rotate_mb = 0.0;
    double rotate_s = 0.0;
    double duration_s = 0.0;
    double exit_when_idle_s = 0.0;
    bool quiet = false;
    bool help = false;
    bool version = false;
};

// A YAML double-quoted scalar.
std::string quoted(const std::string& text) {
    std::string out = "\"";
    for (const char c : text) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += c;
        } else if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) {
            char escaped[8];
            std::snprintf(escaped, sizeof escaped, "\\x%02x",
                          static_cast<unsigned>(static_cast<unsigned char>(c)));
            out += escaped;
        } else {
            out += c;
        }
    }
    return out + "\"";
}

// Writes `text` to PATH.partial, fsyncs it and renames it to PATH: never a half-written PATH.
std::string writeWhole(const fs::path& path, const std::string& text) {
    const std::string partial = path.string() + session::kPartialSuffix;
    const int fd = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return partial + ": " + std::strerror(errno);
    std::size_t done = 0;
    while (done < text.size()) {
        const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
        if (n < 0) {
            if (errno == EINTR) continue;
            const std::string error = partial + ": " + std::strerror(errno);
            ::close(fd);
            return error;
        }
        done += static_cast<std::size_t>(n);
    }
    const bool synced = ::fsync(fd) == 0;
    if (::close(fd) != 0 || !synced) return partial + ": " + std::strerror(errno);
    std::error_code error;
    fs::rename(partial, path, error);
    return error ? path.string() + ": " + error.message() : std::string();
}

// Creates the session folder, or takes an empty one; why not otherwise.
std::string prepareFolder(const std::string& dir) {
    std::error_code error;
    const fs::file_status status = fs::status(dir, error);
    if (fs::exists(status)) {
        if (!fs::is_directory(status)) return dir + ": exists and is not a folder";
        if (!fs::is_empty(dir, error))
            return dir + ": not empty (a session is never written over: name a new folder)";
        return {};
    }
    const fs::path parent = fs::absolute(dir, error).parent_path();
    if (!fs::is_directory(parent, error))
        return dir + ": its parent folder " + parent.string() + " does not exist";
    if (!fs::create_directory(dir, error)) return dir + ": cannot create it: " + error.message();
    return {};
}

class Recorder {
public:
    Recorder(const LogOptions& options) : options_(options), dir_(options.session_dir) {}

    std::string openNextLog() {
        if (const std::string error = closeLog(); !error.empty()) return error;
        const std::string name = session::logName(static_cast<int>(logs_.size()));
        const std::string partial = (dir_ / name).string() + session::kPartialSuffix;
        log_ = std::make_unique<lcm::LogFile>(partial, "w");
        if (!log_->good()) return partial + ": cannot open for writing";
        logs_.push_back(name);
        log_opened_ = Clock::now();
        log_bytes_ = 0;
        return {};
    }

    // Flushes, fsyncs and renames the current log to its name.
    std::string closeLog() {
        if (!log_) return {};
        std::FILE* file = log_->getFilePtr();
        const bool flushed = std::fflush(file) == 0 && ::fsync(::fileno(file)) == 0;
        log_.reset();
        const fs::path path = dir_ / logs_.back();
        std::error_code error;
        fs::rename(path.string() + session::kPartialSuffix, path, error);
        if (!flushed) return path.string() + ": " + std::strerror(errno);
        return error ? path.string() + ": " + error.message() : std::string();
    }

    void onMessage(const lcm::ReceiveBuffer* buffer, const std::string& channel) {
        if (!write_error_.empty()) return;
        if (rotationDue()) {
            if (std::string error = openNextLog(); !error.empty()) {
                write_error_ = std::move(error);
                return;
            }
        }
        lcm::LogEvent event{};
        event.eventnum = event_number_++;
        event.timestamp = buffer->recv_utime;
        event.channel = channel;
        event.datalen = static_cast<std::int32_t>(buffer->data_size);
        event.data = buffer->data;
        if (log_->writeEvent(&event) != 0) {
            write_error_ = (dir_ / logs_.back()).string() + ": write failed (disk full?)";
            return;
        }
        // An event: sync word, event number, timestamp, two lengths, channel, data.
        const std::uint64_t size = 4 + 8 + 8 + 4 + 4 + channel.size() + buffer->data_size;
        log_bytes_ += size;
        bytes_written_ += size;
        ++messages_[channel.substr(options_.channel_prefix.size())];
        if (first_utime_ == 0) first_utime_ = buffer->recv_utime;
        last_utime_ = buffer->recv_utime;
        note(channel, buffer);
    }

    std::string writeSession(const std::string& end_reason, std::int64_t start_utime, std::int64_t end_utime,
                             const std::string& config_copy, const std::string& calibration_copy) const {
        std::string text;
        auto line = [&text](const std::string& key, const std::string& value) {
            text += key + ": " + value + "\n";
        };
        line("format", "maghead-session 1");
        line("channel_prefix", quoted(options_.channel_prefix));
        line("device_id",
             quoted(status_ ? settings::formatDeviceId(static_cast<std::uint64_t>(status_->device_id)) : ""));
        line("product_code", quoted(status_ ? status_->product_code : ""));
        line("firmware", quoted(status_ ? status_->firmware : ""));
        line("device", quoted(status_ ? status_->device : ""));
        text += "versions:\n  maghead-log: " + quoted(std::string(versionLine("maghead-log"))) + "\n";
        line("start_utc", quoted(settings::isoUtc(start_utime)));
        line("end_utc", quoted(settings::isoUtc(end_utime)));
        line("start_utime", std::to_string(start_utime));
        line("end_utime", std::to_string(end_utime));
        line("end", end_reason);
        text += "logs:\n";
        for (const auto& name : logs_) text += "  - " + name + "\n";
        line("config", config_copy.empty() ? "null" : quoted(config_copy));
        line("calibration", calibration_copy.empty() ? "null" : quoted(calibration_copy));
        text += "messages:\n";
        for (const char* name : kChannels) {
            const auto found = messages_.find(name);
            text += std::string("  ") + name + ": " +
                    std::to_string(found == messages_.end() ? 0 : found->second) + "\n";
        }
        line("samples", std::to_string(samples()));
        line("lost_samples", std::to_string(lostSamples()));
        line("raw_messages_missing", std::to_string(raw_missing_));
        line("bytes", std::to_string(bytes_written_));
        return writeWhole(dir_ / session::kSessionFile, text);
    }

    // On a terminal one line rewritten in place; into a file or a pipe, whole lines.
    void printProgress(bool on_terminal) const {
        const double seconds = static_cast<double>(last_utime_ - first_utime_) / 1e6;
        std::fprintf(stderr,
                     "%smaghead-log: %7.1f s  %8" PRId64 " samples  %6" PRId64 " lost  %8.2f MB  %zu file%s ",
                     on_terminal ? "\r" : "", first_utime_ ? seconds : 0.0, samples(), lostSamples(),
                     static_cast<double>(bytes_written_) / 1e6, logs_.size(), logs_.size() == 1 ? "" : "s");
        if (!on_terminal) std::fputc('\n', stderr);
        std::fflush(stderr);
    }

    const std::string& writeError() const { return write_error_; }
    std::int64_t samples() const {
        const auto found = messages_.find("IMU");
        return found == messages_.end() ? 0 : found->second;
    }
    // Lost at the device (packet-counter gaps, as the IMU messages say) since the first message.
    std::int64_t lostSamples() const { return lost_samples_; }

private:
    bool rotationDue() const {
        if (!log_) return true;
        if (options_.rotate_mb > 0.0 && static_cast<double>(log_bytes_) >= options_.rotate_mb * 1e6)
            return true;
        return options_.rotate_s > 0.0 &&
               Clock::now() - log_opened_ >= std::chrono::duration<double>(options_.rotate_s);
    }

    void note(const std::string& channel, const lcm::ReceiveBuffer* buffer) {
        const std::string name = channel.substr(options_.channel_prefix.size());
        if (name == "STATUS") {
            status_t status;
            if (wire::decode(buffer->data, buffer->data_size, status)) status_ = std::move(status);
        } else if (name == "IMU") {
            imu_sample_t imu{};
            if (wire::decode(buffer->data, buffer->data_size, imu)) lost_samples_ += imu.lost_samples;
        } else if (name == "RAW") {
            raw_t raw;
            if (!wire::decode(buffer->data, buffer->data_size, raw)) return;
            if (next_raw_sequence_ && raw.sequence > *next_raw_sequence_)
                raw_missing_ += raw.sequence - *next_raw_sequence_;
            next_raw_sequence_ = raw.sequence + 1;
        }
    }

    const LogOptions& options_;
    fs::path dir_;
    std::unique_ptr<lcm::LogFile> log_;
    std::vector<std::string> logs_;
    Clock::time_point log_opened_{};
    std::uint64_t log_bytes_ = 0;
    std::uint64_t bytes_written_ = 0;
    std::int64_t event_number_ = 0;
    std::map<std::string, std::int64_t> messages_;
    std::int64_t first_utime_ = 0, last_utime_ = 0;
    std::optional<status_t> status_;
    std::int64_t lost_samples_ = 0;
    std::optional<std::int64_t> next_raw_sequence_;
    std::int64_t raw_missing_ = 0;
    std::string write_error_;
};

// Copies a file the user named into the session (as `name`); why not when it fails.
std::string copyInto(const fs::path& dir, const std::string& source, const char* name) {
    const settings::UserFile file = settings::readUserFile(source, 1 << 20);
    if (!file.error.empty()) return file.error;
    return writeWhole(dir / name, file.text);
}

std::string regexEscaped(const std::string& text) {
    std::string out;
    for (const char c : text) {
        if (std::string_view("\\^$.|?*+()[]{}").find(c) != std::string_view::npos) out += '\\';
        out += c;
    }
    return out;
}

int run(int argc, char** argv) {
    LogOptions options;
    settings::CommandLine command_line;
    command_line.text("--lcm-url", &options.lcm_url);
    command_line.text("--channel-prefix", &options.channel_prefix);
    command_line.text("--config", &options.config_path);
    command_line.text("--calibration", &options.calibration_path);
    command_line.number("--rotate-mb", &options.rotate_mb, 0.0, 1e6);
    command_line.number("--rotate-s", &options.rotate_s, 0.0, 1e9);
    command_line.number("--duration", &options.duration_s, 0.0, 1e9);
    command_line.number("--exit-when-idle", &options.exit_when_idle_s, 0.0, 86400.0);
    command_line.flag("--quiet", &options.quiet);
    command_line.versionAndHelp(&options.version, &options.help);
    std::vector<std::string> positionals;
    command_line.positional(&positionals);
    if (!command_line.parse(argc, argv)) {
        std::fprintf(stderr, "maghead-log: %s\n%s", command_line.error().c_str(), kUsage);
        return 2;
    }
    if (options.help) {
        std::fputs(kUsage, stdout);
        return 0;
    }
    if (options.version) {
        std::printf("%s\n", versionLine("maghead-log").c_str());
        return 0;
    }
    if (positionals.size() != 1) {
        std::fprintf(stderr, "maghead-log: name one session folder (%zu given)\n%s", positionals.size(),
                     kUsage);
        return 2;
    }
    options.session_dir = positionals.front();
    for (const std::string* path : {&options.config_path, &options.calibration_path}) {
        if (path->empty()) continue;
        if (const std::string problem = settings::checkUserFile(*path); !problem.empty()) {
            std::fprintf(stderr, "maghead-log: %s\n", problem.c_str());
            return 2;
        }
    }
    if (const std::string problem = prepareFolder(options.session_dir); !problem.empty()) {
        std::fprintf(stderr, "maghead-log: %s\n", problem.c_str());
        return 2;
    }
    const fs::path dir = options.session_dir;
    std::string config_copy, calibration_copy;  // their names in the session, empty when none given
    const struct {
        const std::string& source;
        const char* name;
        std::string& copy;
    } copies[] = {{options.config_path, session::kConfigCopy, config_copy},
                  {options.calibration_path, session::kCalibrationCopy, calibration_copy}};
    for (const auto& file : copies) {
        if (file.source.empty()) continue;
        if (const std::string error = copyInto(dir, file.source, file.name); !error.empty()) {
            std::fprintf(stderr, "maghead-log: %s\n", error.c_str());
            return 1;
        }
        file.copy = file.name;
    }

    SignalWatch signals;  // before lcm::LCM: its threads must not take SIGINT/SIGTERM
    if (!signals.good()) {
        std::perror("maghead-log: signalfd");
        return 1;
    }
    lcm::LCM lcm(options.lcm_url);
    if (!lcm.good()) {
        std::fprintf(stderr, "maghead-log: cannot open LCM at '%s'\n", options.lcm_url.c_str());
        return 1;
    }
    Recorder recorder(options);
    if (const std::string error = recorder.openNextLog(); !error.empty()) {
        std::fprintf(stderr, "maghead-log: %s\n", error.c_str());
        return 1;
    }
    std::string names;
    for (const char* name : kChannels) names += (names.empty() ? "" : "|") + std::string(name);
    const std::string channels = regexEscaped(options.channel_prefix) + "(" + names + ")";
    // LCM drops what waits beyond a subscription's queue (30 messages by default): RAW, IMU and
    // HEADING come in bursts of three per sample, and a disk write may hold the loop up.
    lcm.subscribe(channels, &Recorder::onMessage, &recorder)->setQueueCapacity(kQueueCapacity);
    std::fprintf(stderr, "maghead-log: recording %s into %s\n", channels.c_str(),
                 options.session_dir.c_str());

    const std::int64_t start_utime = unixTimeUs();
    const Clock::time_point start = Clock::now();
    Clock::time_point next_progress = start;
    const bool progress = !options.quiet;
    const bool on_terminal = ::isatty(STDERR_FILENO) == 1;
    const auto progress_interval = std::chrono::milliseconds(on_terminal ? 500 : 10'000);
    std::string end_reason = "signal";
    std::int64_t samples_seen = 0;
    Clock::time_point last_sample_seen = start;
    while (recorder.writeError().empty()) {
        const Clock::time_point now = Clock::now();
        if (options.duration_s > 0.0 && now - start >= std::chrono::duration<double>(options.duration_s)) {
            end_reason = "duration";
            break;
        }
        if (recorder.samples() != samples_seen) {
            samples_seen = recorder.samples();
            last_sample_seen = now;
        }
        if (options.exit_when_idle_s > 0.0 && samples_seen > 0 &&
            now - last_sample_seen >= std::chrono::duration<double>(options.exit_when_idle_s)) {
            end_reason = "idle";
            break;
        }
        if (progress && now >= next_progress) {
            recorder.printProgress(on_terminal);
            next_progress = now + progress_interval;
        }
        if (waitAndHandle(lcm, signals, std::chrono::milliseconds(100)) == Wake::signal) break;
    }
    const std::int64_t end_utime = unixTimeUs();
    if (progress) {
        recorder.printProgress(on_terminal);
        if (on_terminal) std::fputc('\n', stderr);
    }
    std::string error = recorder.writeError();
    if (const std::string closed = recorder.closeLog(); error.empty()) error = closed;
    if (error.empty())
        error = recorder.writeSession(end_reason, start_utime, end_utime, config_copy, calibration_copy);
    if (!error.empty()) {
        std::fprintf(stderr, "maghead-log: %s; the session in %s is incomplete (no session.yaml)\n",
                     error.c_str(), options.session_dir.c_str());
        return 1;
    }
    std::fprintf(stderr, "maghead-log: session complete in %s: %" PRId64 " samples, %" PRId64 " lost\n",
                 options.session_dir.c_str(), recorder.samples(), recorder.lostSamples());
    return 0;
}

}  // namespace
}  // namespace maghead::tools

int main(int argc, char** argv) {
    return maghead::tools::run(argc, argv);
}
