#pragma once

// Rotation helpers shared by the estimators. Conventions (docs/algorithm.md):
// quaternion [w x y z], Hamilton product, q = q_nb rotates body vectors into the navigation
// frame n (NED). Eigen::Quaterniond is Hamilton; its constructor takes (w, x, y, z).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace maghead::estimation {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;

/// [v x]: the matrix with skew(v) * u = v.cross(u).
inline Mat3 skew(const Vec3& v) {
    Mat3 m;
    m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
    return m;
}

/// The unit quaternion of the rotation vector `rotation` (axis * angle, rad), exact for any angle.
inline Quat quatFromRotationVector(const Vec3& rotation) {
    const double angle = rotation.norm();
    if (angle < 1e-12) {
        // Second-order series keeps the result unit length to machine precision.
        const Quat q(1.0 - angle * angle / 8.0, 0.5 * rotation.x(), 0.5 * rotation.y(),
                     0.5 * rotation.z());
        return q.normalized();
    }
    const double half = 0.5 * angle;
    const Vec3 axis = rotation / angle;
    return Quat(std::cos(half), std::sin(half) * axis.x(), std::sin(half) * axis.y(),
                std::sin(half) * axis.z());
}

/// The small-angle correction quaternion [1, phi/2], normalised (the paper's compensation step).
inline Quat smallAngleQuat(const Vec3& phi) {
    return Quat(1.0, 0.5 * phi.x(), 0.5 * phi.y(), 0.5 * phi.z()).normalized();
}

/// Heading psi = atan2(C_nb[1,0], C_nb[0,0]): 0 = north, +pi/2 = east (rad, in (-pi, pi]).
inline double headingOf(const Mat3& c_nb) { return std::atan2(c_nb(1, 0), c_nb(0, 0)); }

/// Roll and pitch of a body-to-NED rotation (ZYX Euler angles, rad).
inline double rollOf(const Mat3& c_nb) { return std::atan2(c_nb(2, 1), c_nb(2, 2)); }
inline double pitchOf(const Mat3& c_nb) {
    return std::asin(std::clamp(-c_nb(2, 0), -1.0, 1.0));
}

/// The rotation about the NED down axis by `angle` (rad): rotates n-frame vectors by a heading.
inline Mat3 rotationAboutDown(double angle) {
    Mat3 m;
    const double c = std::cos(angle);
    const double s = std::sin(angle);
    m << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
    return m;
}

/// An attitude from a measured specific force f_b (points up at rest) and magnetic field m_b,
/// both in the body frame: roll and pitch from f_b, heading from the horizontal part of m_b
/// against magnetic north. Returns q_nb. Needs f_b not parallel to m_b.
inline Quat attitudeFromAccMag(const Vec3& f_b, const Vec3& m_b) {
    const Vec3 down_b = -f_b.normalized();              // n-frame z axis seen in b
    const Vec3 east_b = down_b.cross(m_b).normalized();  // n-frame y axis seen in b
    const Vec3 north_b = east_b.cross(down_b);           // n-frame x axis seen in b
    Mat3 c_nb;  // rows: the n axes in b coordinates, so it maps b to n
    c_nb.row(0) = north_b.transpose();
    c_nb.row(1) = east_b.transpose();
    c_nb.row(2) = down_b.transpose();
    return Quat(c_nb).normalized();
}

}  // namespace maghead::estimation
