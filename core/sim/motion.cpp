#include "sim/motion.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "common/rotation.hpp"
#include "sim/random.hpp"

namespace maghead::sim {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
// Random streams of the motion (the IMUs use others, see simulator.cpp).
constexpr std::uint64_t kRouteStream = 1;
constexpr std::uint64_t kPoseStream = 2;
constexpr std::uint64_t kVibrationStream = 3;
constexpr std::uint64_t kFollowStream = 4;

/// Raised-cosine step over [0, 1]: s(0) = 0, s(1) = 1, with s' and s'' zero at both ends, so a
/// quantity that follows it has continuous rate and acceleration at the phase boundaries.
struct RaisedCosine {
    double s, ds, dds;  // value, d/dt, d2/dt2 for a phase of duration T
    RaisedCosine(double u_s, double duration_s) {
        const double tau = std::clamp(u_s / duration_s, 0.0, 1.0);
        const double angle = kTwoPi * tau;
        s = tau - std::sin(angle) / kTwoPi;
        ds = (1.0 - std::cos(angle)) / duration_s;
        dds = kTwoPi * std::sin(angle) / (duration_s * duration_s);
    }
};

/// Minimum-jerk step (10 tau^3 - 15 tau^4 + 6 tau^5): a hand move from rest to rest.
double minimumJerk(double tau) {
    tau = std::clamp(tau, 0.0, 1.0);
    return tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
}

/// Smooth 0..1 factor of vibration with speed: none at rest, full from 3 m/s.
double vibrationFactor(double speed_mps) {
    const double x = std::clamp(speed_mps / 3.0, 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}

Eigen::Quaterniond quatFromMatrix(const Eigen::Matrix3d& rotation) {
    return Eigen::Quaterniond(rotation).normalized();
}

/// "hold x up", "hold z down" for a sensor axis; "hold pose" for any other direction.
std::string holdName(const Eigen::Vector3d& up_axis) {
    const char* names[] = {"x", "y", "z"};
    for (int axis = 0; axis < 3; ++axis)
        for (const double sign : {1.0, -1.0})
            if (up_axis == sign * Eigen::Vector3d::Unit(axis))
                return std::string("hold ") + names[axis] + (sign > 0 ? " up" : " down");
    return "hold pose";
}

}  // namespace

Eigen::Vector3d Motion::SineBank::value(double t_s) const {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int i = 0; i < count; ++i) {
        const double angle = kTwoPi * frequency_hz[i] * t_s;
        for (int axis = 0; axis < 3; ++axis)
            sum[axis] += amplitude[i][axis] * std::sin(angle + phase[i][axis]);
    }
    return sum;
}

namespace {

/// count sines with frequencies in [f_low, f_high], each axis with RMS rms[axis] in total.
template <typename Bank>
void fillBank(Bank& bank, Rng& rng, int count, double f_low, double f_high, const Eigen::Vector3d& rms,
              double displacement_to_accel = 0.0) {
    bank.count = count;
    const double per_component = std::sqrt(2.0 / count);
    for (int i = 0; i < count; ++i) {
        bank.frequency_hz[i] = rng.uniform(f_low, f_high);
        const double omega = kTwoPi * bank.frequency_hz[i];
        // Given a displacement RMS, the acceleration of each sine is displacement * omega^2.
        const double gain = displacement_to_accel > 0.0 ? omega * omega : 1.0;
        bank.amplitude[i] = rms * (per_component * gain);
        for (int axis = 0; axis < 3; ++axis) bank.phase[i][axis] = rng.uniform(0.0, kTwoPi);
    }
}

}  // namespace

