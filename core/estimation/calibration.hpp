#pragma once

#include <cstdint>

#include "estimation/rotation.hpp"

namespace maghead::estimation {

/// Where a vehicle correction came from.
enum class VehicleCorrectionSource : std::uint8_t {
    kCalibration,  ///< the in-vehicle calibration's fit of circles driven
    kLearnt,       ///< learning while driving (VehicleLearning), held against GNSS courses
};

/// What the in-vehicle calibration (VehicleCalibration), or learning while driving, hands to stage 2: the
/// car's iron in the body frame b, on top of the sensor's stage-1 hard iron. With m_b = R_bs (m~ -
/// hard_iron), the corrected field is soft_iron_b (m_b - offset_b). soft_iron_b's upper-left 2x2 is the level
/// soft iron circles observe, its third row takes out the part of the horizontal field that
/// leaks into the vertical axis; its third column stays (0, 0, 1): the vertical field's own
/// scale and its leak into the horizontal axes do not turn with the car on a level road.
struct VehicleCorrection {
    bool valid = false;
    VehicleCorrectionSource source = VehicleCorrectionSource::kCalibration;
    Mat3 soft_iron_b = Mat3::Identity();  ///< dimensionless, body frame
    Vec3 offset_b = Vec3::Zero();         ///< mag units, body frame (the vehicle's hard iron)
    Vec3 offset_std_b = Vec3::Zero();     ///< mag units
    Vec3 soft_iron_std = Vec3::Zero();    ///< std of the 2x2's entries (xx, xy, yy)
    /// The mounting the fit was made with (R_bs): a correction in the body frame means nothing
    /// under another mounting.
    Mat3 mounting = Mat3::Identity();
    double residual_rel = 0.0;             ///< fit residual RMS, fraction of the field
    double predicted_heading_std = 0.0;    ///< rad, the heading error the fit leaves (1 sigma)
    bool vertical_from_reference = false;  ///< offset_b.z from the reference's vertical field
    /// rad, learnt only: the mounting's yaw misalignment (GNSS course minus the IMU's heading) and
    /// its std; a std of 0 says it was never estimated.
    double misalignment = 0.0, misalignment_std = 0.0;

    /// The correction in the sensor frame: corrected = soft_iron_s (m~ - hard_iron - offset_s).
    Mat3 softIronSensor() const { return mounting.transpose() * soft_iron_b * mounting; }
    Vec3 offsetSensor() const { return mounting.transpose() * offset_b; }
    /// Made under this mounting (to 1e-6 per element: a stored matrix reads back rounded).
    bool madeWith(const Mat3& r_bs) const { return (mounting - r_bs).cwiseAbs().maxCoeff() < 1e-6; }
};

/// What stage 1 hands to stage 2: sensor-frame corrections and the field as measured.
/// Raw data are corrected as w - gyr_bias, f - acc_bias, m - hard_iron (sensor frame s).
struct Calibration {
    bool valid = false;             ///< false: no calibration (all corrections zero)
    Vec3 hard_iron = Vec3::Zero();  ///< mag units, sensor frame
    Vec3 hard_iron_std = Vec3::Zero();
    Vec3 gyr_bias = Vec3::Zero();    ///< rad/s, sensor frame
    Vec3 acc_bias = Vec3::Zero();    ///< m/s^2, sensor frame
    double field_intensity = 0.0;    ///< mag units, |m - b_hi| at calibration (0: unknown)
    double field_inclination = 0.0;  ///< rad, dip measured at calibration
    /// The car's iron, when the in-vehicle calibration has run (valid also without a stage-1
    /// result: then hard_iron is zero and offset_b holds all of it).
    VehicleCorrection vehicle;
};

}  // namespace maghead::estimation
