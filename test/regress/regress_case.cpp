#include "regress_case.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string_view>

#include "child_process.hpp"
#include "column_file.hpp"
#include "common/angles.hpp"
#include "compare.hpp"
#include "heading_error.hpp"
#include "truth_table.hpp"

namespace maghead::regress {
namespace fs = std::filesystem;
namespace {

constexpr const char* kCaseSuffix = ".case";
// Inputs that become a case when dropped into the cases folder, and their kinds.
const std::pair<const char*, InputKind> kInputSuffixes[] = {
    {".bin", InputKind::kXbus}, {".csv", InputKind::kCsv}, {".cols.xz", InputKind::kColumnFile}};
// What maghead-offline is told for a recording in the interchange format when its case says
// nothing: BROAD's units and free motion (a recording is not known to be a vehicle).
constexpr const char* kDefaultCsvOfflineOptions = "--mag-unit uT --mode free";

bool endsWith(const std::string& text, const std::string& suffix) {
    return text.size() >= suffix.size() &&
           text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string trim(const std::string& text) {
    const auto first = text.find_first_not_of(" \t\r");
    if (first == std::string::npos) return {};
    return text.substr(first, text.find_last_not_of(" \t\r") - first + 1);
}

std::vector<std::string> words(const std::string& text) {
    std::vector<std::string> out;
    std::istringstream in(text);
    for (std::string word; in >> word;) out.push_back(word);
    return out;
}

std::optional<InputKind> inputKindOf(const std::string& path) {
    for (const auto& [suffix, kind] : kInputSuffixes)
        if (endsWith(path, suffix)) return kind;
    return std::nullopt;
}

std::string stripSuffix(const std::string& file_name) {
    if (endsWith(file_name, kCaseSuffix))
        return file_name.substr(0, file_name.size() - std::string_view(kCaseSuffix).size());
    for (const auto& [suffix, kind] : kInputSuffixes)
        if (endsWith(file_name, suffix))
            return file_name.substr(0, file_name.size() - std::string(suffix).size());
    return file_name;
}

/// Paths as a maintainer reads them in an expected file: relative to the repository, the work
/// folder as WORK (it differs between build trees).
std::string portable(std::string text, const std::string& work_dir, const std::string& source_dir) {
    for (const auto& [from, to] : {std::pair{work_dir + "/", std::string("WORK/")}, {source_dir + "/", ""}}) {
        for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
            text.replace(at, from.size(), to);
    }
    return text;
}

std::string fixed3(double value) {
    char text[32];
    std::snprintf(text, sizeof text, "%.3f", value);
    return std::string(text) == "-0.000" ? "0.000" : text;
}

std::string significant6(double value) {
    char text[32];
    std::snprintf(text, sizeof text, "%.6g", value);
    return text;
}

/// "1200 bytes, 3 frames, 0 checksum errors" as (bytes, 1200), (frames, 3), (checksum_errors, 0).
std::vector<std::pair<std::string, std::string>> countsOf(const std::string& text) {
    std::vector<std::pair<std::string, std::string>> counts;
    std::istringstream in(text);
    for (std::string part; std::getline(in, part, ',');) {
        const std::vector<std::string> w = words(part);
        if (w.size() < 2) continue;
        std::string key;
        for (std::size_t i = 1; i < w.size(); ++i) key += (i > 1 ? "_" : "") + w[i];
        counts.emplace_back(key, w[0]);
    }
    return counts;
}

/// The line of `text` that starts with `prefix`, without it; empty when there is none.
std::string lineAfter(const std::string& text, const std::string& prefix) {
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);)
        if (line.rfind(prefix, 0) == 0) return line.substr(prefix.size());
    return {};
}

test::RunResult run(const std::string& program, const std::vector<std::string>& args,
                    const std::string& work_dir) {
    std::vector<std::string> argv{test::binPath(program)};
    argv.insert(argv.end(), args.begin(), args.end());
    test::ChildProcess::Options options;
    options.cwd = work_dir;
    auto result = test::runToEnd(argv, options, std::chrono::minutes(5));
    if (!result.exit_code) throw CaseError(program + " did not finish within 5 minutes");
    return result;
}

class Summary {
public:
    void add(const std::string& key, const std::string& value) { text_ += key + ": " + value + "\n"; }
    void add(const std::string& key, std::size_t count) { add(key, std::to_string(count)); }
    void angle(const std::string& key, double deg) { add(key + "_deg", fixed3(deg)); }
    void seconds(const std::string& key, double s) { add(key + "_s", fixed3(s)); }
    void units(const std::string& key, double value) { add(key + "_units", significant6(value)); }
    void errors(const std::string& segment, const tools::ErrorStats& stats, bool with_mean = true) {
        if (stats.count == 0) return;
        add("error." + segment + ".samples", stats.count);
        angle("error." + segment + ".rmse", stats.rmse());
        if (with_mean) angle("error." + segment + ".mean", stats.mean());
        angle("error." + segment + ".max", stats.max_abs);
    }
    const std::string& text() const { return text_; }

private:
    std::string text_;
};

tools::CsvColumns loadColumns(const std::string& path, const std::vector<std::string>& numeric,
                              const std::vector<std::string>& word_columns = {}) {
    auto loaded = tools::loadCsvColumns(path, numeric, word_columns);
    if (!loaded.table) throw CaseError(loaded.error);
    return std::move(*loaded.table);
}

const std::vector<double>& need(const tools::CsvColumns& table, const std::string& name,
                                const std::string& path) {
    const std::vector<double>* column = table.number(name);
    if (!column) throw CaseError(path + ": no column " + name);
    return *column;
}

// Where the true pitch is steeper than this the heading is left out: it is not defined at
// +-90 deg (the calibration's "x up" hold), and near there it swings with the last digit.
constexpr double kMaxScoredPitchDeg = 60.0;

// The simulator's truth: heading error against the true heading at each output's device time,
// over the whole run, by what the vehicle does, and per phase of the scenario.
void addSimErrors(Summary& summary, const tools::CsvColumns& out, const std::string& out_path,
                  const std::string& truth_path, const std::string& phases_path) {
    const tools::CsvColumns truth = loadColumns(
        truth_path, {"device_time_us", "heading_deg", "pitch_deg", "phase", "static", "disturbed"});
    tools::TruthTable table;
    table.t_s = need(truth, "device_time_us", truth_path);
    for (double& t : table.t_s) t *= 1e-6;
    table.heading_deg = need(truth, "heading_deg", truth_path);
    const auto& phase = need(truth, "phase", truth_path);
    const auto& is_static = need(truth, "static", truth_path);
    const auto& disturbed = need(truth, "disturbed", truth_path);
    const auto& pitch = need(truth, "pitch_deg", truth_path);
    tools::TruthInterpolator interpolate(table);
    tools::ErrorStats all, resting, moving, near_power_lines;
    std::map<int, tools::ErrorStats> by_phase;
    std::size_t steep = 0;
    const auto& t = need(out, "t_s", out_path);
    const auto& heading = need(out, "heading_deg", out_path);
    // A device restart seen only in a capture has no known gap: maghead-offline moves its time on
    // by a tick there (xbus::SampleStream), so from it on the output's time is not the truth's.
    // The capture and the truth end on the same sample: the session the capture ends with is
    // matched from the end; one between two such restarts cannot be matched and is left out.
    std::vector<double> steps;
    for (std::size_t i = 1; i < out.rows; ++i) steps.push_back(t[i] - t[i - 1]);
    std::size_t first_restart = out.rows, last_restart = out.rows;
    if (!steps.empty()) {
        std::vector<double> sorted = steps;
        std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                         sorted.end());
        const double period = sorted[sorted.size() / 2];
        for (std::size_t i = 1; i < out.rows; ++i) {
            if (steps[i - 1] >= 0.5 * period) continue;
            if (first_restart == out.rows) first_restart = i;
            last_restart = i;
        }
    }
    const double end_shift = out.rows > 0 ? table.t_s.back() - t[out.rows - 1] : 0.0;
    if (first_restart == out.rows && std::abs(end_shift) > 0.5)
        throw CaseError(out_path + ": ends " + std::to_string(end_shift) +
                        " s before the truth with no restart to explain it");
    std::size_t unmatched = 0;
    for (std::size_t i = 0; i < out.rows; ++i) {
        double shift = 0.0;
        if (i >= last_restart) {
            shift = end_shift;
        } else if (i >= first_restart) {
            ++unmatched;
            continue;
        }
        const auto true_heading = interpolate.headingAt(t[i] + shift);
        if (!true_heading || !std::isfinite(heading[i])) continue;
        const auto after = std::upper_bound(table.t_s.begin(), table.t_s.end(), t[i] + shift + 1e-7);
        const std::size_t row = static_cast<std::size_t>(after - table.t_s.begin()) - 1;
        if (std::abs(pitch[row]) > kMaxScoredPitchDeg) {
            ++steep;
            continue;
        }
        const double error = wrapDeg180(heading[i] - *true_heading);
        all.add(error);
        (is_static[row] == 1.0 ? resting : moving).add(error);
        if (disturbed[row] == 1.0) near_power_lines.add(error);
        by_phase[static_cast<int>(phase[row])].add(error);
    }
    if (steep > 0) summary.add("error.left_out_steep", steep);
    if (first_restart < out.rows)
        summary.add("error.matched_from_end_after_restart", out.rows - last_restart);
    if (unmatched > 0) summary.add("error.left_out_between_restarts", unmatched);
    summary.errors("all", all);
    summary.errors("static", resting);
    summary.errors("moving", moving);
    summary.errors("disturbed", near_power_lines);
    // Per phase, named as the scenario names it ("07-segment-2-cruise").
    const tools::CsvColumns phases = loadColumns(phases_path, {"phase"}, {"name"});
    for (const auto& [index, stats] : by_phase) {
        char key[96];
        const std::size_t i = static_cast<std::size_t>(index);
        std::string name = i < phases.rows ? (*phases.word("name"))[i] : "unnamed";
        std::replace(name.begin(), name.end(), ' ', '-');
        std::snprintf(key, sizeof key, "%02d-%s", index, name.c_str());
        summary.errors(key, stats, false);
    }
}

