#pragma once
// One case of the regression suite: what it runs (a case file, or an input dropped into the cases
// folder) and the two texts it produces, the decoded JSON of maghead-dump and a key: value
// summary of maghead-offline's output. README.md, "Regression suite", describes the case file.

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace maghead::regress {

struct CaseError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

enum class InputKind { kXbus, kCsv, kColumnFile };

struct Case {
    std::string name;       ///< the file name without its extension
    std::string spec_path;  ///< the .case file, or the dropped input itself
    std::string about;      ///< one line for the expected files' header
    std::string input;      ///< the input file (absolute); empty when the simulator makes it
    InputKind kind = InputKind::kXbus;
    std::string sim_options;  ///< maghead-sim's options when it makes the input
    int sim_stream = 1;       ///< which IMU's capture (two-imu: 1 or 2)
    std::string offline_options;
    bool offline = true;
    long dump_lines = -1;  ///< -1: every line; 0: no dump
};

/// The case files (*.case) and dropped inputs (*.bin, *.csv, *.cols.xz) of a folder, sorted.
std::vector<std::string> findCaseFiles(const std::string& folder);
/// Reads a case file, or describes a dropped input with the defaults for its kind.
Case loadCase(const std::string& path, const std::string& source_dir);

struct CaseOutput {
    std::optional<std::string> dump;     ///< JSON lines, the dump's counters last
    std::optional<std::string> offline;  ///< the summary
};

/// Runs the case's programs in `work_dir` (made empty first) and returns the texts as the
/// expected files hold them, header included. `source_dir` makes the paths in them relative.
CaseOutput runCase(const Case& c, const std::string& work_dir, const std::string& source_dir);

}  // namespace maghead::regress
