#pragma once

#include <cstdint>
#include <string_view>

namespace maghead::tools {

// The message enums in the words a person reads (heading_t, calibration_t, status_t).

std::string_view stageWords(std::int8_t stage);             ///< heading_t::STAGE_*
std::string_view magStatusWords(std::int8_t mag_status);    ///< heading_t::MAG_*
std::string_view calibrationStateWords(std::int8_t state);  ///< calibration_t::STATE_*
std::string_view axisName(std::int8_t axis);                ///< calibration_t::AXIS_*: "X", "Y", "Z" or ""
std::string_view linkStateWords(std::int8_t link_state);    ///< status_t::LINK_*

}  // namespace maghead::tools