// A recording with an optical reference (BROAD's columns): data/README.md's metric,
// e = q_est * inverse(q_ref), its rotation about the vertical; BROAD scores moving = 1.
void addReferenceErrors(Summary& summary, const tools::CsvColumns& out, const std::string& out_path,
                        const std::string& input_path) {
    const tools::CsvColumns in = loadColumns(input_path, {"ref_qw", "ref_qx", "ref_qy", "ref_qz", "moving"});
    if (!in.number("ref_qw") || !in.number("ref_qx") || !in.number("ref_qy") || !in.number("ref_qz")) return;
    if (in.rows != out.rows) throw CaseError(out_path + ": not one row per input row");
    const std::vector<double>* q_ref[4] = {in.number("ref_qw"), in.number("ref_qx"), in.number("ref_qy"),
                                           in.number("ref_qz")};
    const std::vector<double>* q_est[4] = {&need(out, "qw", out_path), &need(out, "qx", out_path),
                                           &need(out, "qy", out_path), &need(out, "qz", out_path)};
    const std::vector<double>* moving = in.number("moving");
    tools::ErrorStats scored, resting;
    for (std::size_t i = 0; i < in.rows; ++i) {
        const Eigen::Quaterniond ref((*q_ref[0])[i], (*q_ref[1])[i], (*q_ref[2])[i], (*q_ref[3])[i]);
        const Eigen::Quaterniond est((*q_est[0])[i], (*q_est[1])[i], (*q_est[2])[i], (*q_est[3])[i]);
        if (!ref.coeffs().allFinite() || !est.coeffs().allFinite()) continue;
        const double error = test::headingErrorDeg(est, ref);
        (moving == nullptr || (*moving)[i] == 1.0 ? scored : resting).add(error);
    }
    summary.errors(moving ? "scored" : "all", scored);
    summary.errors("rest", resting);
}

