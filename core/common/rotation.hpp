#pragma once

// Rotation helpers in the project's conventions (docs/algorithm.md): quaternion [w x y z],
// Hamilton product (Eigen::Quaterniond is Hamilton; its constructor takes w, x, y, z),
// q = q_nb rotates body vectors into NED, Euler angles are ZYX (heading, then pitch, then roll).
// The estimators and the simulator both use these, so truth and estimate share one definition.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace maghead {

/// [v x]: the matrix with skew(v) * u = v.cross(u).
inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
    Eigen::Matrix3d m;
    m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
    return m;
}

/// exp of a rotation vector (axis * angle, rad): the unit quaternion, exact for any angle.
inline Eigen::Quaterniond quatFromRotationVector(const Eigen::Vector3d& rotation) {
    const double angle2 = rotation.squaredNorm();
    if (angle2 < 0.01) {
        // Below 0.1 rad (every gyro step and filter correction) the series in h^2 = angle^2/4,
        // to h^8, is exact to double precision (next term < 1e-19) and needs no sqrt, sin or cos.
        // Multiplications by the reciprocals (constants): a division costs ~15 cycles, and this
        // runs on every gyro sample in two filters.
        const double h2 = 0.25 * angle2;
        const double w =
            1.0 -
            h2 * 0.5 * (1.0 - h2 * (1.0 / 12.0) * (1.0 - h2 * (1.0 / 30.0) * (1.0 - h2 * (1.0 / 56.0))));
        const double s =
            0.5 *
            (1.0 - h2 * (1.0 / 6.0) *
                       (1.0 - h2 * (1.0 / 20.0) * (1.0 - h2 * (1.0 / 42.0) * (1.0 - h2 * (1.0 / 72.0)))));
        return Eigen::Quaterniond(w, s * rotation.x(), s * rotation.y(), s * rotation.z());
    }
    const double angle = std::sqrt(angle2);
    const Eigen::Vector3d axis_sin = rotation * (std::sin(0.5 * angle) / angle);
    return Eigen::Quaterniond(std::cos(0.5 * angle), axis_sin.x(), axis_sin.y(), axis_sin.z());
}

/// q / |q| for the per-sample renormalisation (Eigen's normalized() takes a sqrt and divides
/// each coefficient). A product of unit quaternions is unit to rounding: for |q|^2 = 1 + e with
/// |e| < 1e-8, one Newton step 1/|q| = (3 - |q|^2) / 2 is exact to 4e-17 (3 e^2 / 8), with no
/// sqrt or division; otherwise one sqrt and one division.
inline Eigen::Quaterniond normalizedQuat(const Eigen::Quaterniond& q) {
    const double n2 = q.squaredNorm();
    const double e = n2 - 1.0;
    Eigen::Quaterniond r = q;
    r.coeffs() *= (e < 1e-8 && e > -1e-8) ? 1.5 - 0.5 * n2 : 1.0 / std::sqrt(n2);
    return r;
}

/// log of a unit quaternion: the rotation vector (rad) of the shortest equivalent rotation.
inline Eigen::Vector3d rotationVectorOf(const Eigen::Quaterniond& q) {
    const double sign = q.w() < 0.0 ? -1.0 : 1.0;
    const Eigen::Vector3d vec = sign * q.vec();
    const double w = sign * q.w();
    const double vec_norm = vec.norm();
    if (vec_norm < 1e-12) return 2.0 * vec / w;
    return vec * (2.0 * std::atan2(vec_norm, w) / vec_norm);
}

/// The angle (rad) of the rotation that takes a to b: the attitude error between two estimates.
inline double angleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
    return rotationVectorOf(a.conjugate() * b).norm();
}

/// q_nb from ZYX Euler angles (rad): C_nb = Rz(heading) Ry(pitch) Rx(roll).
inline Eigen::Quaterniond quatFromEuler(double heading, double pitch, double roll) {
    return Eigen::Quaterniond(Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ())) *
           Eigen::Quaterniond(Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY())) *
           Eigen::Quaterniond(Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
}

/// Heading psi = atan2(C_nb[1,0], C_nb[0,0]) in (-pi, pi]: 0 north, +pi/2 east.
inline double headingOf(const Eigen::Matrix3d& c_nb) {
    return std::atan2(c_nb(1, 0), c_nb(0, 0));
}
/// Pitch theta = -asin(C_nb[2,0]) (nose up positive).
inline double pitchOf(const Eigen::Matrix3d& c_nb) {
    return -std::asin(std::clamp(c_nb(2, 0), -1.0, 1.0));
}
/// Roll phi = atan2(C_nb[2,1], C_nb[2,2]) (right side down positive).
inline double rollOf(const Eigen::Matrix3d& c_nb) {
    return std::atan2(c_nb(2, 1), c_nb(2, 2));
}
inline double headingOf(const Eigen::Quaterniond& q_nb) {
    return headingOf(q_nb.toRotationMatrix());
}
inline double pitchOf(const Eigen::Quaterniond& q_nb) {
    return pitchOf(q_nb.toRotationMatrix());
}
inline double rollOf(const Eigen::Quaterniond& q_nb) {
    return rollOf(q_nb.toRotationMatrix());
}

/// rotationAboutDown(-headingOf(c_nb)) * c_nb, the attitude with its heading taken out, from
/// C's first column (whose angle the heading is): no atan2, sin or cos.
inline Eigen::Matrix3d withoutHeading(const Eigen::Matrix3d& c_nb) {
    const double horizontal = std::sqrt(c_nb(0, 0) * c_nb(0, 0) + c_nb(1, 0) * c_nb(1, 0));
    const double c = horizontal > 0.0 ? c_nb(0, 0) / horizontal : 1.0;
    const double s = horizontal > 0.0 ? c_nb(1, 0) / horizontal : 0.0;
    Eigen::Matrix3d unturn;
    unturn << c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0;
    return unturn * c_nb;
}
/// The rotation about the NED down axis by `angle` (rad): turns n-frame vectors by a heading.
inline Eigen::Matrix3d rotationAboutDown(double angle) {
    Eigen::Matrix3d m;
    const double c = std::cos(angle);
    const double s = std::sin(angle);
    m << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
    return m;
}

}  // namespace maghead
