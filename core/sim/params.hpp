#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/angles.hpp"
#include "geomag/reference.hpp"

namespace maghead::sim {

/// Standard gravity, m/s^2: the simulated local gravity unless SimParams says otherwise.
constexpr double kStandardGravity = 9.80665;
/// One micro-g in m/s^2 (the accelerometer figures of the data sheet are in ug).
constexpr double kMicroG = 1e-6 * kStandardGravity;

/// What the motion is. `two_imu` is the vehicle motion seen by two IMUs mounted in parallel.
/// `car_park` is the vehicle drive after circles in a car park (VehicleParams::circles_each_way).
enum class Scenario { calibration, vehicle, parked, two_imu, car_park };

/// "calibration", "vehicle", "parked", "two-imu", "car-park"; parseScenario throws
/// std::invalid_argument.
std::string_view scenarioName(Scenario scenario);
Scenario parseScenario(std::string_view name);

/// The errors of one IMU (sensor frame s: the Xsens housing, x forward, y left, z up when flat).
/// Defaults: the MTi-G710 data sheet (the Xsens MTi family reference and the MTi-G710 data sheet).
struct ImuErrorParams {
    // Gyroscope.
    double gyro_noise_density = degToRad(0.01);              ///< rad/s/sqrt(Hz). Default 0.01 deg/s/sqrt(Hz)
    double gyro_bias_instability = degToRad(10.0) / 3600.0;  ///< rad/s, std of the in-run bias walk. 10 deg/h
    double gyro_bias_correlation_s = 100.0;                  ///< s, time constant of that (Gauss-Markov) walk
    double gyro_initial_bias_max = degToRad(0.2);      ///< rad/s; each axis drawn uniform in +-max. 0.2 deg/s
    std::optional<Eigen::Vector3d> gyro_initial_bias;  ///< rad/s; set it to fix the bias instead of drawing
    // Accelerometer.
    double accel_noise_density = 60.0 * kMicroG;        ///< m/s^2/sqrt(Hz). Default 60 ug/sqrt(Hz)
    double accel_bias_instability = 15.0 * kMicroG;     ///< m/s^2, std of the in-run bias walk. 15 ug
    double accel_bias_correlation_s = 100.0;            ///< s
    double accel_initial_bias_max = 0.05;               ///< m/s^2; each axis uniform in +-max. 0.05 m/s^2
    std::optional<Eigen::Vector3d> accel_initial_bias;  ///< m/s^2; set it to fix the bias
    // Magnetometer: m~ = soft_iron * C_sn m_n + hard_iron + noise, in nT before the unit scale.
    double mag_noise_nT = 50.0;                                ///< nT RMS per axis and sample. 0.5 mG = 50 nT
    Eigen::Vector3d hard_iron_nT{18000.0, -14000.0, 26000.0};  ///< nT, sensor frame; |b| ~ 0.65 F
    Eigen::Matrix3d soft_iron = Eigen::Matrix3d::Identity();   ///< dimensionless, sensor frame
    // Mounting.
    Eigen::Matrix3d R_bs = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();  ///< maps s to body (FRD)

