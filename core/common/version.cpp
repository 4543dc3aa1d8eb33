#include "common/version.hpp"

#include "common/git_revision.hpp"
#include "common/version_config.hpp"

namespace maghead {

std::string_view version() {
    return MAGHEAD_VERSION_STRING;
}

std::string_view gitRevision() {
    return MAGHEAD_GIT_REVISION;
}

std::string versionLine(std::string_view program) {
    std::string line(program);
    line += ' ';
    line += version();
    line += " (git ";
    line += gitRevision();
    line += ')';
    return line;
}

}  // namespace maghead
