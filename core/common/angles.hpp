#pragma once

#include <cmath>
#include <numbers>

namespace maghead {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
constexpr double kRadPerDeg = std::numbers::pi / 180.0;

constexpr double degToRad(double deg) {
    return deg * kRadPerDeg;
}
constexpr double radToDeg(double rad) {
    return rad * kDegPerRad;
}

/// Wraps an angle in degrees to [0, 360): a heading as a person reads it.
inline double wrapDeg360(double deg) {
    double wrapped = std::fmod(deg, 360.0);
    if (wrapped < 0.0) wrapped += 360.0;
    return wrapped >= 360.0 ? 0.0 : wrapped;
}

/// Wraps an angle in degrees to [-180, 180): an angle difference.
inline double wrapDeg180(double deg) {
    return wrapDeg360(deg + 180.0) - 180.0;
}

/// Wraps an angle in radians to [-pi, pi).
inline double wrapRadPi(double rad) {
    if (rad >= -std::numbers::pi && rad < std::numbers::pi) return rad;  // most calls: no fmod
    return degToRad(wrapDeg180(radToDeg(rad)));
}

}  // namespace maghead
