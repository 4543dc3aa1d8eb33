#pragma once

#include "estimation/rotation.hpp"

namespace maghead::estimation {

/// A device held still by hand. The static detector is for a fixture or a vehicle at rest: a
/// hand's 4-12 Hz tremor is several times its noise scales, so a hand-held device is never
/// static to it. This one asks whether the device keeps its attitude: the tremor averages out
/// over a window, a turn or a slow creep does not. Held when, with both averaged over window_s
/// (first order), the rate is below max_rate and the specific force within gravity_tolerance of
/// g; left when, averaged over the short leave_window_s, the rate exceeds max_turn_rate or the up
/// direction is max_tilt from where it was when the hold began. A turn that starts slowly still
/// counts as held for its first moments (0.7 s of maghead-sim's 8 s turns): a diagnosis, not
/// rest for a filter.
struct HoldDetectorParams {
    double window_s = 1.0;           ///< s, the averaging time constant. Default 1
    double max_rate = 0.02;          ///< rad/s, |mean w| at most (bias included). Default 0.02
    double max_tilt = 0.035;         ///< rad (2 deg), the drift of the up direction. Default 0.035
    double leave_window_s = 0.1;     ///< s. Default 0.1
    double max_turn_rate = 0.25;     ///< rad/s, over leave_window_s. Default 0.25 (a tremor: about 0.05)
    double gravity = 9.80665;        ///< m/s^2. Default 9.80665
    double gravity_tolerance = 0.5;  ///< m/s^2, | |mean f| - g | at most. Default 0.5
};

class HoldDetector {
public:
    explicit HoldDetector(const HoldDetectorParams& params = {}) : params_(params) {}

    /// One accel + gyro sample (sensor frame, m/s^2 and rad/s), dt_s since the previous one.
    /// Returns holding() after it.
    bool update(const Vec3& acc, const Vec3& gyr, double dt_s);
    /// Quiet for window_s (the averages settled) and not moved since.
    bool holding() const { return holding_; }
    void reset();

private:
    HoldDetectorParams params_;
    Vec3 mean_rate_ = Vec3::Zero(), mean_force_ = Vec3::Zero();
    Vec3 recent_rate_ = Vec3::Zero(), recent_force_ = Vec3::Zero();  // over leave_window_s
    Vec3 hold_up_ = Vec3::UnitZ();  // the up direction when the quiet stretch began
    double quiet_s_ = 0.0, seen_s_ = 0.0;
    bool quiet_ = false, holding_ = false;
};

}  // namespace maghead::estimation