    /// A perfect sensor: no noise, no bias, no hard or soft iron (mounting stays the default).
    static ImuErrorParams ideal();
    /// The defaults of the second IMU of the paper's two-IMU setup: same model, another hard iron.
    static ImuErrorParams secondImuDefaults();
};

/// The error of the device's own orientation output (its onboard filter), as Gauss-Markov
/// processes on roll, pitch and yaw. Defaults: XKF3 yaw 0.8 deg RMS, roll/pitch about 0.2 deg.
struct DeviceOrientationErrorParams {
    double roll_pitch_std_rad = degToRad(0.2);
    double yaw_std_rad = degToRad(0.8);
    double correlation_s = 60.0;
};

/// The `calibration` motion: the paper's procedure, static with each axis up in turn.
struct CalibrationParams {
    double hold_s = 120.0;  ///< s, each static hold (the paper: 2 min)
    double move_s = 8.0;    ///< s, each move by hand between holds
    double lift_m = 0.15;   ///< m, how far the hand lifts the device during a move (and back)
    /// Sensor axes (sensor frame, need not be unit) that point up in each hold, in order.
    /// Default: x, y, z up (the paper). Any set whose directions span 3-D observes the hard iron.
    std::vector<Eigen::Vector3d> up_axes{Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                         Eigen::Vector3d::UnitZ()};
    /// If > 0, the holds are this many arbitrary static poses drawn from the seed instead.
    int random_pose_count = 0;
    /// A person who does as told: hold up_axes[0] up, then each pose Simulator::takePose() names
    /// (moving there in move_s), each held until the next is named or for hold_s at most.
    bool follow = false;
    /// Hand tremor during holds and moves: angular amplitude (rad) and displacement (m), each
    /// a sum of 4-12 Hz sines. 0 = a perfectly still fixture. `withTremor()` gives typical values.
    double tremor_rad = 0.0;
    double tremor_m = 0.0;
    void withTremor() {
        tremor_rad = degToRad(0.05);
        tremor_m = 5e-5;
    }
};

/// One straight segment of a drive and what follows it.
struct DriveSegment {
    double length_m = 400.0;                 ///< m, from the end of the previous turn to the next turn
    double cruise_speed_mps = 13.0;          ///< m/s
    double turn_after_rad = degToRad(90.0);  ///< rad, heading change after it (+ = to the right)
    bool stop_after = false;                 ///< a full stop at the end of the segment, before the turn
    bool disturbed = false;                  ///< passes high-voltage lines: a time-varying field disturbance
    double slope_rad = 0.0;                  ///< rad, road grade (+ = uphill), reached smoothly
};

/// The `vehicle` (and `two_imu`) motion: a drive like the paper's.
struct VehicleParams {
    /// The route. Empty = eight segments drawn from the seed (250-500 m, 36-60 km/h, turns of
    /// 60-120 deg either way, stops after segments 3 and 6, disturbances on segments 1 and 5).
    std::vector<DriveSegment> segments;
    bool slopes = false;                   ///< with drawn segments: grades of up to +-max_slope_rad
    double max_slope_rad = degToRad(3.0);  ///< rad, the steepest drawn grade. Default 3 deg (5 %)
    double initial_heading_rad = degToRad(30.0);
    double initial_stop_s = 30.0;                   ///< s, parked before the drive
    double stop_s = 20.0;                           ///< s, each stop during the drive
    double final_stop_s = 30.0;                     ///< s, parked after it
    double max_accel_mps2 = 1.5;                    ///< m/s^2, peak acceleration when speeding up
    double max_brake_mps2 = 2.0;                    ///< m/s^2, peak deceleration
    double turn_speed_mps = 5.0;                    ///< m/s, speed through turns
    double turn_radius_m = 20.0;                    ///< m, mean radius of turns
    double roll_per_lateral_accel = degToRad(0.5);  ///< rad per m/s^2 (suspension)
    double pitch_per_long_accel = degToRad(0.25);   ///< rad per m/s^2 (squat and dive)
    // Vibration while moving (scaled by speed, full from 3 m/s): random-phase sines.
    double road_vibration_rad = degToRad(0.05);  ///< rad, angular amplitude, 1-15 Hz
    double road_vibration_mps2 = 0.3;            ///< m/s^2, mostly vertical, 1-15 Hz
    double engine_vibration_mps2 = 0.1;          ///< m/s^2, all axes, 25-40 Hz
    // Potholes on the cruise legs: a full sine of vertical specific force (down, then up) and a
    // half sine of pitch, every pothole_spacing_m of cruise.
    double pothole_spacing_m = 0.0;            ///< m; 0: none. Default 0
    double pothole_peak_mps2 = 3.0 * 9.80665;  ///< m/s^2, peak vertical shock. Default 3 g
    double pothole_duration_s = 0.1;           ///< s
    double pothole_pitch_rad = degToRad(1.0);  ///< rad, peak pitch of the body over it
    /// A hard drive: braking and acceleration up to 0.8 g, grades up to 15 %, a 3 g pothole every
    /// 100 m of cruise.
    void withHarshDriving() {
        max_accel_mps2 = max_brake_mps2 = 0.8 * 9.80665;
        slopes = true;
        max_slope_rad = std::atan(0.15);
        pothole_spacing_m = 100.0;
    }
    // Disturbance near power lines, in the middle 60 % of the cruise of a disturbed segment.
    double disturbance_strength = 0.25;  ///< peak |disturbance| as a fraction of the Earth's field
    bool with_calibration = false;       ///< the calibration holds first, then mount and drive
    double mount_s = 20.0;               ///< s, the move from the last hold into the vehicle
    // Circles before the drive (the car_park scenario sets circles_each_way = 2): that many full
    // circles to the left, then as many to the right, then a stop, then the route.
    int circles_each_way = 0;
    double circle_radius_m = 8.0;   ///< m
    double circle_speed_mps = 3.0;  ///< m/s
    double circles_stop_s = 10.0;   ///< s, the stop after the circles
    // Reversing out of the parking space first, after the initial stop: backing out while
    // turning by reverse_turn_rad, reverse_s straight at reverse_speed_mps, a brake and a stop.
    // The car moves against its x axis; the IMU feels it so (maghead-sim --reverse-first-s).
    double reverse_s = 0.0;                    ///< s of straight reversing; 0: none. Default 0
    double reverse_speed_mps = 5.0;            ///< m/s: above the GNSS course's speed. Default 5
    double reverse_turn_rad = degToRad(90.0);  ///< rad, turned while backing out. Default 90 deg
    double reverse_stop_s = 3.0;               ///< s, the stop before driving forward. Default 3
};

/// The car's own iron (`--car-iron`): fixed in the vehicle (body frame), present only while the
/// device is in the vehicle (stops and drives, not the calibration holds and hand moves). The
/// field at the sensor is soft_iron * C_bn m_n + hard_iron + drive_field * current, before the
/// sensor's own soft and hard iron. Empty fields are drawn from the seed.
struct CarIronParams {
    bool enabled = false;
    /// Fraction of the field, body frame. Drawn: a random direction, |b| uniform in 0.05..0.2.
    std::optional<Eigen::Vector3d> hard_iron_rel;
    /// Dimensionless, body frame. Drawn: symmetric, its largest deviation from identity uniform
    /// in 0..0.1 (a rotation part would be a mounting misalignment, not iron).
    std::optional<Eigen::Matrix3d> soft_iron;
    /// Fraction of the field per unit of drive current, body frame. Drawn: random direction,
    /// |d| = drive_field_rel.
    std::optional<Eigen::Vector3d> drive_field_rel;
    double drive_field_rel_norm = 0.005;  ///< |d| when drawn. Default 0.005 (0.5 % of F at full current)
};

/// The `parked` motion: the vehicle static at two headings (the paper's static test).
struct ParkedParams {
    double first_heading_rad = degToRad(35.0);
    double second_heading_rad = degToRad(125.0);
    double hold_s = 120.0;  ///< s, at each heading
    double maneuver_speed_mps = 3.0;
    double turn_radius_m = 8.0;
};

/// Everything the simulator needs. Every field has a default: `Simulator sim{SimParams{}}` is
/// a 100 Hz vehicle drive near Harbin with seed 1.
struct SimParams {
    Scenario scenario = Scenario::vehicle;
    std::uint64_t seed = 1;
    int rate_hz = 100;      ///< inertial output rate; must divide 10000 (the 10 kHz clock), <= 400
    int mag_rate_hz = 100;  ///< magnetometer rate, <= 100 and dividing rate_hz
    int gnss_rate_hz = 4;   ///< LatLon and velocity (drives only)