void addCalibration(Summary& summary, const std::string& log) {
    const std::string line = lineAfter(log, "calibration: ");
    if (line.empty()) return;
    static const std::regex pattern(
        R"(^(\S+)(?: \(([^)]*)\))? after (\S+) s, (\d+) poses; hard iron \[([^\]]*)\] std \[([^\]]*)\], field (\S+) dip (\S+) deg)");
    std::smatch m;
    if (!std::regex_search(line, m, pattern)) {
        summary.add("calibration", line);
        return;
    }
    summary.add("calibration.step", m[1].str());
    if (m[2].matched) summary.add("calibration.failure", m[2].str());
    summary.seconds("calibration.elapsed", std::stod(m[3].str()));
    summary.add("calibration.poses", m[4].str());
    const char* axes[] = {"x", "y", "z"};
    for (const auto& [group, name] : {std::pair{5, "hard_iron"}, {6, "hard_iron_std"}}) {
        const std::vector<std::string> values = words(m[group].str());
        for (std::size_t k = 0; k < values.size() && k < 3; ++k)
            summary.units("calibration." + std::string(name) + "." + axes[k], std::stod(values[k]));
    }
    summary.units("calibration.field", std::stod(m[7].str()));
    summary.angle("calibration.dip", std::stod(m[8].str()));
}

