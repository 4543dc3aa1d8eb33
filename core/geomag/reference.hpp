#pragma once

#include <Eigen/Core>
#include <cmath>

namespace maghead {

/// The Earth's field where the vehicle is: from config, or from the World Magnetic Model.
/// m_n = F [cos I cos D, cos I sin D, sin I] in NED (I positive down, D positive east).
struct GeomagneticReference {
    double declination_rad = 0.0;  ///< D, east of true north positive
    double inclination_rad = 0.0;  ///< I, dip below the horizontal positive (northern hemisphere)
    double intensity = 1.0;        ///< F, in the magnetometer units the filter works in

    /// The field vector in NED against true north.
    Eigen::Vector3d fieldNedTrue() const {
        const double horizontal = intensity * std::cos(inclination_rad);
        return {horizontal * std::cos(declination_rad), horizontal * std::sin(declination_rad),
                intensity * std::sin(inclination_rad)};
    }
    /// The field vector in NED against magnetic north (D = 0).
    Eigen::Vector3d fieldNedMagnetic() const {
        return {intensity * std::cos(inclination_rad), 0.0, intensity * std::sin(inclination_rad)};
    }
};

}  // namespace maghead
