#pragma once
// What the tests know of maghead-sim's emulated device without asking it.

#include "calibration_store.hpp"

namespace maghead::test {

/// The calibration of maghead-sim's device (its id, its default hard iron, the field at its
/// default place), as the bench procedure finds it.
inline settings::CalibrationRecord simulatedSensorRecord() {
    settings::CalibrationRecord record;
    record.device_id = 0x037003F8;
    record.hard_iron = {0.36, -0.28, 0.52};
    record.field_intensity = 1.11;
    record.field_inclination_deg = 63.6;
    return record;
}

}  // namespace maghead::test