    // Where and when.
    double latitude_deg = 45.75;  ///< the paper's site, Harbin
    double longitude_deg = 126.63;
    double altitude_m = 150.0;     ///< above the WGS84 ellipsoid
    double decimal_year = 2026.0;  ///< for the field model (WMM2025: 2025.0 to 2030.0)
    double gravity_mps2 = kStandardGravity;
    /// The Earth's field (intensity in nT). Empty (the default): the World Magnetic Model 2025
    /// at the place and date above; at the defaults F 55,559 nT, I 63.59 deg, D -11.34 deg.
    std::optional<GeomagneticReference> earth_field_nT;
    /// One Xsens arbitrary unit of the magnetometer, in nT. Default 50,000 nT: a factory
    /// normalisation that is not the local field, as on a real device.
    double mag_unit_nT = 50000.0;

    /// The IMUs: imu[0] always, imu[1] for `two_imu`.
    ImuErrorParams imu[2] = {ImuErrorParams{}, ImuErrorParams::secondImuDefaults()};
    DeviceOrientationErrorParams device_orientation;
    double gnss_position_noise_m = 0.5;  ///< m, horizontal, per fix
    double gnss_velocity_noise_mps = 0.05;

    CalibrationParams calibration;
    VehicleParams vehicle;
    CarIronParams car_iron;
    ParkedParams parked;

    // The device's counters at the first sample (set them near the top to test wraparound).
    std::uint16_t first_packet_counter = 0;
    std::uint32_t first_sample_time_fine = 0;  ///< 10 kHz ticks; wraps at kSampleTimeFineWrap

    int imuCount() const { return scenario == Scenario::two_imu ? 2 : 1; }
};

/// SampleTimeFine of the MTi 100-series wraps after one day of 10 kHz ticks.
constexpr std::uint32_t kSampleTimeFineWrap = 864000000U;
constexpr int kSampleTimeFineHz = 10000;

}  // namespace maghead::sim
