#pragma once

// The key commands are signed with (lcmtypes/command_auth.hpp), read from the file a user names:
// a regular file, not readable by every user, holding at least 32 hexadecimal digits.

#include <cstdint>
#include <string>
#include <vector>

namespace maghead::settings {

struct [[nodiscard]] CommandKeyFile {
    std::vector<std::uint8_t> key;  ///< valid when `error` is empty
    std::string error;              ///< "PATH: " and what is wrong with it
};

CommandKeyFile loadCommandKey(const std::string& path);

}  // namespace maghead::settings