std::string header(const Case& c, const std::string& what) {
    return "# maghead-regress case " + c.name + ": " + what + ".\n" +
           (c.about.empty() ? "" : "# " + c.about + "\n") +
           "# Written by `make regress-update`; a commit that changes this file says why.\n";
}

std::string dumpText(const Case& c, const std::string& input, const std::string& work_dir,
                     const std::string& source_dir) {
    const test::RunResult r = run("maghead-dump", {input}, work_dir);
    if (*r.exit_code != 0) throw CaseError("maghead-dump failed: " + r.err);
    std::string text =
        header(c, "the JSON lines of `maghead-dump " + portable(input, work_dir, source_dir) + "`" +
                      (c.dump_lines > 0 ? ", the first " + std::to_string(c.dump_lines) : "") +
                      ", then its counters");
    text += "# Compared value by value: integers and text exactly, other numbers within " +
            significant6(kJsonRelativeTolerance) +
            " of the expected value (decoded values move only when the decoder does).\n";
    std::istringstream lines(r.out);
    long kept = 0;
    for (std::string line; std::getline(lines, line) && (c.dump_lines < 0 || kept < c.dump_lines); ++kept)
        text += line + "\n";
    std::string counters;
    for (const auto& [key, value] : countsOf(lineAfter(r.err, "maghead-dump: ")))
        counters += (counters.empty() ? "" : ",") + ("\"" + key + "\":" + value);
    text += "{\"dump_counters\":{" + counters + "}}\n";
    return text;
}

