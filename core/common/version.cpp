#include "common/version.hpp"

#include "common/version_config.hpp"

namespace maghead {

std::string_view version() {
    return MAGHEAD_VERSION_STRING;
}

}  // namespace maghead