Motion::Motion(const SimParams& params)
    : calibration_(params.calibration),
      q_sb_(quatFromMatrix(params.imu[0].R_bs).conjugate()),
      follow_rng_(params.seed, kFollowStream),
      vehicle_(params.vehicle),
      circles_each_way_(params.scenario == Scenario::car_park
                            ? (params.vehicle.circles_each_way > 0 ? params.vehicle.circles_each_way : 2)
                            : params.vehicle.circles_each_way) {
    Rng vibration_rng(params.seed, kVibrationStream);
    const CalibrationParams& cal = params.calibration;
    if (cal.tremor_rad < 0.0 || cal.tremor_m < 0.0)
        throw std::invalid_argument("calibration tremor must be >= 0");
    fillBank(tremor_angle_, vibration_rng, 6, 4.0, 12.0, Eigen::Vector3d::Constant(cal.tremor_rad));
    fillBank(tremor_accel_, vibration_rng, 6, 4.0, 12.0, Eigen::Vector3d::Constant(cal.tremor_m), 1.0);
    const VehicleParams& veh = params.vehicle;
    fillBank(road_angle_, vibration_rng, 8, 1.0, 15.0,
             Eigen::Vector3d(1.0, 1.0, 0.3) * veh.road_vibration_rad);
    fillBank(road_accel_, vibration_rng, 8, 1.0, 15.0,
             Eigen::Vector3d(0.3, 0.3, 1.0) * veh.road_vibration_mps2);
    fillBank(engine_accel_, vibration_rng, 4, 25.0, 40.0,
             Eigen::Vector3d::Constant(veh.engine_vibration_mps2));
    fillBank(disturbance_wobble_, vibration_rng, 4, 0.05, 0.5, Eigen::Vector3d::Constant(0.5));
    {
        Eigen::Vector3d direction(vibration_rng.normal(), vibration_rng.normal(), vibration_rng.normal());
        disturbance_direction_ = direction.normalized();
    }
    if (veh.disturbance_strength < 0.0) throw std::invalid_argument("disturbance_strength must be >= 0");
    disturbance_strength_ = veh.disturbance_strength;

    double t = 0.0;
    switch (params.scenario) {
        case Scenario::calibration: {
            Eigen::Quaterniond last = Eigen::Quaterniond::Identity();
            buildCalibration(params, t, last);
            break;
        }
        case Scenario::vehicle:
        case Scenario::car_park:
        case Scenario::two_imu: {
            is_drive_ = true;
            if (veh.with_calibration) {
                Eigen::Quaterniond last = Eigen::Quaterniond::Identity();
                buildCalibration(params, t, last);
                buildVehicle(params, t, &last);
            } else {
                buildVehicle(params, t, nullptr);
            }
            break;
        }
        case Scenario::parked:
            is_drive_ = true;
            buildParked(params, t);
            break;
    }
    duration_s_ = t;
}

void Motion::addLeg(const Leg& leg, const std::string& name, int segment, bool disturbed) {
    if (!(leg.duration_s > 0.0)) throw std::invalid_argument("motion phase '" + name + "' has no duration");
    legs_.push_back(leg);
    Phase phase;
    phase.kind = leg.kind;
    phase.name = name;
    phase.start_s = leg.start_s;
    phase.end_s = leg.start_s + leg.duration_s;
    phase.segment = segment;
    phase.is_static = leg.kind == PhaseKind::hold || leg.kind == PhaseKind::stop;
    phase.disturbed = disturbed;
    phases_.push_back(phase);
}

void Motion::buildCalibration(const SimParams& params, double& t, Eigen::Quaterniond& q_nb_out) {
    const CalibrationParams& cal = params.calibration;
    if (!(cal.hold_s > 0.0) || !(cal.move_s > 0.0))
        throw std::invalid_argument("calibration hold_s and move_s must be > 0");
    Rng rng(params.seed, kPoseStream);
    std::vector<Eigen::Vector3d> up_axes = cal.up_axes;
    if (cal.follow) {
        if (up_axes.empty()) throw std::invalid_argument("calibration needs at least one pose");
        up_axes.resize(1);  // the pose it starts in; the rest it is told
    }
    if (cal.random_pose_count > 0) {
        up_axes.clear();
        for (int i = 0; i < cal.random_pose_count; ++i)
            up_axes.emplace_back(rng.normal(), rng.normal(), rng.normal());
    }
    if (up_axes.empty()) throw std::invalid_argument("calibration needs at least one pose");

    Eigen::Quaterniond previous = Eigen::Quaterniond::Identity();
    for (std::size_t i = 0; i < up_axes.size(); ++i) {
        const Eigen::Quaterniond q_nb = poseAttitude(up_axes[i], rng);
        if (i > 0) t = addHandMove(t, previous, q_nb, "move to pose " + std::to_string(i + 1));
        const std::string name = holdName(up_axes[i]);
        t = addHold(
            t, q_nb,
            cal.random_pose_count > 0 || name == "hold pose" ? "hold pose " + std::to_string(i + 1) : name);
        previous = q_nb;
    }
    q_nb_out = previous;
}