std::string offlineText(const Case& c, const std::string& input, const std::string& input_description,
                        const std::string& truth_path, const std::string& work_dir,
                        const std::string& source_dir) {
    const bool csv = c.kind != InputKind::kXbus;
    const std::string out_path = work_dir + "/offline.csv";
    std::vector<std::string> args{csv ? "--csv" : "--xbus", input, "--out", out_path};
    if (csv) args.insert(args.end(), {"--frame", "enu"});  // the reference rotates sensor to ENU
    for (const std::string& word : words(c.offline_options)) args.push_back(word);
    const test::RunResult r = run("maghead-offline", args, work_dir);
    std::string command = "maghead-offline";
    for (const std::string& arg : args) command += " " + arg;

    const std::string head = header(c, "a summary of maghead-offline's output") + toleranceComment();
    Summary s;
    s.add("case", c.name);
    s.add("input", input_description);
    s.add("command", portable(command, work_dir, source_dir));
    s.add("exit_status", std::to_string(*r.exit_code));
    if (*r.exit_code != 0) {
        std::string last;
        std::istringstream log(r.err);
        for (std::string line; std::getline(log, line);)
            if (!trim(line).empty()) last = trim(line);
        s.add("message", portable(last, work_dir, source_dir));
    }
    static const std::regex description(
        R"(^(\d+) samples from .*?(?: \((\d+) frames, (\d+) checksum errors, (\d+) lost, (\d+) discontinuities\))?; )");
    std::smatch m;
    const std::string described = lineAfter(r.err, "maghead-offline: ");
    if (std::regex_search(described, m, description)) {
        s.add("input.samples", m[1].str());
        const char* counters[] = {"frames", "checksum_errors", "lost", "discontinuities"};
        for (int k = 0; k < 4; ++k)
            if (m[k + 2].matched) s.add(std::string("input.") + counters[k], m[k + 2].str());
    }
    if (*r.exit_code == 2) return head + s.text();  // nothing was estimated

    const tools::CsvColumns out = loadColumns(out_path,
                                              {"t_s", "qw", "qx", "qy", "qz", "heading_deg",
                                               "heading_std_deg", "roll_deg", "pitch_deg", "is_static"},
                                              {"mag_status"});
    const auto& t = need(out, "t_s", out_path);
    const auto& heading = need(out, "heading_deg", out_path);
    std::size_t valid = 0, resting = 0;
    std::optional<std::size_t> first_valid, last_valid;
    for (std::size_t i = 0; i < out.rows; ++i) {
        if (std::isfinite(heading[i])) {
            ++valid;
            if (!first_valid) first_valid = i;
            last_valid = i;
        }
        if (need(out, "is_static", out_path)[i] == 1.0) ++resting;
    }
    s.add("output.rows", out.rows);
    s.add("output.valid", valid);
    s.add("output.static", resting);
    std::map<std::string, std::size_t> statuses;
    for (const std::string& status : *out.word("mag_status")) ++statuses[status];
    for (const auto& [status, count] : statuses) s.add("output.status." + status, count);
    if (first_valid) {
        s.seconds("output.first_valid_after", t[*first_valid] - t.front());
        for (const char* column : {"heading", "heading_std", "roll", "pitch"})
            s.angle(std::string("output.final.") + column,
                    need(out, column + std::string("_deg"), out_path)[*last_valid]);
    }
    addCalibration(s, r.err);
    if (!truth_path.empty())
        addSimErrors(s, out, out_path, truth_path, work_dir + "/phases.csv");
    else if (csv)
        addReferenceErrors(s, out, out_path, input);
    return head + s.text();
}

}  // namespace

std::vector<std::string> findCaseFiles(const std::string& folder) {
    std::vector<std::string> files;
    for (const fs::directory_entry& entry : fs::directory_iterator(folder)) {
        const std::string name = entry.path().filename().string();
        if (entry.is_regular_file() && (endsWith(name, kCaseSuffix) || inputKindOf(name)))
            files.push_back(entry.path().string());
    }
    std::sort(files.begin(), files.end());
    return files;
}

