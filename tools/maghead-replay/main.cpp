// maghead-replay: runs a recorded session through the daemon's own estimator and compares with
// the headings the daemon published during it. The RAW bytes go through the daemon's framer and
// sample stream (daemon/raw_replay.hpp), or, in a log without RAW, the IMU messages through the
// conversion an lcm: input uses; then EstimatorPipeline and lcm_codec, as on the estimator thread.
// --export writes what the session recorded as CSV files instead, for maghead-report.
#include <yaml-cpp/yaml.h>
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "calibration_store.hpp"
#include "command_line.hpp"
#include "common/revision.hpp"
#include "config.hpp"
#include "estimation/heading_filter.hpp"
#include "estimator_pipeline.hpp"
#include "lcm_codec.hpp"
#include "maghead/applied_t.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/raw_t.hpp"
#include "maghead/status_t.hpp"
#include "raw_replay.hpp"
#include "session_files.hpp"
#include "user_file.hpp"
#include "wire.hpp"

namespace maghead::tools {
namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage =
    "Usage: maghead-replay SESSION [options]\n"
    "Runs a session (a folder maghead-log wrote, or one .lcmlog file) through magheadd's estimator\n"
    "and compares with the headings recorded in it, matched by device time: prints the largest\n"
    "difference and where. The session's RAW bytes are replayed when it has them, its IMU messages\n"
    "otherwise.\n"
    "\n"
    "  --config FILE          magheadd configuration (default: the session's magheadd.yaml)\n"
    "  --calibration FILE     calibration file: its record for the device instead of each one\n"
    "                         the session applied (default: the session's own)\n"
    "  --tolerance-deg D      largest difference accepted (default 1e-9)\n"
    "  --channel-prefix P     channel prefix (default: the session's, or MAGHEAD_)\n"
    "  --imu                  replay the IMU messages even when RAW is there\n"
    "  --export DIR           replay nothing: write what the session recorded into DIR as CSV\n"
    "                         (headings.csv, field.csv, gnss.csv, calibration.csv,\n"
    "                         summary.csv: what maghead-report reads)\n"
    "  --version              print the version and exit\n"
    "  -h, --help             this text\n"
    "What magheadd did to its estimator (on <prefix>APPLIED: procedures started and aborted, filter\n"
    "resets, calibrations applied) is done again before the sample it was done before. A session\n"
    "of an older magheadd has no APPLIED: its procedures are started where its reports show, and\n"
    "the calibration file applied where its headings are first calibrated.\n"
    "Exit codes: 0 every recorded heading reproduced within the tolerance (--export: written), 1 a\n"
    "difference past it (or a recorded heading with no replayed one; --export: a write failed),\n"
    "2 bad command line, session or configuration.\n";

struct ReplayOptions {
    std::string config_path;
    std::string calibration_path;
    double tolerance_deg = 1e-9;
    std::string channel_prefix;
    std::string export_dir;
    bool imu = false;
    bool help = false;
    bool version = false;
};

struct Recording {
    std::vector<raw_t> raws;
    std::vector<imu_sample_t> imus;
    std::map<std::int64_t, heading_t> headings;  // by device time
    std::vector<calibration_t> calibrations;     // in the log's order
    std::vector<applied_t> applied;              // in the log's order
    std::optional<status_t> last_status;
    std::int64_t malformed = 0;
    std::vector<std::string> damage;  // what could not be read, one line per file
};

// Reads every event of one log; a damaged or truncated tail is said, what came before it is kept.
void readLog(const fs::path& path, const std::string& prefix, Recording& recording) {
    lcm::LogFile log(path.string(), "r");
    if (!log.good()) {
        recording.damage.push_back(path.string() + ": cannot be opened");
        return;
    }
    std::error_code error;
    const auto size = static_cast<long>(fs::file_size(path, error));
    long good_end = 0;
    std::int64_t events = 0;
    while (const lcm::LogEvent* event = log.readNextEvent()) {
        good_end = std::ftell(log.getFilePtr());
        ++events;
        if (event->channel.rfind(prefix, 0) != 0) continue;
        const std::string name = event->channel.substr(prefix.size());
        const auto bytes = static_cast<std::size_t>(event->datalen);
        bool decoded = true;
        if (name == "RAW") {
            raw_t raw;
            decoded = wire::decode(event->data, bytes, raw);
            if (decoded) recording.raws.push_back(std::move(raw));
        } else if (name == "IMU") {
            imu_sample_t imu{};
            decoded = wire::decode(event->data, bytes, imu) && daemon::plausible(imu);
            if (decoded) recording.imus.push_back(imu);
        } else if (name == "HEADING") {
            heading_t heading{};
            decoded = wire::decode(event->data, bytes, heading);
            if (decoded) recording.headings[heading.device_time_us] = heading;
        } else if (name == "CALIBRATION") {
            calibration_t calibration;
            decoded = wire::decode(event->data, bytes, calibration);
            if (decoded) recording.calibrations.push_back(std::move(calibration));
        } else if (name == "APPLIED") {
            applied_t change;
            decoded = wire::decode(event->data, bytes, change);
            if (decoded) recording.applied.push_back(std::move(change));
        } else if (name == "STATUS") {
            status_t status;
            decoded = wire::decode(event->data, bytes, status);
            if (decoded) recording.last_status = std::move(status);
        }
        if (!decoded) ++recording.malformed;
    }
    if (!error && good_end < size)
        recording.damage.push_back(path.string() + ": damaged or truncated after byte " +
                                   std::to_string(good_end) + " of " + std::to_string(size) + "; the " +
                                   std::to_string(events) + " events before it are used");
}

// The log files of a session folder in order (log-000.lcmlog, ...), or the one file given.
std::vector<fs::path> sessionLogs(const fs::path& session, std::string& problem) {
    std::vector<fs::path> logs;
    std::error_code error;
    if (fs::is_regular_file(session, error)) return {session};
    if (!fs::is_directory(session, error)) {
        problem = session.string() +
                  (fs::exists(session, error) ? ": neither a folder nor a file" : ": does not exist");
        return {};
    }
    for (int index = 0;; ++index) {
        const fs::path log = session / session::logName(index);
        const fs::path partial = log.string() + session::kPartialSuffix;
        if (fs::is_regular_file(log, error))
            logs.push_back(log);
        else if (fs::is_regular_file(partial, error))
            logs.push_back(partial);  // a recording that did not end cleanly: read what is there
        else
            break;
    }
    if (logs.empty())
        problem =
            session.string() + ": no " + session::logName(0) + " (is it a session folder of maghead-log?)";
    return logs;
}

// The device time of each sample the IMU messages recorded, by their host time (utime): what
// places a CALIBRATION report, stamped with its sample's utime, on the device's clock.
std::map<std::int64_t, std::int64_t> deviceTimeByUtime(const std::vector<imu_sample_t>& imus) {
    std::map<std::int64_t, std::int64_t> by_utime;
    for (const imu_sample_t& imu : imus) by_utime.emplace(imu.utime, imu.device_time_us);
    return by_utime;
}

std::optional<std::int64_t> deviceTimeOf(const std::map<std::int64_t, std::int64_t>& by_utime,
                                         std::int64_t utime) {
    const auto found = by_utime.find(utime);
    if (found == by_utime.end()) return std::nullopt;
    return found->second;
}

bool procedureRunning(std::int8_t state) {
    return state == calibration_t::STATE_WAIT_STATIC || state == calibration_t::STATE_HOLDING ||
           state == calibration_t::STATE_MOVE;
}

struct ProcedureStart {
    std::int64_t device_time_us = 0;
    std::int8_t procedure = calibration_t::PROCEDURE_THREE_AXIS;
};

// Where the recorded procedures started: the first report of each run of running states (a
// procedure reports on the sample it starts on). Answers to refused commands are no state.
std::vector<ProcedureStart> procedureStarts(const Recording& recording,
                                            const std::map<std::int64_t, std::int64_t>& by_utime,
                                            std::int64_t& unplaced) {
    std::vector<ProcedureStart> starts;
    bool running = false;
    unplaced = 0;
    for (const calibration_t& report : recording.calibrations) {
        if (report.refused_command_utime != 0) continue;
        const bool now_running = procedureRunning(report.state);
        if (now_running && !running) {
            if (const auto device_time_us = deviceTimeOf(by_utime, report.utime))
                starts.push_back({*device_time_us, report.procedure});
            else
                ++unplaced;  // its sample's IMU message was lost on the bus
        }
        running = now_running;
    }
    return starts;
}

// A session of an older magheadd (no APPLIED channel): the changes it made, from its reports. The
// procedures started on the sample of their first report; the calibration file's record was
// applied where the recorded headings are first calibrated (the live daemon read the file on its
// LCM thread, a few samples into the run), unless a procedure of the session calibrated first.
std::vector<applied_t> inferChanges(const Recording& recording, const std::string& calibration_path,
                                    std::uint64_t device_id) {
    std::vector<applied_t> changes;
    std::int64_t unplaced_starts = 0;
    const std::vector<ProcedureStart> starts =
        procedureStarts(recording, deviceTimeByUtime(recording.imus), unplaced_starts);
    if (unplaced_starts > 0)
        std::fprintf(stderr,
                     "maghead-replay: %" PRId64
                     " calibration procedures started on a sample whose IMU message is not in the "
                     "log: they are not started again, and the replay differs from there\n",
                     unplaced_starts);
    std::optional<std::int64_t> calibrated_from_us;
    for (const auto& [device_time_us, heading] : recording.headings)
        if (heading.calibrated) {
            calibrated_from_us = device_time_us;
            break;
        }
    if (calibrated_from_us && !starts.empty() && starts.front().device_time_us <= *calibrated_from_us)
        calibrated_from_us.reset();
    if (calibrated_from_us) {
        if (calibration_path.empty()) {
            std::fprintf(stderr,
                         "maghead-replay: the recorded headings are calibrated, but the session has no "
                         "calibration file and --calibration names none: running uncalibrated\n");
        } else if (settings::CalibrationLookup lookup =
                       settings::findCalibration(calibration_path, device_id);
                   !lookup.record) {
            std::fprintf(stderr, "maghead-replay: %s; running uncalibrated\n", lookup.reason.c_str());
        } else {
            applied_t apply{};
            apply.device_time_us = *calibrated_from_us;
            apply.device_id = static_cast<std::int64_t>(device_id);
            apply.action = applied_t::ACTION_APPLY_CALIBRATION;
            apply.argument = settings::formatCalibrationFile(*lookup.record);
            changes.push_back(std::move(apply));
        }
    }
    for (const ProcedureStart& start : starts) {
        applied_t change{};
        change.device_time_us = start.device_time_us;
        change.device_id = static_cast<std::int64_t>(device_id);
        change.action = applied_t::ACTION_START_CALIBRATION;
        change.argument = start.procedure == calibration_t::PROCEDURE_VEHICLE ? daemon::kVehicleProcedure
                                                                              : daemon::kThreeAxisProcedure;
        changes.push_back(std::move(change));
    }
    std::stable_sort(changes.begin(), changes.end(), [](const applied_t& a, const applied_t& b) {
        return a.device_time_us < b.device_time_us;
    });
    return changes;
}

// The words maghead-offline writes for a reading's fate (estimation::toString), from heading_t's.
const char* magStatusWord(std::int8_t status) {
    using estimation::MagStatus;
    switch (status) {
        case heading_t::MAG_USED:
            return estimation::toString(MagStatus::kUsed);
        case heading_t::MAG_ABSENT:
            return estimation::toString(MagStatus::kNoSample);
        case heading_t::MAG_REJECTED_NORM:
            return estimation::toString(MagStatus::kRejectedNorm);
        case heading_t::MAG_REJECTED_DIP:
            return estimation::toString(MagStatus::kRejectedDip);
        case heading_t::MAG_REJECTED_INNOVATION:
            return estimation::toString(MagStatus::kRejectedInnovation);
        case heading_t::MAG_RECOVERING:
            return "recovering";
        case heading_t::MAG_WITHHELD:
            return estimation::toString(MagStatus::kWithheld);
    }
    return "unknown";
}

// A CSV field: quoted when it holds a comma, a quote or a line break.
std::string csvField(const std::string& text) {
    if (text.find_first_of(",\"\n") == std::string::npos) return text;
    std::string out = "\"";
    for (const char c : text) {
        if (c == '"') out += '"';
        out += c == '\n' ? ' ' : c;
    }
    return out + "\"";
}

// The calibration the modulus "after calibration" is drawn with: the session's calibration file's
// record for the device, else the last three-axis result the session recorded.
struct FieldCalibration {
    std::optional<estimation::Calibration> calibration;
    std::string source;  // said in summary.csv
};

FieldCalibration fieldCalibration(const Recording& recording, const std::string& calibration_path,
                                  std::uint64_t device_id) {
    FieldCalibration chosen;
    std::string why_not_file;
    if (!calibration_path.empty()) {
        settings::CalibrationLookup lookup = settings::findCalibration(calibration_path, device_id);
        if (lookup.record) {
            chosen.calibration = settings::toEstimatorCalibration(*lookup.record);
            chosen.source = calibration_path;
            return chosen;
        }
        why_not_file = lookup.reason;
    }
    for (auto report = recording.calibrations.rbegin(); report != recording.calibrations.rend(); ++report) {
        if (report->state != calibration_t::STATE_DONE ||
            report->procedure != calibration_t::PROCEDURE_THREE_AXIS)
            continue;
        estimation::Calibration result;
        result.valid = true;
        result.hard_iron = Eigen::Vector3d(report->hard_iron[0], report->hard_iron[1], report->hard_iron[2]);
        chosen.calibration = result;
        chosen.source = "the procedure recorded in the session";
        return chosen;
    }
    chosen.source = why_not_file.empty() ? "none" : "none (" + why_not_file + ")";
    return chosen;
}

// What the session recorded, as CSV files in `dir` (maghead-report reads them). t_s is device
// time in seconds, the time the simulator's truth also carries (device_time_us).
std::string exportSession(const fs::path& dir, const Recording& recording, const settings::Config& config,
                          const std::string& calibration_path, std::uint64_t device_id) {
    std::error_code error;
    fs::create_directories(dir, error);
    if (error) return "cannot make " + dir.string() + ": " + error.message();
    const auto by_utime = deviceTimeByUtime(recording.imus);
    auto open = [&](const char* name, std::FILE*& file) {
        file = std::fopen((dir / name).c_str(), "w");
        return file != nullptr;
    };
    std::FILE* file = nullptr;
    auto closeChecked = [&](const char* name) -> std::string {
        const bool failed = std::ferror(file) != 0;
        if (std::fclose(file) != 0 || failed) return "cannot write " + (dir / name).string();
        return {};
    };

    if (!open("headings.csv", file)) return "cannot write " + (dir / "headings.csv").string();
    std::fputs(
        "t_s,device_time_us,heading_deg,heading_magnetic_deg,heading_std_deg,roll_deg,pitch_deg,is_static,"
        "mag_status,gyro_only,calibrated,stage,mag_norm_ratio\n",
        file);
    for (const auto& [device_time_us, h] : recording.headings)
        std::fprintf(file, "%.6f,%" PRId64 ",%.6f,%.6f,%.6f,%.4f,%.4f,%d,%s,%d,%d,%d,%.5f\n",
                     static_cast<double>(device_time_us) / 1e6, device_time_us, h.heading_true_deg,
                     h.heading_magnetic_deg, h.heading_std_deg, h.roll_deg, h.pitch_deg, h.is_static ? 1 : 0,
                     magStatusWord(h.mag_status), h.gyro_only ? 1 : 0, h.calibrated ? 1 : 0, h.stage,
                     h.mag_norm_ratio);
    if (std::string problem = closeChecked("headings.csv"); !problem.empty()) return problem;

    const FieldCalibration field = fieldCalibration(recording, calibration_path, device_id);
    const Eigen::Matrix3d mounting = config.mounting.rotation_body_from_sensor;
    if (!open("field.csv", file)) return "cannot write " + (dir / "field.csv").string();
    std::fputs("t_s,device_time_us,mag_x,mag_y,mag_z,modulus,modulus_calibrated\n", file);
    std::int64_t field_rows = 0;
    for (const imu_sample_t& imu : recording.imus) {
        if (!imu.has_mag) continue;
        const Eigen::Vector3d raw(imu.mag[0], imu.mag[1], imu.mag[2]);
        double calibrated = std::numeric_limits<double>::quiet_NaN();
        if (field.calibration) {
            // As the estimator corrects it: the sensor's hard iron, then the car's iron under its mounting.
            const estimation::Calibration& c = *field.calibration;
            Eigen::Vector3d corrected = raw - c.hard_iron;
            if (c.vehicle.valid && c.vehicle.madeWith(mounting))
                corrected = c.vehicle.softIronSensor() * (corrected - c.vehicle.offsetSensor());
            calibrated = corrected.norm();
        }
        std::fprintf(file, "%.6f,%" PRId64 ",%.6f,%.6f,%.6f,%.6f,%.6f\n",
                     static_cast<double>(imu.device_time_us) / 1e6, imu.device_time_us, raw.x(), raw.y(),
                     raw.z(), raw.norm(), calibrated);
        ++field_rows;
    }
    if (std::string problem = closeChecked("field.csv"); !problem.empty()) return problem;

    if (!open("gnss.csv", file)) return "cannot write " + (dir / "gnss.csv").string();
    std::fputs("t_s,device_time_us,latitude_deg,longitude_deg\n", file);
    for (const imu_sample_t& imu : recording.imus)
        if (imu.has_position)
            std::fprintf(file, "%.6f,%" PRId64 ",%.9f,%.9f\n", static_cast<double>(imu.device_time_us) / 1e6,
                         imu.device_time_us, imu.latitude_deg, imu.longitude_deg);
    if (std::string problem = closeChecked("gnss.csv"); !problem.empty()) return problem;

    if (!open("calibration.csv", file)) return "cannot write " + (dir / "calibration.csv").string();
    std::fputs(
        "t_s,state,procedure,poses_done,sectors_covered,coverage,hard_iron_x,hard_iron_y,hard_iron_z,"
        "field_norm_before,field_norm_after,field_norm_reference,message\n",
        file);
    for (const calibration_t& c : recording.calibrations) {
        if (c.refused_command_utime != 0) continue;
        const auto device_time_us = deviceTimeOf(by_utime, c.utime);
        std::fprintf(file, "%.6f,%d,%d,%d,%d,%.4f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%s\n",
                     device_time_us ? static_cast<double>(*device_time_us) / 1e6
                                    : std::numeric_limits<double>::quiet_NaN(),
                     c.state, c.procedure, c.poses_done, c.sectors_covered, c.coverage, c.hard_iron[0],
                     c.hard_iron[1], c.hard_iron[2], c.field_norm_before, c.field_norm_after,
                     c.field_norm_reference, csvField(c.message).c_str());
    }
    if (std::string problem = closeChecked("calibration.csv"); !problem.empty()) return problem;

    if (!open("summary.csv", file)) return "cannot write " + (dir / "summary.csv").string();
    std::fputs("key,value\n", file);
    auto entry = [&](const char* key, const std::string& value) {
        std::fprintf(file, "%s,%s\n", key, csvField(value).c_str());
    };
    entry("device_id", settings::formatDeviceId(device_id));
    if (recording.last_status) {
        entry("product_code", recording.last_status->product_code);
        entry("firmware", recording.last_status->firmware);
        entry("lost_samples", std::to_string(recording.last_status->lost_samples));
        entry("checksum_errors", std::to_string(recording.last_status->checksum_errors));
        entry("reconnects", std::to_string(recording.last_status->reconnects));
    }
    entry("headings", std::to_string(recording.headings.size()));
    entry("imu_samples", std::to_string(recording.imus.size()));
    entry("field_samples", std::to_string(field_rows));
    entry("field_calibration", field.source);
    if (field.calibration) {
        const Eigen::Vector3d& b = field.calibration->hard_iron;
        char text[96];
        std::snprintf(text, sizeof text, "%.4g %.4g %.4g", b.x(), b.y(), b.z());
        entry("hard_iron", text);
    }
    entry("malformed_messages", std::to_string(recording.malformed));
    for (const std::string& line : recording.damage) entry("damage", line);
    return closeChecked("summary.csv");
}

int run(int argc, char** argv) {
    ReplayOptions options;
    settings::CommandLine command_line;
    std::vector<std::string> positionals;
    command_line.positional(&positionals);
    command_line.text("--config", &options.config_path);
    command_line.text("--calibration", &options.calibration_path);
    command_line.number("--tolerance-deg", &options.tolerance_deg, 0.0, 360.0);
    command_line.text("--channel-prefix", &options.channel_prefix);
    command_line.flag("--imu", &options.imu);
    command_line.text("--export", &options.export_dir);
    command_line.versionAndHelp(&options.version, &options.help);
    if (!command_line.parse(argc, argv)) {
        std::fprintf(stderr, "maghead-replay: %s\n%s", command_line.error().c_str(), kUsage);
        return 2;
    }
    if (options.help) {
        std::fputs(kUsage, stdout);
        return 0;
    }
    if (options.version) {
        std::printf("%s\n", versionLine("maghead-replay").c_str());
        return 0;
    }
    if (positionals.size() != 1) {
        std::fprintf(stderr, "maghead-replay: name one session (%zu given)\n%s", positionals.size(), kUsage);
        return 2;
    }
    const fs::path session = positionals.front();
    std::string problem;
    const std::vector<fs::path> logs = sessionLogs(session, problem);
    if (logs.empty()) {
        std::fprintf(stderr, "maghead-replay: %s\n", problem.c_str());
        return 2;
    }
    const bool is_folder = fs::is_directory(session);
    std::error_code error;
    std::string prefix = options.channel_prefix;
    if (is_folder) {
        const fs::path session_file = session / session::kSessionFile;
        if (!fs::is_regular_file(session_file, error)) {
            std::fprintf(
                stderr,
                "maghead-replay: %s: no %s: the recording did not end cleanly; replaying what is there\n",
                session.c_str(), session::kSessionFile);
        } else if (prefix.empty()) {
            try {
                const YAML::Node node = YAML::LoadFile(session_file.string());
                if (node["channel_prefix"]) prefix = node["channel_prefix"].as<std::string>();
            } catch (const YAML::Exception& exception) {
                std::fprintf(stderr, "maghead-replay: %s: %s\n", session_file.c_str(), exception.what());
                return 2;
            }
        }
    }
    if (prefix.empty()) prefix = settings::kDefaultChannelPrefix;

    // The configuration: given, the session's copy, or the defaults (said).
    std::string config_path = options.config_path;
    if (config_path.empty() && is_folder && fs::exists(session / session::kConfigCopy, error))
        config_path = (session / session::kConfigCopy).string();
    settings::Config config;
    if (!config_path.empty()) {
        settings::ConfigResult loaded = settings::loadConfig(config_path);
        if (!loaded.ok()) {
            for (const auto& p : loaded.problems)
                std::fprintf(stderr, "maghead-replay: %s\n", p.toString().c_str());
            return 2;
        }
        config = std::move(loaded.config);
    } else {
        std::fprintf(
            stderr, "maghead-replay: no configuration in the session and no --config: magheadd's defaults\n");
    }
    std::string calibration_path = options.calibration_path;
    if (calibration_path.empty() && is_folder && fs::exists(session / session::kCalibrationCopy, error))
        calibration_path = (session / session::kCalibrationCopy).string();

    Recording recording;
    for (const fs::path& log : logs) readLog(log, prefix, recording);
    for (const std::string& line : recording.damage)
        std::fprintf(stderr, "maghead-replay: %s\n", line.c_str());
    if (recording.malformed > 0)
        std::fprintf(stderr, "maghead-replay: %" PRId64 " malformed messages skipped\n", recording.malformed);
    if (recording.headings.empty()) {
        std::fprintf(stderr, "maghead-replay: no %sHEADING message in %s: nothing to compare with\n",
                     prefix.c_str(), session.c_str());
        return 2;
    }
    std::uint64_t device_id = 0;
    if (recording.last_status) device_id = static_cast<std::uint64_t>(recording.last_status->device_id);
    if (device_id == 0) device_id = static_cast<std::uint64_t>(recording.headings.begin()->second.device_id);
    if (!options.export_dir.empty()) {
        const std::string export_problem =
            exportSession(options.export_dir, recording, config, calibration_path, device_id);
        if (!export_problem.empty()) {
            std::fprintf(stderr, "maghead-replay: %s\n", export_problem.c_str());
            return 1;
        }
        std::printf(
            "maghead-replay: %s exported to %s: %zu headings, %zu IMU samples, %zu calibration reports\n",
            session.c_str(), options.export_dir.c_str(), recording.headings.size(), recording.imus.size(),
            recording.calibrations.size());
        return 0;
    }
    const bool use_raw = !recording.raws.empty() && !options.imu;
    if (!use_raw && recording.imus.empty()) {
        std::fprintf(stderr, "maghead-replay: no %sRAW nor %sIMU message in %s: nothing to replay\n",
                     prefix.c_str(), prefix.c_str(), session.c_str());
        return 2;
    }
    // Messages arrive in their order on one host; the sequence restores it if UDP did not.
    std::stable_sort(recording.raws.begin(), recording.raws.end(),
                     [](const raw_t& a, const raw_t& b) { return a.sequence < b.sequence; });

    if (use_raw && recording.raws.front().sequence != 0)
        std::fprintf(stderr,
                     "maghead-replay: the log starts at RAW message %" PRId64
                     ", not at magheadd's start "
                     "(start maghead-log first): the estimator starts from another state\n",
                     recording.raws.front().sequence);
    // What magheadd did to its estimator between samples. A session of a magheadd that publishes
    // APPLIED says it, stamped with the sample each change came before; for an older one the
    // procedures' starts and the calibration applied at start are inferred from the reports.
    const bool recorded_changes = !recording.applied.empty();
    std::vector<applied_t> changes = std::move(recording.applied);
    std::stable_sort(changes.begin(), changes.end(), [](const applied_t& a, const applied_t& b) {
        return a.device_time_us < b.device_time_us;
    });
    if (changes.empty()) changes = inferChanges(recording, calibration_path, device_id);
    daemon::EstimatorPipeline pipeline(config);
    pipeline.setDeviceId(device_id);
    daemon::HeadingReport heading_report;
    daemon::CalibrationReport calibration_report;
    heading_t replayed{};
    std::int64_t compared = 0, replayed_estimates = 0;
    double largest_deg = -1.0;
    std::int64_t largest_at_us = 0;
    std::int64_t past_tolerance = 0;
    std::optional<std::int64_t> first_past_us;
    const std::int64_t first_device_us = recording.headings.begin()->first;
    std::int64_t last_replayed_us = std::numeric_limits<std::int64_t>::min();
    // --calibration: that file's record where the session applied one.
    std::optional<settings::CalibrationRecord> given_calibration;
    if (!options.calibration_path.empty() && recorded_changes) {
        settings::CalibrationLookup lookup = settings::findCalibration(options.calibration_path, device_id);
        if (!lookup.record) {
            std::fprintf(stderr, "maghead-replay: --calibration: %s\n", lookup.reason.c_str());
            return 2;
        }
        given_calibration = std::move(lookup.record);
    }
    std::size_t next_change = 0;
    auto apply = [&](const applied_t& change) {
        const double at_s = static_cast<double>(change.device_time_us) / 1e6;
        switch (change.action) {
            case applied_t::ACTION_START_CALIBRATION:
                std::printf("%s calibration procedure started at device time %.6f s, as in the recording\n",
                            change.argument.c_str(), at_s);
                if (change.argument == daemon::kVehicleProcedure)
                    pipeline.startVehicleCalibration();
                else
                    pipeline.startCalibration();
                break;
            case applied_t::ACTION_ABORT_CALIBRATION:
                std::printf("calibration aborted at device time %.6f s, as in the recording\n", at_s);
                (void)pipeline.abortCalibration();
                break;
            case applied_t::ACTION_RESET_FILTER:
                std::printf("heading filter reset at device time %.6f s, as in the recording\n", at_s);
                pipeline.resetFilter();
                break;
            case applied_t::ACTION_APPLY_CALIBRATION: {
                if (given_calibration) {
                    std::printf(
                        "calibration of %s applied at device time %.6f s, where the session applied its "
                        "own\n",
                        options.calibration_path.c_str(), at_s);
                    pipeline.applyCalibration(*given_calibration);
                    break;
                }
                const settings::CalibrationFile file =
                    settings::parseCalibrationFile(change.argument, "APPLIED");
                if (!file.error.empty() || file.records.size() != 1) {
                    std::fprintf(stderr,
                                 "maghead-replay: a calibration applied at device time %.6f s is not "
                                 "readable (%s): not applied, the replay differs from there\n",
                                 at_s, file.error.empty() ? "not one record" : file.error.c_str());
                    break;
                }
                const settings::CalibrationRecord& record = file.records.begin()->second;
                std::printf("calibration for device %s applied at device time %.6f s, as in the recording\n",
                            settings::formatDeviceId(record.device_id).c_str(), at_s);
                pipeline.applyCalibration(record);
                break;
            }
            default:
                std::fprintf(stderr, "maghead-replay: unknown change %d at device time %.6f s: not applied\n",
                             change.action, at_s);
        }
    };
    auto onSample = [&](const daemon::QueuedSample& sample) {
        // As the live daemon did: before the sample each change is stamped with.
        while (next_change < changes.size() &&
               sample.imu.device_time_us >= changes[next_change].device_time_us)
            apply(changes[next_change++]);
        const auto step = pipeline.process(sample, heading_report, calibration_report);
        if (!step.heading) return;
        ++replayed_estimates;
        daemon::toMessage(heading_report, replayed);
        last_replayed_us = replayed.device_time_us;
        const auto found = recording.headings.find(replayed.device_time_us);
        if (found == recording.headings.end()) return;  // decimated, or lost on the bus
        ++compared;
        const double true_deg =
            std::remainder(replayed.heading_true_deg - found->second.heading_true_deg, 360.0);
        const double magnetic_deg =
            std::remainder(replayed.heading_magnetic_deg - found->second.heading_magnetic_deg, 360.0);
        // NaN compares false: a NaN on either side is the largest difference there is.
        double difference = std::max(std::abs(true_deg), std::abs(magnetic_deg));
        if (std::isnan(true_deg) || std::isnan(magnetic_deg))
            difference = std::numeric_limits<double>::infinity();
        if (difference > options.tolerance_deg) {
            ++past_tolerance;
            if (!first_past_us) first_past_us = replayed.device_time_us;
        }
        if (difference > largest_deg) {
            largest_deg = difference;
            largest_at_us = replayed.device_time_us;
        }
    };
    std::int64_t missing_raw = 0;
    if (use_raw) {
        daemon::RawReplay raw_replay(config);
        for (const raw_t& raw : recording.raws) raw_replay.feed(raw, onSample);
        missing_raw = raw_replay.missingMessages();
        if (missing_raw > 0)
            std::fprintf(stderr,
                         "maghead-replay: %" PRId64
                         " RAW messages are missing from the log: the replay "
                         "differs after the first gap\n",
                         missing_raw);
    } else {
        for (const imu_sample_t& imu : recording.imus) onSample(daemon::fromMessage(imu, 0));
    }
    auto recorded = static_cast<std::int64_t>(recording.headings.size());
    if (!recording.damage.empty()) {
        // The bytes of the headings recorded after the last replayed one were in the damaged tail.
        const auto past_end = recording.headings.upper_bound(last_replayed_us);
        const auto beyond = static_cast<std::int64_t>(std::distance(past_end, recording.headings.end()));
        if (beyond > 0)
            std::printf("%" PRId64
                        " recorded headings after the last replayed estimate are left out: their "
                        "bytes were in the damaged part\n",
                        beyond);
        recorded -= beyond;
    }
    std::printf("maghead-replay: %s replayed (%zu %s messages) with %s: %" PRId64 " estimates, %" PRId64
                " of %" PRId64 " recorded headings compared\n",
                session.c_str(), use_raw ? recording.raws.size() : recording.imus.size(),
                use_raw ? "RAW" : "IMU",
                config_path.empty() ? "the default configuration" : config_path.c_str(), replayed_estimates,
                compared, recorded);
    if (compared > 0)
        std::printf("largest difference %.3g deg at device time %.6f s (%.3f s into the session)\n",
                    largest_deg, static_cast<double>(largest_at_us) / 1e6,
                    static_cast<double>(largest_at_us - first_device_us) / 1e6);
    if (compared < recorded) {
        std::printf("%" PRId64 " recorded headings have no replayed estimate at their device time\n",
                    recorded - compared);
        return 1;
    }
    if (largest_deg > options.tolerance_deg) {
        std::printf("not reproduced: past the tolerance of %g deg from device time %.6f s on (%" PRId64
                    " headings)\n",
                    options.tolerance_deg, static_cast<double>(*first_past_us) / 1e6, past_tolerance);
        return 1;
    }
    std::printf("reproduced within %g deg\n", options.tolerance_deg);
    return 0;
}

}  // namespace
}  // namespace maghead::tools

int main(int argc, char** argv) {
    return maghead::tools::run(argc, argv);
}