double Motion::addHandMove(double start_s, const Eigen::Quaterniond& from, const Eigen::Quaterniond& to,
                           const std::string& name) {
    Leg move;
    move.kind = PhaseKind::hand_move;
    move.start_s = start_s;
    move.duration_s = calibration_.move_s;
    move.hand_held = true;
    move.q_from = from;
    move.q_to = to;
    move.lift_m = calibration_.lift_m;
    addLeg(move, name, -1, false);
    return start_s + move.duration_s;
}

double Motion::addHold(double start_s, const Eigen::Quaterniond& q_nb, const std::string& name) {
    Leg hold;
    hold.kind = PhaseKind::hold;
    hold.start_s = start_s;
    hold.duration_s = calibration_.hold_s;
    hold.hand_held = calibration_.tremor_rad > 0.0 || calibration_.tremor_m > 0.0;
    hold.q_from = hold.q_to = q_nb;
    addLeg(hold, name, -1, false);
    return start_s + hold.duration_s;
}

Eigen::Quaterniond Motion::poseAttitude(const Eigen::Vector3d& up_axis, Rng& rng) const {
    // The truth is q_nb; the body frame stays attached to the sensor through the mounting R_bs
    // of the first IMU.
    if (!(up_axis.norm() > 0.0)) throw std::invalid_argument("calibration up axis is zero");
    const Eigen::Vector3d up_n(0.0, 0.0, -1.0);
    const Eigen::Quaterniond level = Eigen::Quaterniond::FromTwoVectors(up_axis.normalized(), up_n);
    const double heading = rng.uniform(0.0, kTwoPi);
    const Eigen::Quaterniond q_ns =
        Eigen::Quaterniond(Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ())) * level;
    return (q_ns * q_sb_).normalized();
}

void Motion::cutLastHold(double now_s) {
    if (!calibration_.follow || legs_.empty() || legs_.back().kind != PhaseKind::hold)
        throw std::logic_error("Motion: takePose and end are for the calibration's follow mode");
    Leg& hold = legs_.back();
    if (now_s <= hold.start_s && legs_.size() > 1) {  // the turn to it is still under way
        legs_.pop_back();
        phases_.pop_back();
        duration_s_ = legs_.back().start_s + legs_.back().duration_s;
        return;
    }
    hold.duration_s = std::clamp(now_s - hold.start_s, 1e-6, hold.duration_s);
    phases_.back().end_s = duration_s_ = hold.start_s + hold.duration_s;
}

double Motion::takePose(double now_s, const Eigen::Vector3d& up_axis) {
    cutLastHold(now_s);
    const Leg& last = legs_.back();
    const Eigen::Quaterniond from = last.kind == PhaseKind::hold ? last.q_from : last.q_to;
    const Eigen::Quaterniond to = poseAttitude(up_axis, follow_rng_);
    const double hold_start = addHandMove(duration_s_, from, to, "move to " + holdName(up_axis).substr(5));
    duration_s_ = addHold(hold_start, to, holdName(up_axis));
    return hold_start;
}

void Motion::end(double now_s) {
    cutLastHold(now_s);
}

