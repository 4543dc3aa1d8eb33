#pragma once

#include <string_view>

namespace maghead {

/// The project version, "major.minor.patch", as set by project() in the top-level CMakeLists.txt.
std::string_view version();

}  // namespace maghead
