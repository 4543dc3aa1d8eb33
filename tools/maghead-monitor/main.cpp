// maghead-monitor: what gpsmon/cgps are to gpsd, for magheadd. Subscribes to <prefix>HEADING,
// <prefix>STATUS and <prefix>CALIBRATION, prints a live table, and with a truth file scores the
// heading against it (RMSE and max error, all samples and after a warm-up).
#include <unistd.h>

#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>

#include "command_line.hpp"
#include "config.hpp"
#include "common/angles.hpp"
#include "common/revision.hpp"
#include "lcm_wait.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/status_t.hpp"
#include "truth_table.hpp"
#include "wire.hpp"
#include "words.hpp"

namespace maghead::tools {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "Usage: maghead-monitor [options]\n"
    "Live table of magheadd's heading and status; with --truth, the heading error and a summary.\n"
    "\n"
    "  --lcm-url URL              LCM provider (default udpm://239.255.76.67:7667?ttl=0)\n"
    "  --channel-prefix P         channel prefix (default MAGHEAD_)\n"
    "  --interval-ms N            one table line per N ms (default 500)\n"
    "  --truth FILE               truth CSV (columns t_s and heading_deg at least)\n"
    "  --truth-offset-s S         device time in s at truth t_s = 0 (default 0):\n"
    "                             truth time = heading_t.device_time_us / 1e6 - S\n"
    "  --truth-time-column NAME   time column of the truth file (default t_s)\n"
    "  --truth-time-unit s|us     its unit (default s). maghead-sim's truth also has device_time_us:\n"
    "                             --truth-time-column device_time_us --truth-time-unit us needs no\n"
    "                             offset, whatever the device's first SampleTimeFine\n"
    "  --truth-heading-column N   heading column of the truth file (default heading_deg)\n"
    "  --compare true|magnetic    which heading to score against truth (default true)\n"
    "  --skip-s S                 warm-up: the second figures leave out the truth's first S seconds\n"
    "  --heading-stage-only       score only estimates of stage 2 (STAGE_HEADING)\n"
    "  --duration S               stop after S seconds (default: no limit)\n"
    "  --idle S                   stop when no heading has come for S seconds (default: no limit)\n"
    "  --summary-only             no live table, only the summary at the end\n"
    "  --json                     the summary as one JSON line instead of text\n"
    "  --version                  print the version and exit\n"
    "  -h, --help                 this text\n"
    "Ends on --duration, --idle, SIGINT or SIGTERM. Exit codes: 0 done, 1 no heading message\n"
    "received (or LCM failed), 2 bad command line or truth file. Ended by a signal: always 0.\n";

struct MonitorOptions {
    std::string lcm_url = settings::kDefaultLcmUrl;
    std::string channel_prefix = settings::kDefaultChannelPrefix;
    double interval_ms = 500.0;
    std::string truth_path;
    double truth_offset_s = 0.0;
    std::string truth_time_column = "t_s";
    std::string truth_heading_column = "heading_deg";
    std::string truth_time_unit = "s";
    std::string compare = "true";
    double skip_s = 0.0;
    bool heading_stage_only = false;
    double duration_s = 0.0;
    double idle_s = 0.0;
    bool summary_only = false;
    bool json = false;
    bool help = false;
    bool version = false;
};

std::string jsonNumber(double value) {
    if (!std::isfinite(value)) return "null";
    char text[40];
    std::snprintf(text, sizeof text, "%.10g", value);
    return text;
}

std::string jsonString(const std::string& value) {
    std::string quoted = "\"";
    for (const char c : value) {
        if (c == '"' || c == '\\') {
            quoted += '\\';
            quoted += c;
        } else if (static_cast<unsigned char>(c) < 0x20) {
            char escaped[8];
            std::snprintf(escaped, sizeof escaped, "\\u%04x", static_cast<unsigned>(c));
            quoted += escaped;
        } else {
            quoted += c;
        }
    }
    return quoted + "\"";
}

class Monitor {
public:
    Monitor(const MonitorOptions& options, const TruthTable* truth)
        : options_(options), compare_magnetic_(options.compare == "magnetic") {
        if (truth) truth_.emplace(*truth);
    }