void Motion::buildVehicle(const SimParams& params, double& t, const Eigen::Quaterniond* start_q_nb) {
    const VehicleParams& veh = params.vehicle;
    if (!(veh.max_accel_mps2 > 0.0) || !(veh.max_brake_mps2 > 0.0) || !(veh.turn_speed_mps > 0.0) ||
        !(veh.turn_radius_m > 0.0))
        throw std::invalid_argument("vehicle accelerations, turn speed and turn radius must be > 0");
    if (veh.pothole_spacing_m < 0.0 || (veh.pothole_spacing_m > 0.0 && !(veh.pothole_duration_s > 0.0)))
        throw std::invalid_argument("pothole spacing must be >= 0, and with potholes their duration > 0");
    std::vector<DriveSegment> segments = veh.segments;
    if (segments.empty()) {
        Rng rng(params.seed, kRouteStream);
        for (int i = 0; i < 8; ++i) {
            DriveSegment segment;
            segment.length_m = rng.uniform(250.0, 500.0);
            segment.cruise_speed_mps = rng.uniform(10.0, 16.7);
            const double turn = degToRad(rng.uniform(60.0, 120.0));
            segment.turn_after_rad = rng.uniform() < 0.5 ? -turn : turn;
            const double slope = rng.uniform(-veh.max_slope_rad, veh.max_slope_rad);
            segment.slope_rad = veh.slopes ? slope : 0.0;
            segment.stop_after = i == 2 || i == 5;
            segment.disturbed = i == 0 || i == 4;  // the paper's segments 1 and 5
            segments.push_back(segment);
        }
    }
    for (const DriveSegment& segment : segments)
        if (!(segment.length_m > 0.0) || !(segment.cruise_speed_mps > 0.0))
            throw std::invalid_argument("drive segments need length_m > 0 and cruise_speed_mps > 0");

    double heading = veh.initial_heading_rad;
    if (start_q_nb != nullptr) {
        // Mount the device: from the last calibration hold into the vehicle, level at its heading.
        Leg mount;
        mount.kind = PhaseKind::hand_move;
        mount.start_s = t;
        mount.duration_s = veh.mount_s;
        mount.hand_held = true;
        mount.q_from = *start_q_nb;
        mount.q_to = quatFromEuler(heading, 0.0, 0.0);
        mount.lift_m = params.calibration.lift_m;
        addLeg(mount, "mount in vehicle", -1, false);
        t += mount.duration_s;
    }

    double speed = 0.0;
    double slope = 0.0;
    bool reversing = false;
    auto add_drive = [&](PhaseKind kind, double duration, double speed1, double heading_change, double slope1,
                         const std::string& name, int segment, bool disturbed, double turn_ramp_s = 0.0) {
        Leg leg;
        leg.turn_ramp_s = turn_ramp_s;
        leg.kind = kind;
        leg.start_s = t;
        leg.duration_s = duration;
        leg.speed0 = speed;
        leg.speed1 = speed1;
        leg.heading0 = heading;
        leg.heading_change = heading_change;
        leg.slope0 = slope;
        leg.slope1 = slope1;
        leg.disturbed = disturbed;
        leg.reverse = reversing;
        addLeg(leg, name, segment, disturbed);
        t += duration;
        speed = speed1;
        heading += heading_change;
        slope = slope1;
    };
    // A raised-cosine speed change of dv peaks at 2 dv / T: choose T for the peak acceleration.
    auto change_time = [](double dv, double peak) { return std::max(1.0, 2.0 * std::abs(dv) / peak); };

    add_drive(PhaseKind::stop, veh.initial_stop_s, 0.0, 0.0, 0.0, "initial stop", -1, false);
    if (veh.reverse_s > 0.0) {
        if (!(veh.reverse_speed_mps > 0.0) || !(veh.reverse_stop_s > 0.0))
            throw std::invalid_argument("reversing speed and the stop after it must be > 0");
        const double v = veh.reverse_speed_mps;
        reversing = true;
        add_drive(PhaseKind::drive, change_time(v, veh.max_accel_mps2), v, veh.reverse_turn_rad, 0.0,
                  "reverse out", -1, false);
        add_drive(PhaseKind::drive, veh.reverse_s, v, 0.0, 0.0, "reversing", -1, false);
        add_drive(PhaseKind::drive, change_time(v, veh.max_brake_mps2), 0.0, 0.0, 0.0, "reverse brake", -1,
                  false);
        reversing = false;
        add_drive(PhaseKind::stop, veh.reverse_stop_s, 0.0, 0.0, 0.0, "stop after reversing", -1, false);
    }
    if (circles_each_way_ > 0) {
        if (!(veh.circle_radius_m > 0.0) || !(veh.circle_speed_mps > 0.0) || !(veh.circles_stop_s > 0.0))
            throw std::invalid_argument("circle radius, speed and the stop after them must be > 0");
        const double v = veh.circle_speed_mps;
        const double circles_s = circles_each_way_ * kTwoPi * veh.circle_radius_m / v;
        constexpr double kRampS = 3.0;
        add_drive(PhaseKind::drive, change_time(v, veh.max_accel_mps2), v, 0.0, 0.0, "circles pull away", -1,
                  false);
        for (const double direction : {-1.0, 1.0}) {  // left (heading falling), then right
            add_drive(PhaseKind::drive, circles_s + kRampS, v, direction * circles_each_way_ * kTwoPi, 0.0,
                      direction < 0 ? "circles left" : "circles right", -1, false, kRampS);
        }
        add_drive(PhaseKind::drive, change_time(v, veh.max_brake_mps2), 0.0, 0.0, 0.0, "circles brake", -1,
                  false);
        add_drive(PhaseKind::stop, veh.circles_stop_s, 0.0, 0.0, 0.0, "stop after circles", -1, false);
    }
    for (std::size_t i = 0; i < segments.size(); ++i) {
        const DriveSegment& seg = segments[i];
        const int index = static_cast<int>(i);
        const std::string prefix = "segment " + std::to_string(i + 1);
        const bool last = i + 1 == segments.size();
        const double end_speed = (seg.stop_after || last) ? 0.0 : veh.turn_speed_mps;
        const double accel_s = change_time(seg.cruise_speed_mps - speed, veh.max_accel_mps2);
        const double brake_s = change_time(seg.cruise_speed_mps - end_speed, veh.max_brake_mps2);
        const double accel_m = 0.5 * (speed + seg.cruise_speed_mps) * accel_s;
        const double brake_m = 0.5 * (seg.cruise_speed_mps + end_speed) * brake_s;
        const double cruise_s = std::max(2.0, (seg.length_m - accel_m - brake_m) / seg.cruise_speed_mps);
        add_drive(PhaseKind::drive, accel_s, seg.cruise_speed_mps, 0.0, seg.slope_rad, prefix + " speed up",
                  index, false);
        if (veh.pothole_spacing_m > 0.0) {
            const double every_s = veh.pothole_spacing_m / seg.cruise_speed_mps;
            for (double at = t + 0.5 * every_s; at < t + cruise_s - veh.pothole_duration_s; at += every_s)
                pothole_times_s_.push_back(at);
        }
        add_drive(PhaseKind::drive, cruise_s, seg.cruise_speed_mps, 0.0, seg.slope_rad, prefix + " cruise",
                  index, seg.disturbed);
        add_drive(PhaseKind::drive, brake_s, end_speed, 0.0, seg.slope_rad, prefix + " brake", index, false);
        if (last) break;
        if (seg.stop_after) {
            add_drive(PhaseKind::stop, veh.stop_s, 0.0, 0.0, seg.slope_rad, prefix + " stop", index, false);
            add_drive(PhaseKind::drive, change_time(veh.turn_speed_mps, veh.max_accel_mps2),
                      veh.turn_speed_mps, 0.0, seg.slope_rad, prefix + " pull away", index, false);
        }
        const double turn_s =
            std::max(1.0, std::abs(seg.turn_after_rad) * veh.turn_radius_m / veh.turn_speed_mps);
        add_drive(PhaseKind::drive, turn_s, veh.turn_speed_mps, seg.turn_after_rad, seg.slope_rad,
                  prefix + " turn", index, false);
    }
    add_drive(PhaseKind::stop, veh.final_stop_s, 0.0, 0.0, slope, "final stop", -1, false);
}

