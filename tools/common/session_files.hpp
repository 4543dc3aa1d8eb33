#pragma once

// The names inside a session folder, as maghead-log writes them and maghead-replay reads them.

#include <cstdio>
#include <string>

namespace maghead::tools::session {

inline constexpr const char* kSessionFile = "session.yaml";  // written last: its presence says complete
inline constexpr const char* kConfigCopy = "magheadd.yaml";  // the daemon's configuration in use
inline constexpr const char* kCalibrationCopy = "calibration.yaml";  // its calibration file in use
/// What a file is called while it is written; renamed to its name when complete.
inline constexpr const char* kPartialSuffix = ".partial";

/// The n-th log file of a session (from 0): log-000.lcmlog, log-001.lcmlog, ...
inline std::string logName(int index) {
    char name[32];
    std::snprintf(name, sizeof name, "log-%03d.lcmlog", index);
    return name;
}

}  // namespace maghead::tools::session
