#include "words.hpp"

#include "maghead/calibration_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/status_t.hpp"

namespace maghead::tools {

std::string_view stageWords(std::int8_t stage) {
    switch (stage) {
        case heading_t::STAGE_ALIGNING:
            return "aligning";
        case heading_t::STAGE_CALIBRATING:
            return "calibrating";
        case heading_t::STAGE_HEADING:
            return "heading";
        default:
            return "unknown";
    }
}

std::string_view magStatusWords(std::int8_t mag_status) {
    switch (mag_status) {
        case heading_t::MAG_USED:
            return "used";
        case heading_t::MAG_ABSENT:
            return "absent";
        case heading_t::MAG_REJECTED_NORM:
            return "rejected: norm";
        case heading_t::MAG_REJECTED_DIP:
            return "rejected: dip";
        case heading_t::MAG_REJECTED_INNOVATION:
            return "rejected: innov";
        case heading_t::MAG_RECOVERING:
            return "recovering";
        case heading_t::MAG_WITHHELD:
            return "withheld: course leads";
        default:
            return "unknown";
    }
}

std::string_view calibrationStateWords(std::int8_t state) {
    switch (state) {
        case calibration_t::STATE_IDLE:
            return "idle";
        case calibration_t::STATE_WAIT_STATIC:
            return "waiting for stillness";
        case calibration_t::STATE_HOLDING:
            return "holding";
        case calibration_t::STATE_MOVE:
            return "move to the next pose";
        case calibration_t::STATE_DONE:
            return "done";
        case calibration_t::STATE_FAILED:
            return "failed";
        case calibration_t::STATE_ABORTED:
            return "aborted";
        default:
            return "unknown";
    }
}

std::string_view axisName(std::int8_t axis) {
    switch (axis) {
        case calibration_t::AXIS_X:
            return "X";
        case calibration_t::AXIS_Y:
            return "Y";
        case calibration_t::AXIS_Z:
            return "Z";
        case calibration_t::AXIS_X_DOWN:
            return "X down";
        case calibration_t::AXIS_Y_DOWN:
            return "Y down";
        case calibration_t::AXIS_Z_DOWN:
            return "Z down";
        default:
            return "";
    }
}

std::string_view linkStateWords(std::int8_t link_state) {
    switch (link_state) {
        case status_t::LINK_DISCONNECTED:
            return "disconnected";
        case status_t::LINK_CONFIGURING:
            return "configuring";
        case status_t::LINK_MEASURING:
            return "measuring";
        case status_t::LINK_SILENT:
            return "silent";
        default:
            return "unknown";
    }
}

}  // namespace maghead::tools