void Motion::buildParked(const SimParams& params, double& t) {
    const ParkedParams& parked = params.parked;
    const VehicleParams& veh = params.vehicle;
    if (!(parked.hold_s > 0.0) || !(parked.maneuver_speed_mps > 0.0) || !(parked.turn_radius_m > 0.0))
        throw std::invalid_argument("parked hold_s, maneuver_speed_mps and turn_radius_m must be > 0");
    const double turn = wrapRadPi(parked.second_heading_rad - parked.first_heading_rad);
    const double v = parked.maneuver_speed_mps;
    Leg leg;
    leg.heading0 = parked.first_heading_rad;
    auto add = [&](PhaseKind kind, double duration, double speed1, double heading_change, const char* name) {
        leg.kind = kind;
        leg.start_s = t;
        leg.duration_s = duration;
        leg.speed1 = speed1;
        leg.heading_change = heading_change;
        addLeg(leg, name, -1, false);
        t += duration;
        leg.speed0 = speed1;
        leg.heading0 += heading_change;
    };
    add(PhaseKind::stop, parked.hold_s, 0.0, 0.0, "parked at first heading");
    add(PhaseKind::drive, std::max(1.0, 2.0 * v / veh.max_accel_mps2), v, 0.0, "pull away");
    add(PhaseKind::drive, std::max(1.0, std::abs(turn) * parked.turn_radius_m / v), v, turn, "turn");
    add(PhaseKind::drive, std::max(1.0, 2.0 * v / veh.max_brake_mps2), 0.0, 0.0, "brake");
    add(PhaseKind::stop, parked.hold_s, 0.0, 0.0, "parked at second heading");
}

