#pragma once

// The estimators' own rotation helpers and short type names; the general ones (skew, exp/log,
// Euler angles) are in common/rotation.hpp, shared with the simulator.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/rotation.hpp"

namespace maghead::estimation {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;

/// The small-angle correction quaternion [1, phi/2], normalised (the paper's compensation step).
inline Quat smallAngleQuat(const Vec3& phi) {
    return Quat(1.0, 0.5 * phi.x(), 0.5 * phi.y(), 0.5 * phi.z()).normalized();
}

/// An attitude from a measured specific force f_b (points up at rest) and magnetic field m_b,
/// both in the body frame: roll and pitch from f_b, heading from the horizontal part of m_b
/// against magnetic north. Returns q_nb. Needs f_b not parallel to m_b.
inline Quat attitudeFromAccMag(const Vec3& f_b, const Vec3& m_b) {
    const Vec3 down_b = -f_b.normalized();               // n-frame z axis seen in b
    const Vec3 east_b = down_b.cross(m_b).normalized();  // n-frame y axis seen in b
    const Vec3 north_b = east_b.cross(down_b);           // n-frame x axis seen in b
    Mat3 c_nb;  // rows: the n axes in b coordinates, so it maps b to n
    c_nb.row(0) = north_b.transpose();
    c_nb.row(1) = east_b.transpose();
    c_nb.row(2) = down_b.transpose();
    return Quat(c_nb).normalized();
}

}  // namespace maghead::estimation
