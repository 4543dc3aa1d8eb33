#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "sim/params.hpp"
#include "sim/random.hpp"

namespace maghead::sim {

/// What a phase of the motion is.
enum class PhaseKind {
    hold,       ///< static, device in hand or on a fixture (calibration)
    hand_move,  ///< moved by hand between two holds
    stop,       ///< the vehicle static
    drive,      ///< the vehicle moving (speeding up, cruising, braking or turning)
};

/// One phase of the timeline, for tests and plots ("after the z-up hold", "segment 5").
struct Phase {
    PhaseKind kind = PhaseKind::hold;
    std::string name;  ///< e.g. "hold x up", "segment 3 cruise", "stop"
    double start_s = 0.0;
    double end_s = 0.0;
    int segment = -1;  ///< drive segment index (0-based), -1 outside segments
    bool is_static = false;
    bool disturbed = false;  ///< part of it passes high-voltage lines
};

/// The true motion at one instant, before vibration and tremor (those are added by Motion).
struct Kinematics {
    Eigen::Quaterniond q_nb = Eigen::Quaterniond::Identity();
    Eigen::Vector3d vel_n = Eigen::Vector3d::Zero();  ///< m/s, NED
    Eigen::Vector3d acc_n = Eigen::Vector3d::Zero();  ///< m/s^2, NED, kinematic (no gravity)
    /// m/s^2, body frame: vibration and tremor acceleration on top of acc_n
    Eigen::Vector3d extra_acc_b = Eigen::Vector3d::Zero();
    bool is_static = false;
    /// 0..1: how strongly a disturbance acts now (0 outside a disturbed zone)
    double disturbance_envelope = 0.0;
    /// The device is in the vehicle (stops and drives), where the car's iron acts on it.
    bool in_vehicle = false;
    /// The drive's current, about 1 at full acceleration, negative when braking (regeneration).
    double drive_current = 0.0;
    int phase = 0;
};

/// The scenario's motion as a sequence of phases (legs) with smooth profiles, evaluated at any
/// time. Smooth: speed, heading and roll/pitch follow raised-cosine profiles whose rates are
/// continuous at every phase boundary, so the body rate has no jumps; vibration and tremor are
/// sums of random-phase sines drawn from the seed. Evaluating is free of allocation.
class Motion {
public:
    explicit Motion(const SimParams& params);  ///< throws std::invalid_argument on bad params

    double duration_s() const { return duration_s_; }
    const std::vector<Phase>& phases() const { return phases_; }
    bool isDrive() const { return is_drive_; }

    /// The kinematics at t (clamped to [0, duration]).
    Kinematics evaluate(double t_s) const;

    /// Calibration with `follow`: the pose held at now_s ends, and the device is turned (by hand,
    /// in move_s) so that sensor axis `up_axis` points up, then held for hold_s at most. Asked
    /// during a turn, the next turn starts when that one ends. Returns when the new hold starts.
    double takePose(double now_s, const Eigen::Vector3d& up_axis);
    /// Calibration with `follow`: the scenario ends at now_s (or when the turn under way ends).
    void end(double now_s);

    /// The field disturbance in NED (same unit as the Earth's field passed), at t, given the
    /// envelope from evaluate(): a slowly turning vector of size strength * field * envelope.
    Eigen::Vector3d disturbanceNed(double t_s, double envelope, double field_intensity) const;

private:
    struct Leg {
        PhaseKind kind = PhaseKind::hold;
        double start_s = 0.0;
        double duration_s = 1.0;
        bool hand_held = false;
        // hold and hand_move: attitude q_nb from q_from to q_to, lifted by lift_m on the way
        Eigen::Quaterniond q_from = Eigen::Quaterniond::Identity();
        Eigen::Quaterniond q_to = Eigen::Quaterniond::Identity();
        double lift_m = 0.0;
        // stop and drive: speed, heading and road grade from ..0 to ..1 (raised cosine)
        double speed0 = 0.0, speed1 = 0.0;
        double heading0 = 0.0, heading_change = 0.0;
        double slope0 = 0.0, slope1 = 0.0;
        /// > 0: a steady turn, the rate ramping in and out over this many s (raised cosine)
        /// instead of the heading following one raised cosine (whose rate peaks at twice the mean)
        double turn_ramp_s = 0.0;
        bool disturbed = false;  // the middle of the leg passes high-voltage lines
        bool reverse = false;    // the vehicle moves against its x axis
    };
    struct SineBank {
        Eigen::Vector3d amplitude[8];
        double frequency_hz[8] = {};
        Eigen::Vector3d phase[8];
        int count = 0;
        Eigen::Vector3d value(double t_s) const;
    };

    void buildCalibration(const SimParams& params, double& t, Eigen::Quaterniond& q_nb_out);
    /// q_nb with sensor axis `up_axis` pointing up, at a heading drawn from `rng`.
    Eigen::Quaterniond poseAttitude(const Eigen::Vector3d& up_axis, Rng& rng) const;
    /// Calibration legs (of calibration_'s move_s, hold_s and tremor); each returns its end.
    double addHandMove(double start_s, const Eigen::Quaterniond& from, const Eigen::Quaterniond& to,
                       const std::string& name);
    double addHold(double start_s, const Eigen::Quaterniond& q_nb, const std::string& name);
    /// Follow mode: drops a hold not yet begun at now_s, cuts the one under way at now_s.
    void cutLastHold(double now_s);
    void buildVehicle(const SimParams& params, double& t, const Eigen::Quaterniond* start_q_nb);
    void buildParked(const SimParams& params, double& t);
    void addLeg(const Leg& leg, const std::string& name, int segment, bool disturbed);
    Kinematics evaluateLeg(const Leg& leg, double t_s) const;
    /// A pothole's shock and pitch, when t_s is in one (VehicleParams::pothole_spacing_m).
    void addPothole(double t_s, Kinematics& k) const;

    CalibrationParams calibration_;
    Eigen::Quaterniond q_sb_ = Eigen::Quaterniond::Identity();  // sensor to body of the first IMU
    Rng follow_rng_;                                            // follow mode: the poses' headings
    std::vector<Leg> legs_;
    std::vector<Phase> phases_;
    double duration_s_ = 0.0;
    bool is_drive_ = false;
    VehicleParams vehicle_;
    int circles_each_way_ = 0;
    SineBank tremor_angle_, tremor_accel_;
    SineBank road_angle_, road_accel_, engine_accel_;
    SineBank disturbance_wobble_;
    Eigen::Vector3d disturbance_direction_ = Eigen::Vector3d::UnitX();
    double disturbance_strength_ = 0.0;
    std::vector<double> pothole_times_s_;  // increasing: the middle of each pothole
};

}  // namespace maghead::sim
