#pragma once

// Reading a file a user names (configuration, calibration, a recording) so that what is there
// cannot stall or exhaust the reader: only a regular file is read (a FIFO would block, a
// directory or a device is no file of ours), opened without blocking, up to a size limit.

#include <cstddef>
#include <string>

namespace maghead::settings {

struct [[nodiscard]] UserFile {
    std::string text;      ///< the whole content when `error` is empty
    std::string problem;   ///< "a directory, not a file", "47.0 MB, more than the 1.0 MB ...", ...
    std::string error;     ///< "PATH: " and the problem; empty when the file was read
    bool missing = false;  ///< the path does not exist (`error` says so too)
};

/// Reads the whole regular file at `path`, at most `max_bytes` of it (a larger file is an error).
UserFile readUserFile(const std::string& path, std::size_t max_bytes);

/// "" when `path` is a regular file that can be opened for reading, else why not (as above).
[[nodiscard]] std::string checkUserFile(const std::string& path);

}  // namespace maghead::settings