Kinematics Motion::evaluateLeg(const Leg& leg, double t_s) const {
    Kinematics k;
    const double u = std::clamp(t_s - leg.start_s, 0.0, leg.duration_s);
    switch (leg.kind) {
        case PhaseKind::hold:
            k.q_nb = leg.q_from;
            k.is_static = true;
            break;
        case PhaseKind::hand_move: {
            const double tau = u / leg.duration_s;
            const Eigen::Vector3d rotation = rotationVectorOf(leg.q_from.conjugate() * leg.q_to);
            k.q_nb = (leg.q_from * quatFromRotationVector(minimumJerk(tau) * rotation)).normalized();
            // Lift and lower: down = -h sin^4(pi tau), which starts and ends with zero acceleration.
            const double w = std::numbers::pi / leg.duration_s;
            const double sn = std::sin(std::numbers::pi * tau);
            const double cs = std::cos(std::numbers::pi * tau);
            k.vel_n.z() = -leg.lift_m * 4.0 * w * sn * sn * sn * cs;
            k.acc_n.z() = -leg.lift_m * 4.0 * w * w * (3.0 * sn * sn * cs * cs - sn * sn * sn * sn);
            break;
        }
        case PhaseKind::stop:
        case PhaseKind::drive: {
            const RaisedCosine profile(u, leg.duration_s);
            const double dv = leg.speed1 - leg.speed0;
            const double speed = leg.speed0 + dv * profile.s;
            const double long_accel = dv * profile.ds;
            double heading = leg.heading0 + leg.heading_change * profile.s;
            double yaw_rate = leg.heading_change * profile.ds;
            if (leg.turn_ramp_s > 0.0) {
                // Rate w reached over the ramp as s(tau) = tau - sin(2 pi tau) / 2 pi, whose
                // integral is tau^2 / 2 + (cos(2 pi tau) - 1) / 4 pi^2; the ramps turn by w ramp / 2
                // each, so w = change / (T - ramp).
                const double ramp = leg.turn_ramp_s;
                const double w = leg.heading_change / (leg.duration_s - ramp);
                auto ramp_rate = [](double tau) { return tau - std::sin(kTwoPi * tau) / kTwoPi; };
                auto ramp_turn = [](double tau) {
                    return 0.5 * tau * tau + (std::cos(kTwoPi * tau) - 1.0) / (kTwoPi * kTwoPi);
                };
                const double left = leg.duration_s - u;
                if (u < ramp) {
                    yaw_rate = w * ramp_rate(u / ramp);
                    heading = leg.heading0 + w * ramp * ramp_turn(u / ramp);
                } else if (left < ramp) {
                    yaw_rate = w * ramp_rate(left / ramp);
                    heading = leg.heading0 + leg.heading_change - w * ramp * ramp_turn(left / ramp);
                } else {
                    yaw_rate = w;
                    heading = leg.heading0 + w * (0.5 * ramp + (u - ramp));
                }
            }
            const double slope = leg.slope0 + (leg.slope1 - leg.slope0) * profile.s;
            const double slope_rate = (leg.slope1 - leg.slope0) * profile.ds;
            const double ch = std::cos(heading), sh = std::sin(heading);
            const double cg = std::cos(slope), sg = std::sin(slope);
            // Reversing, the velocity is against the body's x axis: so are its change and the
            // turn's centripetal term.
            const double sign = leg.reverse ? -1.0 : 1.0;
            const Eigen::Vector3d along = sign * Eigen::Vector3d(ch * cg, sh * cg, -sg);
            k.vel_n = speed * along;
            k.acc_n = long_accel * along + sign * speed * yaw_rate * Eigen::Vector3d(-sh * cg, ch * cg, 0.0) +
                      sign * speed * slope_rate * Eigen::Vector3d(-ch * sg, -sh * sg, -cg);
            // Suspension: the body rolls out of a turn and pitches up when speeding up forward.
            const double lateral_accel = sign * speed * yaw_rate;
            const double roll = -vehicle_.roll_per_lateral_accel * lateral_accel;
            const double pitch = slope + vehicle_.pitch_per_long_accel * sign * long_accel;
            k.q_nb = quatFromEuler(heading, pitch, roll);
            k.is_static = leg.kind == PhaseKind::stop && leg.speed0 == 0.0 && leg.speed1 == 0.0 &&
                          leg.heading_change == 0.0;
            k.in_vehicle = true;
            // Traction: acceleration plus a cruise load that grows with speed (about 0.4 at 16 m/s).
            k.drive_current = long_accel / vehicle_.max_accel_mps2 + 0.025 * speed;
            if (leg.disturbed) {
                constexpr double kZoneFrom = 0.2, kZoneTo = 0.8;
                const double w = (u / leg.duration_s - kZoneFrom) / (kZoneTo - kZoneFrom);
                if (w > 0.0 && w < 1.0) {
                    const double s = std::sin(std::numbers::pi * w);
                    k.disturbance_envelope = s * s;
                }
            }
            break;
        }
    }
    return k;
}

