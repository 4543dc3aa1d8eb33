#include "common/revision.hpp"

#include "common/git_revision.hpp"
#include "common/version.hpp"

namespace maghead {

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