    // The per-message path: decode on the stack (heading_t has no strings), score, keep the latest.
    static void onHeadingRaw(const lcm_recv_buf_t* buffer, const char*, void* self) {
        heading_t heading{};
        if (!maghead::wire::decode(buffer->data, buffer->data_size, heading)) {
            ++static_cast<Monitor*>(self)->malformed_;
            return;
        }
        static_cast<Monitor*>(self)->onHeading(heading);
    }

    void onStatus(const lcm::ReceiveBuffer* buffer, const std::string&) {
        status_t message;
        if (!maghead::wire::decode(buffer->data, buffer->data_size, message)) {
            ++malformed_;
            return;
        }
        const status_t* status = &message;
        if (!options_.summary_only && (!status_ || status_->link_state != status->link_state)) {
            std::printf("# link %s: device '%s' %s firmware %s, id %08" PRIX64 "\n",
                        std::string(linkStateWords(status->link_state)).c_str(), status->device.c_str(),
                        status->product_code.empty() ? "(not identified)" : status->product_code.c_str(),
                        status->firmware.empty() ? "-" : status->firmware.c_str(),
                        static_cast<std::uint64_t>(status->device_id));
            std::fflush(stdout);
        }
        status_ = *status;
        ++status_messages_;
    }

    void onCalibration(const lcm::ReceiveBuffer* buffer, const std::string&) {
        calibration_t message;
        if (!maghead::wire::decode(buffer->data, buffer->data_size, message)) {
            ++malformed_;
            return;
        }
        const calibration_t* calibration = &message;
        ++calibration_messages_;
        const bool changed = !last_calibration_state_ || *last_calibration_state_ != calibration->state ||
                             last_calibration_axis_ != calibration->axis_up ||
                             last_calibration_message_ != calibration->message;
        last_calibration_state_ = calibration->state;
        last_calibration_axis_ = calibration->axis_up;
        last_calibration_message_ = calibration->message;
        if (options_.summary_only || !changed) return;
        const std::string_view axis = axisName(calibration->axis_up);
        std::printf("# calibration %s%s%s, progress x %.2f y %.2f z %.2f: %s\n",
                    std::string(calibrationStateWords(calibration->state)).c_str(),
                    axis.empty() ? "" : ", axis ", std::string(axis).c_str(), calibration->axis_progress[0],
                    calibration->axis_progress[1], calibration->axis_progress[2],
                    calibration->message.c_str());
        std::fflush(stdout);
    }

    void printRowIfNew() {
        if (options_.summary_only || heading_messages_ == printed_heading_messages_) return;
        printed_heading_messages_ = heading_messages_;
        if (rows_printed_ % 25 == 0) printHeader();
        ++rows_printed_;
        const heading_t& h = latest_;
        std::printf("%11.3f %8.2f %8.2f %7.2f", static_cast<double>(h.device_time_us) * 1e-6,
                    h.heading_true_deg, h.heading_magnetic_deg, h.heading_std_deg);
        if (truth_) {
            if (latest_error_) {
                std::printf(" %+8.2f", *latest_error_);
            } else {
                std::printf(" %8s", "-");
            }
        }
        std::printf(" %9.2f %9.2f %6s %6s  %-11s %-15s |", h.roll_deg, h.pitch_deg,
                    h.is_static ? "yes" : "no", h.calibrated ? "yes" : "NO",
                    std::string(stageWords(h.stage)).c_str(),
                    h.gyro_only ? "GYRO ONLY" : std::string(magStatusWords(h.mag_status)).c_str());
        if (status_) {
            const status_t& s = *status_;
            std::printf(" %7.1f %9" PRId64 " %7" PRId64 " %6" PRId64 " %7" PRId64 " %6" PRId64 " %8.0f\n",
                        s.sample_rate_hz, s.frames, s.checksum_errors, s.lost_samples, s.queue_overruns,
                        s.reconnects, s.latency_p99_us);
        } else {
            std::printf(" %7s %9s %7s %6s %7s %6s %8s\n", "-", "-", "-", "-", "-", "-", "-");
        }
        std::fflush(stdout);
    }

