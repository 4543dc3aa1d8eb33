#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "common/imu_sample.hpp"
#include "sim/motion.hpp"
#include "sim/params.hpp"
#include "sim/random.hpp"

namespace maghead::sim {

/// The true state of the motion at one sample (what accuracy is measured against).
struct Truth {
    std::int64_t index = 0;                                    ///< sample number, 0 at the start
    double t_s = 0.0;                                          ///< s since the start
    Eigen::Quaterniond q_nb = Eigen::Quaterniond::Identity();  ///< body (FRD) to NED
    double heading_rad = 0.0;  ///< atan2(C_nb[1,0], C_nb[0,0]), against true north, (-pi, pi]
    double roll_rad = 0.0;
    double pitch_rad = 0.0;
    bool is_static = false;   ///< no motion at all (tremor aside): a hold or a stop
    bool disturbed = false;   ///< a field disturbance acts on the magnetometers now
    bool in_vehicle = false;  ///< the device is in the vehicle (the car's iron acts)
    Eigen::Vector3d omega_b = Eigen::Vector3d::Zero();  ///< rad/s, mean body rate since the last sample
    Eigen::Vector3d specific_force_b = Eigen::Vector3d::Zero();  ///< m/s^2, C_bn (a_n - g_n) + vibration
    Eigen::Vector3d pos_ned_m = Eigen::Vector3d::Zero();         ///< m from the start point
    Eigen::Vector3d vel_ned_mps = Eigen::Vector3d::Zero();
    double latitude_deg = 0.0, longitude_deg = 0.0, altitude_m = 0.0;
    Eigen::Vector3d earth_field_n = Eigen::Vector3d::Zero();  ///< device units, NED, true north
    Eigen::Vector3d disturbance_n = Eigen::Vector3d::Zero();  ///< device units, NED
    int phase = 0;                                            ///< index into Simulator::phases()
};

/// The car's iron as the simulator applies it (CarIronParams, drawn or given), device units,
/// body frame. Zero and identity without --car-iron.
struct CarIron {
    bool enabled = false;
    Eigen::Vector3d hard_iron = Eigen::Vector3d::Zero();
    Eigen::Matrix3d soft_iron = Eigen::Matrix3d::Identity();
    Eigen::Vector3d drive_field = Eigen::Vector3d::Zero();  ///< per unit of drive current
};

/// What one IMU reports at one sample, with its own error truth.
struct ImuOutput {
    ImuSample sample;  ///< sensor frame; mag in device units; has_mag at the magnetometer rate
    std::uint16_t packet_counter = 0;                          ///< as the device sets it (wraps at 65536)
    std::uint32_t sample_time_fine = 0;                        ///< 10 kHz ticks, wraps at kSampleTimeFineWrap
    Eigen::Quaterniond q_ns = Eigen::Quaterniond::Identity();  ///< true sensor-to-NED attitude
    /// The device's own orientation output (its onboard filter): q_ns with the configured error.
    Eigen::Quaterniond device_q_ns = Eigen::Quaterniond::Identity();
    Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();   ///< rad/s, sensor frame, now
    Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();  ///< m/s^2, sensor frame, now
    Eigen::Vector3d hard_iron = Eigen::Vector3d::Zero();   ///< device units, sensor frame
    Eigen::Matrix3d soft_iron = Eigen::Matrix3d::Identity();
};

/// The GNSS solution the MTi-G710 reports at 4 Hz during drives.
struct GnssOutput {
    bool valid = false;  ///< a fix is reported at this sample
    double latitude_deg = 0.0, longitude_deg = 0.0, altitude_m = 0.0;
    Eigen::Vector3d vel_ned_mps = Eigen::Vector3d::Zero();
};

/// One sample of everything: truth, each IMU's output, and the GNSS fix if one is due.
struct Frame {
    Truth truth;
    ImuOutput imu[2];
    int imu_count = 1;
    GnssOutput gnss;
};

/// The simulator: a deterministic (for a seed) sequence of frames at the inertial rate.
///
///     maghead::sim::SimParams params;            // defaults: vehicle drive, 100 Hz, seed 1
///     params.scenario = maghead::sim::Scenario::calibration;
///     maghead::sim::Simulator sim(params);
///     maghead::sim::Frame frame;
///     while (sim.next(frame)) filter.update(frame.imu[0].sample);  // compare with frame.truth
///
/// Sample conventions (as an MTi's strapdown integration reports them): the gyro of sample k is
/// the mean rate over (t_{k-1}, t_k], so q_ns(k) = q_ns(k-1) * exp(gyr_k * dt) exactly when the
/// sensor is ideal; the accelerometer and magnetometer are sampled at t_k.
/// next() allocates nothing.
class Simulator {
public:
    explicit Simulator(const SimParams& params);  ///< throws std::invalid_argument on bad params

    const SimParams& params() const { return params_; }
    const std::vector<Phase>& phases() const { return motion_.phases(); }
    double duration_s() const { return motion_.duration_s(); }
    std::int64_t sampleCount() const { return sample_count_; }
    double samplePeriod() const { return 1.0 / params_.rate_hz; }
    int imuCount() const { return params_.imuCount(); }
    /// The Earth's field the magnetometers see (as configured, or from the WMM), intensity in nT.
    const GeomagneticReference& earthField_nT() const { return earth_field_nT_; }
    /// The same field in device units, NED against true north.
    Eigen::Vector3d earthFieldNed() const { return earth_field_n_; }
    const CarIron& carIron() const { return car_iron_; }

    /// The next frame; false (frame untouched) once the scenario has ended.
    bool next(Frame& frame);

    /// Calibration with `follow` (a person doing as told): from the next sample on, the device is
    /// turned so that sensor axis `up_axis` points up, then held (Motion::takePose). Returns the
    /// time at which that hold starts.
    double takePose(const Eigen::Vector3d& up_axis);
    /// Calibration with `follow`: the scenario ends with the next sample (or the turn under way).
    void endFollow();

private:
    void countSamples();

    struct ImuState {
        ImuErrorParams params;
        Eigen::Quaterniond q_bs;
        Eigen::Vector3d gyro_bias0, accel_bias0;          // initial biases
        Eigen::Vector3d gyro_bias_walk, accel_bias_walk;  // in-run parts (Gauss-Markov)
        Eigen::Vector3d hard_iron_units;
        Eigen::Quaterniond previous_q_ns;
        Rng gyro_rng, accel_rng, mag_rng;
        Eigen::Vector3d orientation_error;  // roll, pitch, yaw error of the device's own filter
        Rng orientation_rng;
    };

    SimParams params_;
    Motion motion_;
    std::int64_t sample_count_ = 0;
    std::int64_t index_ = 0;
    GeomagneticReference earth_field_nT_;
    Eigen::Vector3d earth_field_n_;
    Eigen::Quaterniond previous_q_nb_;
    Eigen::Vector3d pos_ned_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d previous_vel_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d previous_acc_ = Eigen::Vector3d::Zero();
    std::vector<ImuState> imus_;
    Rng gnss_rng_;
    CarIron car_iron_;
};

}  // namespace maghead::sim
