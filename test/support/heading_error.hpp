#pragma once
// data/README.md's heading error: e = q_est * inverse(q_ref), the heading error is e's rotation
// about the vertical, wrapped to +-180 deg (both quaternions rotate sensor vectors into ENU).
// What the BROAD tests and the regression suite score; tools/eval/metrics.py is the same in Python.
#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

namespace maghead::test {

inline double headingErrorDeg(const Eigen::Quaterniond& q_est, const Eigen::Quaterniond& q_ref) {
    const Eigen::Quaterniond e = q_est * q_ref.inverse();
    return std::remainder(2.0 * std::atan2(e.z(), e.w()), 2.0 * std::numbers::pi) * 180.0 / std::numbers::pi;
}

}  // namespace maghead::test