    void printSummary(const char* end_reason) const {
        if (options_.json) {
            printJsonSummary(end_reason);
        } else {
            printTextSummary(end_reason);
        }
        std::fflush(stdout);
    }

    /// A hint on stderr when no heading fell within the truth's time span: the offset is wrong.
    void warnIfNothingScored() const {
        if (!truth_ || heading_messages_ == 0 || outside_truth_ < heading_messages_) return;
        std::fprintf(
            stderr,
            "maghead-monitor: no heading fell within the truth's time span %.3f .. %.3f s; device time "
            "ran %.3f .. %.3f s: check --truth-offset-s (now %g)\n",
            truth_->firstTime(), truth_->lastTime(), first_device_time_s_, last_device_time_s_,
            options_.truth_offset_s);
    }

    std::int64_t headingMessages() const { return heading_messages_; }
    Clock::time_point lastHeadingTime() const { return last_heading_time_; }

private:
    void onHeading(const heading_t& heading) {
        latest_ = heading;
        ++heading_messages_;
        last_heading_time_ = Clock::now();
        const double device_time_s = static_cast<double>(heading.device_time_us) * 1e-6;
        if (heading_messages_ == 1) first_device_time_s_ = device_time_s;
        last_device_time_s_ = device_time_s;
        if (!truth_) return;
        latest_error_.reset();
        const double truth_time_s = device_time_s - options_.truth_offset_s;
        const std::optional<double> truth_deg = truth_->headingAt(truth_time_s);
        if (!truth_deg) {
            ++outside_truth_;
            return;
        }
        const double estimate_deg =
            compare_magnetic_ ? heading.heading_magnetic_deg : heading.heading_true_deg;
        const double error_deg = wrapDeg180(estimate_deg - *truth_deg);
        latest_error_ = error_deg;
        if (options_.heading_stage_only && heading.stage != heading_t::STAGE_HEADING) {
            ++not_scored_stage_;
            return;
        }
        all_.add(error_deg);
        if (truth_time_s - truth_->firstTime() >= options_.skip_s) after_skip_.add(error_deg);
    }

    void printHeader() const {
        std::printf("%11s %8s %8s %7s", "dev_time_s", "true_deg", "mag_deg", "std_deg");
        if (truth_) std::printf(" %8s", "err_deg");
        std::printf(" %9s %9s %6s %6s  %-11s %-15s | %7s %9s %7s %6s %7s %6s %8s\n", "roll_deg", "pitch_deg",
                    "static", "calib", "stage", "mag", "rate_hz", "frames", "chk_err", "lost", "overrun",
                    "reconn", "p99_us");
    }

