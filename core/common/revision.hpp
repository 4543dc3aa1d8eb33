#pragma once

#include <string>
#include <string_view>

// In the library maghead_revision, which only the programs link (core/common/CMakeLists.txt).
namespace maghead {

/// `git describe --always --dirty` of the tree this was built from, or "unknown" outside git.
std::string_view gitRevision();

/// What every program's --version prints: "magheadd 0.1.0 (git abc1234)".
std::string versionLine(std::string_view program);

}  // namespace maghead