Kinematics Motion::evaluate(double t_s) const {
    t_s = std::clamp(t_s, 0.0, duration_s_);
    // The last leg that starts at or before t.
    const auto after = std::upper_bound(legs_.begin(), legs_.end(), t_s,
                                        [](double t, const Leg& leg) { return t < leg.start_s; });
    const std::size_t index =
        after == legs_.begin() ? 0 : static_cast<std::size_t>(after - legs_.begin()) - 1;
    const Leg& leg = legs_[index];
    Kinematics k = evaluateLeg(leg, t_s);
    k.phase = static_cast<int>(index);
    if (leg.hand_held && (tremor_angle_.count > 0)) {
        k.q_nb = (k.q_nb * quatFromRotationVector(tremor_angle_.value(t_s))).normalized();
        k.extra_acc_b += tremor_accel_.value(t_s);
    }
    if (leg.kind == PhaseKind::drive) {
        const double factor = vibrationFactor(k.vel_n.norm());
        if (factor > 0.0) {
            k.q_nb = (k.q_nb * quatFromRotationVector(factor * road_angle_.value(t_s))).normalized();
            k.extra_acc_b += factor * (road_accel_.value(t_s) + engine_accel_.value(t_s));
        }
        addPothole(t_s, k);
    }
    return k;
}

void Motion::addPothole(double t_s, Kinematics& k) const {
    if (pothole_times_s_.empty()) return;
    const double half = 0.5 * vehicle_.pothole_duration_s;
    const auto next = std::lower_bound(pothole_times_s_.begin(), pothole_times_s_.end(), t_s - half);
    if (next == pothole_times_s_.end() || *next > t_s + half) return;
    const double tau = (t_s - (*next - half)) / vehicle_.pothole_duration_s;   // 0..1 across it
    k.extra_acc_b.z() += vehicle_.pothole_peak_mps2 * std::sin(kTwoPi * tau);  // one way, then back
    const double pitch = vehicle_.pothole_pitch_rad * std::sin(kTwoPi * 0.5 * tau);
    k.q_nb = (k.q_nb * quatFromRotationVector(Eigen::Vector3d(0.0, pitch, 0.0))).normalized();
}

Eigen::Vector3d Motion::disturbanceNed(double t_s, double envelope, double field_intensity) const {
    if (envelope <= 0.0 || disturbance_strength_ <= 0.0) return Eigen::Vector3d::Zero();
    const Eigen::Vector3d direction = (disturbance_direction_ + disturbance_wobble_.value(t_s)).normalized();
    return direction * (disturbance_strength_ * field_intensity * envelope);
}

}  // namespace maghead::sim
