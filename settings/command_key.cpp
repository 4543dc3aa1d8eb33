#include "command_key.hpp"

#include <sys/stat.h>

#include "command_auth.hpp"
#include "user_file.hpp"

namespace maghead::settings {

CommandKeyFile loadCommandKey(const std::string& path) {
    CommandKeyFile result;
    const UserFile file = readUserFile(path, 4096);
    if (!file.error.empty()) {
        result.error = file.error;
        return result;
    }
    // Checked after reading: the file is a regular one by then.
    struct stat info {};
    if (::stat(path.c_str(), &info) == 0 && (info.st_mode & S_IROTH) != 0) {
        result.error = path + ": readable by every user; a shared key must not be (chmod o-r " + path + ")";
        return result;
    }
    auto key = wire::parseCommandKey(file.text);
    if (!key) {
        result.error = path + ": not a key: expected at least " +
                       std::to_string(2 * wire::kMinCommandKeyBytes) +
                       " hexadecimal digits (e.g. head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \\n')";
        return result;
    }
    result.key = std::move(*key);
    return result;
}

}  // namespace maghead::settings
