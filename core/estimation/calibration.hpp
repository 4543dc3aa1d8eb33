#pragma once

#include "estimation/rotation.hpp"

namespace maghead::estimation {

/// What stage 1 hands to stage 2: sensor-frame corrections and the field as measured.
/// Raw data are corrected as w - gyr_bias, f - acc_bias, m - hard_iron (sensor frame s).
struct Calibration {
    bool valid = false;              ///< false: no calibration (all corrections zero)
    Vec3 hard_iron = Vec3::Zero();   ///< mag units, sensor frame
    Vec3 hard_iron_std = Vec3::Zero();
    Vec3 gyr_bias = Vec3::Zero();    ///< rad/s, sensor frame
    Vec3 acc_bias = Vec3::Zero();    ///< m/s^2, sensor frame
    double field_intensity = 0.0;    ///< mag units, |m - b_hi| at calibration (0: unknown)
    double field_inclination = 0.0;  ///< rad, dip measured at calibration
};

}  // namespace maghead::estimation