    void printTextSummary(const char* end_reason) const {
        std::printf("summary (ended by %s)\n", end_reason);
        std::printf("  heading messages   %" PRId64, heading_messages_);
        if (heading_messages_ > 0) {
            std::printf(", device time %.3f .. %.3f s", first_device_time_s_, last_device_time_s_);
        }
        std::printf("\n  status messages    %" PRId64 "\n", status_messages_);
        std::printf("  calibration msgs   %" PRId64 "\n", calibration_messages_);
        if (truth_) {
            std::printf("  truth              %s (%s heading), %" PRId64 " outside its time span",
                        options_.truth_path.c_str(), compare_magnetic_ ? "magnetic" : "true", outside_truth_);
            if (options_.heading_stage_only)
                std::printf(", %" PRId64 " not in stage heading", not_scored_stage_);
            std::printf("\n  heading error      samples %zu, rmse %.6f deg, max %.6f deg\n", all_.count,
                        all_.rmse(), all_.max_abs);
            std::printf("  after %.1f s        samples %zu, rmse %.6f deg, max %.6f deg\n", options_.skip_s,
                        after_skip_.count, after_skip_.rmse(), after_skip_.max_abs);
        }
        if (status_) {
            const status_t& s = *status_;
            std::printf("  last status        link %s, rate %.1f Hz, frames %" PRId64
                        ", checksum errors %" PRId64 ", lost samples %" PRId64 ", overruns %" PRId64
                        ", reconnects %" PRId64 ", latency p99 %.0f us\n",
                        std::string(linkStateWords(s.link_state)).c_str(), s.sample_rate_hz, s.frames,
                        s.checksum_errors, s.lost_samples, s.queue_overruns, s.reconnects, s.latency_p99_us);
            std::printf("  calibration        %s, its part of the heading std %.1f deg\n",
                        s.calibrated ? "in use" : "NONE: the heading may be far off",
                        s.calibration_heading_std_deg);
            if (s.gyro_only)
                std::printf(
                    "  magnetometer       UNUSABLE since device time %.3f s (%s): the heading is from the "
                    "gyro alone\n",
                    static_cast<double>(s.gyro_only_since_us) * 1e-6,
                    std::string(magStatusWords(s.gyro_only_reason)).c_str());
            else
                std::printf("  magnetometer       in use\n");
            if (s.learning)
                std::printf("  learning           car's iron %s (predicts %.1f deg), %" PRId64
                            " course observations, misalignment %.2f +- %.2f deg (%s)\n",
                            s.learning_applied ? "in use" : "not yet in use", s.learning_heading_std_deg,
                            s.course_observations, s.misalignment_deg, s.misalignment_std_deg,
                            s.misalignment_applied ? "applied to the heading" : "not applied");
        }
        if (malformed_ > 0) std::printf("  malformed          %" PRId64 " messages (dropped)\n", malformed_);
    }

    void printJsonSummary(const char* end_reason) const {
        std::string line = "{\"end\":" + jsonString(end_reason);
        auto add = [&line](const char* key, const std::string& value) {
            line += ",\"";
            line += key;
            line += "\":";
            line += value;
        };
        auto count = [](std::int64_t value) { return std::to_string(value); };
        add("heading_messages", count(heading_messages_));
        add("status_messages", count(status_messages_));
        add("calibration_messages", count(calibration_messages_));
        add("malformed_messages", count(malformed_));
        add("first_device_time_s", heading_messages_ ? jsonNumber(first_device_time_s_) : "null");
        add("last_device_time_s", heading_messages_ ? jsonNumber(last_device_time_s_) : "null");
        if (truth_) {
            add("truth", jsonString(options_.truth_path));
            add("compare", jsonString(compare_magnetic_ ? "magnetic" : "true"));
            add("outside_truth", count(outside_truth_));
            add("not_scored_stage", count(not_scored_stage_));
            add("samples", count(static_cast<std::int64_t>(all_.count)));
            add("rmse_deg", jsonNumber(all_.rmse()));
            add("max_abs_error_deg", jsonNumber(all_.count ? all_.max_abs : std::nan("")));
            add("skip_s", jsonNumber(options_.skip_s));
            add("after_skip_samples", count(static_cast<std::int64_t>(after_skip_.count)));
            add("after_skip_rmse_deg", jsonNumber(after_skip_.rmse()));
            add("after_skip_max_abs_error_deg",
                jsonNumber(after_skip_.count ? after_skip_.max_abs : std::nan("")));
        } else {
            add("truth", "null");
        }
        if (status_) {
            const status_t& s = *status_;
            add("link_state", jsonString(std::string(linkStateWords(s.link_state))));
            add("sample_rate_hz", jsonNumber(s.sample_rate_hz));
            add("frames", count(s.frames));
            add("checksum_errors", count(s.checksum_errors));
            add("bytes_discarded", count(s.bytes_discarded));
            add("decode_errors_device", count(s.decode_errors));
            add("lost_samples", count(s.lost_samples));
            add("queue_overruns", count(s.queue_overruns));
            add("reconnects", count(s.reconnects));
            add("calibrated", s.calibrated ? "true" : "false");
            add("calibration_heading_std_deg", jsonNumber(s.calibration_heading_std_deg));
            add("gyro_only", s.gyro_only ? "true" : "false");
            add("gyro_only_since_s",
                s.gyro_only ? jsonNumber(static_cast<double>(s.gyro_only_since_us) * 1e-6) : "null");
            add("gyro_only_reason",
                s.gyro_only ? jsonString(std::string(magStatusWords(s.gyro_only_reason))) : "null");
            add("learning", s.learning ? "true" : "false");
            add("learning_applied", s.learning_applied ? "true" : "false");
            add("learning_heading_std_deg", s.learning ? jsonNumber(s.learning_heading_std_deg) : "null");
            add("course_observations", count(s.course_observations));
            add("misalignment_deg", s.learning ? jsonNumber(s.misalignment_deg) : "null");
            add("misalignment_std_deg", s.learning ? jsonNumber(s.misalignment_std_deg) : "null");
            add("misalignment_applied", s.misalignment_applied ? "true" : "false");
            add("latency_p50_us", jsonNumber(s.latency_p50_us));
            add("latency_p99_us", jsonNumber(s.latency_p99_us));
            add("latency_max_us", jsonNumber(s.latency_max_us));
        } else {
            add("link_state", "null");
        }
        std::printf("%s}\n", line.c_str());
    }