Case loadCase(const std::string& path, const std::string& source_dir) {
    Case c;
    c.spec_path = path;
    c.name = stripSuffix(fs::path(path).filename().string());
    if (!endsWith(path, kCaseSuffix)) {  // a dropped input: the defaults for its kind
        c.input = fs::absolute(path).string();
        c.kind = *inputKindOf(path);
        c.about = "A dropped " + std::string(c.kind == InputKind::kXbus ? "Xbus capture" : "recording") + ".";
        if (c.kind != InputKind::kXbus) {
            c.offline_options = kDefaultCsvOfflineOptions;
            c.dump_lines = 0;
        }
        return c;
    }
    std::ifstream in(path);
    if (!in) throw CaseError(path + ": cannot read the case file");
    std::string line;
    bool offline_given = false, dump_given = false;
    for (int number = 1; std::getline(in, line); ++number) {
        const std::string text = trim(line);
        if (text.empty() || text.front() == '#') continue;
        const auto colon = text.find(':');
        const std::string where = path + ":" + std::to_string(number) + ": ";
        if (colon == std::string::npos) throw CaseError(where + "expected 'key: value'");
        const std::string key = trim(text.substr(0, colon)), value = trim(text.substr(colon + 1));
        if (key == "about") {
            c.about = value;
        } else if (key == "input") {
            c.input = (fs::path(source_dir) / value).string();
            const auto kind = inputKindOf(value);
            if (!kind) throw CaseError(where + "an input ends in .bin, .csv or .cols.xz");
            c.kind = *kind;
        } else if (key == "sim") {
            c.sim_options = value;
        } else if (key == "stream") {
            if (value != "1" && value != "2") throw CaseError(where + "stream is 1 or 2");
            c.sim_stream = std::stoi(value);
        } else if (key == "offline") {
            offline_given = true;
            c.offline = value != "no";
            c.offline_options = c.offline ? value : "";
        } else if (key == "dump") {
            dump_given = true;
            if (value == "all") {
                c.dump_lines = -1;
            } else if (value == "no") {
                c.dump_lines = 0;
            } else {
                char* end = nullptr;
                c.dump_lines = std::strtol(value.c_str(), &end, 10);
                if (value.empty() || *end != '\0' || c.dump_lines <= 0)
                    throw CaseError(where + "dump is all, no or a number of lines");
            }
        } else {
            throw CaseError(where + "unknown key '" + key + "' (about, input, sim, stream, offline, dump)");
        }
    }
    if (c.input.empty() == c.sim_options.empty())
        throw CaseError(path + ": give exactly one of input and sim");
    if (c.kind != InputKind::kXbus) {
        if (dump_given && c.dump_lines != 0)
            throw CaseError(path + ": maghead-dump reads Xbus captures only");
        c.dump_lines = 0;
        if (!offline_given) c.offline_options = kDefaultCsvOfflineOptions;
    }
    if (!c.offline && c.dump_lines == 0) throw CaseError(path + ": the case runs nothing");
    return c;
}

CaseOutput runCase(const Case& c, const std::string& work_dir, const std::string& source_dir) {
    fs::remove_all(work_dir);
    fs::create_directories(work_dir);
    std::string input = c.input, description = portable(c.input, work_dir, source_dir), truth_path;
    if (!c.sim_options.empty()) {
        truth_path = work_dir + "/truth.csv";
        std::vector<std::string> args = words(c.sim_options);
        args.insert(args.end(), {"--fast", "--out", work_dir + "/sim.bin", "--out2", work_dir + "/sim2.bin",
                                 "--truth", truth_path, "--phases", work_dir + "/phases.csv"});
        const test::RunResult r = run("maghead-sim", args, work_dir);
        if (*r.exit_code != 0) throw CaseError("maghead-sim " + c.sim_options + " failed: " + r.err);
        input = work_dir + (c.sim_stream == 2 ? "/sim2.bin" : "/sim.bin");
        description = "maghead-sim " + c.sim_options + " --fast (IMU " + std::to_string(c.sim_stream) + ")";
    }
    if (!fs::is_regular_file(input)) throw CaseError(c.spec_path + ": no input file " + input);
    CaseOutput output;
    if (c.dump_lines != 0) output.dump = dumpText(c, input, work_dir, source_dir);
    if (c.offline) {
        std::string offline_input = input;
        if (c.kind == InputKind::kColumnFile) {  // maghead-offline reads the interchange CSV
            offline_input = work_dir + "/input.csv";
            test::writeCsv(test::readColumnFile(input), offline_input);
        }
        output.offline = offlineText(c, offline_input, description, truth_path, work_dir, source_dir);
    }
    return output;
}

}  // namespace maghead::regress