    const MonitorOptions& options_;
    const bool compare_magnetic_;
    std::optional<TruthInterpolator> truth_;

    heading_t latest_{};
    std::optional<double> latest_error_;
    std::int64_t heading_messages_ = 0;
    std::int64_t printed_heading_messages_ = 0;
    std::int64_t malformed_ = 0;  // messages on our channels that were not well-formed
    std::int64_t rows_printed_ = 0;
    Clock::time_point last_heading_time_ = Clock::now();
    double first_device_time_s_ = 0.0, last_device_time_s_ = 0.0;

    std::int64_t outside_truth_ = 0, not_scored_stage_ = 0;
    ErrorStats all_, after_skip_;

    std::optional<status_t> status_;
    std::int64_t status_messages_ = 0;
    std::int64_t calibration_messages_ = 0;
    std::optional<std::int8_t> last_calibration_state_;
    std::int8_t last_calibration_axis_ = 0;
    std::string last_calibration_message_;
};

int run(int argc, const char* const* argv) {
    MonitorOptions options;
    settings::CommandLine command_line;
    command_line.text("--lcm-url", &options.lcm_url);
    command_line.text("--channel-prefix", &options.channel_prefix);
    command_line.number("--interval-ms", &options.interval_ms, 10.0, 3.6e6);
    command_line.text("--truth", &options.truth_path);
    command_line.number("--truth-offset-s", &options.truth_offset_s, -1e12, 1e12);
    command_line.text("--truth-time-column", &options.truth_time_column);
    command_line.text("--truth-heading-column", &options.truth_heading_column);
    command_line.text("--truth-time-unit", &options.truth_time_unit);
    command_line.text("--compare", &options.compare);
    command_line.number("--skip-s", &options.skip_s, 0.0, 1e9);
    command_line.flag("--heading-stage-only", &options.heading_stage_only);
    command_line.number("--duration", &options.duration_s, 0.0, 1e9);
    command_line.number("--idle", &options.idle_s, 0.0, 1e9);
    command_line.flag("--summary-only", &options.summary_only);
    command_line.flag("--json", &options.json);
    command_line.versionAndHelp(&options.version, &options.help);
    if (!command_line.parse(argc, argv)) {
        std::fprintf(stderr, "maghead-monitor: %s (see --help)\n", command_line.error().c_str());
        return 2;
    }
    if (options.help) {
        std::fputs(kUsage, stdout);
        return 0;
    }
    if (options.version) {
        std::puts(versionLine("maghead-monitor").c_str());
        return 0;
    }
    if (options.compare != "true" && options.compare != "magnetic") {
        std::fprintf(stderr, "maghead-monitor: --compare: '%s' is neither 'true' nor 'magnetic'\n",
                     options.compare.c_str());
        return 2;
    }
    if (options.truth_time_unit != "s" && options.truth_time_unit != "us") {
        std::fprintf(stderr, "maghead-monitor: --truth-time-unit: '%s' is neither 's' nor 'us'\n",
                     options.truth_time_unit.c_str());
        return 2;
    }
    std::optional<TruthTable> truth;
    if (!options.truth_path.empty()) {
        TruthLoadResult loaded =
            loadTruthCsv(options.truth_path, options.truth_time_column, options.truth_heading_column,
                         options.truth_time_unit == "us" ? 1e-6 : 1.0);
        if (!loaded.table) {
            std::fprintf(stderr, "maghead-monitor: %s\n", loaded.error.c_str());
            return 2;
        }
        truth = std::move(loaded.table);
    }

    SignalWatch signals;  // before lcm::LCM: its threads must not take SIGINT/SIGTERM
    if (!signals.good()) {
        std::perror("maghead-monitor: signalfd");
        return 1;
    }
    lcm::LCM lcm(options.lcm_url);
    if (!lcm.good()) {
        std::fprintf(stderr, "maghead-monitor: cannot open LCM at '%s'\n", options.lcm_url.c_str());
        return 1;
    }
    Monitor monitor(options, truth ? &*truth : nullptr);
    const std::string heading_channel = options.channel_prefix + "HEADING";
    const std::string status_channel = options.channel_prefix + "STATUS";
    const std::string calibration_channel = options.channel_prefix + "CALIBRATION";
    lcm_subscribe(lcm.getUnderlyingLCM(), heading_channel.c_str(), &Monitor::onHeadingRaw, &monitor);
    lcm.subscribe(status_channel, &Monitor::onStatus, &monitor);
    lcm.subscribe(calibration_channel, &Monitor::onCalibration, &monitor);
    std::fprintf(stderr, "maghead-monitor: listening on %s, %s, %s at %s\n", heading_channel.c_str(),
                 status_channel.c_str(), calibration_channel.c_str(), options.lcm_url.c_str());

    using std::chrono::duration_cast;
    using std::chrono::milliseconds;
    const auto to_duration = [](double seconds) {
        return duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    };
    const Clock::time_point start = Clock::now();
    const Clock::duration interval = to_duration(options.interval_ms * 1e-3);
    Clock::time_point next_row = start + interval;
    const char* end_reason = "signal";
    while (true) {
        const Clock::time_point now = Clock::now();
        if (options.duration_s > 0.0 && now - start >= to_duration(options.duration_s)) {
            end_reason = "duration";
            break;
        }
        if (options.idle_s > 0.0 && now - monitor.lastHeadingTime() >= to_duration(options.idle_s)) {
            end_reason = "idle";
            break;
        }
        if (now >= next_row) {
            monitor.printRowIfNew();
            next_row += interval;
            if (next_row <= now) next_row = now + interval;  // after a stall, do not catch up
        }
        Clock::time_point wake = next_row;
        if (options.duration_s > 0.0) wake = std::min(wake, start + to_duration(options.duration_s));
        if (options.idle_s > 0.0)
            wake = std::min(wake, monitor.lastHeadingTime() + to_duration(options.idle_s));
        // Round up so that a wait never ends just before its deadline and spins.
        const auto wait = duration_cast<milliseconds>(wake - now + milliseconds(1) - Clock::duration(1));
        if (waitAndHandle(lcm, signals, wait) == Wake::signal) break;
    }
    monitor.printRowIfNew();
    monitor.printSummary(end_reason);
    monitor.warnIfNothingScored();
    if (monitor.headingMessages() == 0 && signals.received() == 0) {
        std::fprintf(stderr, "maghead-monitor: no message on %s\n", heading_channel.c_str());
        return 1;
    }
    return 0;
}

}  // namespace
}  // namespace maghead::tools

int main(int argc, char** argv) {
    return maghead::tools::run(argc, argv);
}
