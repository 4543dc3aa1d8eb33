#pragma once

#include <Eigen/Core>
#include <limits>

#include "common/imu_sample.hpp"
#include "estimation/rotation.hpp"

namespace maghead::estimation {

/// Stage 1: the hard-iron Kalman filter (error-state EKF), run while the device is held static
/// in a few poses (the paper's three axes up in turn; any set of poses whose gravity directions
/// span 3-D works). Everything is in the SENSOR frame s: the hard iron belongs to the sensor.
///
/// Nominal state: q_g = the gyro-integrated attitude (sensor to a level frame, NED-like), q_c =
/// the correction rotation estimated by the filter (attitude = q_c * q_g), gyro bias b_g (rad/s),
/// accel bias b_a (m/s^2), hard iron b_hi (mag units, sensor frame), and the Earth field m_g (mag
/// units) as seen in the frame of q_g.
/// Error state x (15): [phi(0..2), db_g(3..5), db_a(6..8), db_hi(9..11), dm_g(12..14)], with the
/// attitude error on the left, in n: C_true = exp([phi x]) C_c C_g.
///
/// Beyond the paper's 12 states, the field is a state, and it lives in the gyro frame:
/// - At rest, heading is unobservable except through the field, so a filter that fixes the field
///   to the reference must start from a heading that may be 90 deg off (the raw heading is as
///   wrong as the hard iron is large), and its linearisation then biases the hard iron. With the
///   field estimated, the filter's heading is a gauge fixed at the start (the heading part of phi
///   starts with a tiny variance) and alpha = atan2(m_n.y, m_n.x) is its offset from magnetic
///   north, known at the end.
/// - In the frame of q_g (which moves only with the gyro) the magnetometer model
///   m~ = C_g^T m_g + b_hi is exactly linear: the tilt corrections the accelerometer makes along
///   the way (the accel bias is learnt only across poses) do not enter it. Evaluating the field
///   Jacobian at a tilt that is later corrected biased the hard iron by ~0.3 % of the field.
/// - It yields the field's intensity and dip in device units: the unit scale against any
///   reference, and the reference for stage 2 (the field where the vehicle is, as measured).
///
/// Models (dt from the device clock):
///   propagation  q_g <- q_g * exp((w~ - b_g) dt);
///                phi_dot = -C db_g + n_g;  m_g_dot = [m_g x] C_g db_g - [m_g x] C_c^T n_g
///                (the gyro frame drifts with the bias error, so the field in it turns);
///                b_g, b_a: random walks; b_hi constant.
///   at rest only (the caller's detector says so):
///   zero rate    z = w~ - b_g                          = db_g + n               (H: I at 3)
///   accel        z = f~ - b_a - C^T (-g_n)             = C^T [(-g_n) x] phi + db_a + n
///   magnetometer z = m~ - b_hi - C_g^T m_g             = db_hi + C_g^T dm_g + n
/// g_n = [0, 0, g], C = C_c C_g. After each update the correction is folded in (q_c <- [1, phi/2]
/// * q_c, normalised; the rest added) and P is reset consistently (G = I + 1/2 [phi x]).
/// Optional prior: a known vertical field component F sin(I) (reference_vertical) observes the
/// vertical axis' hard iron in a single pose, as in the paper; without it, poses spanning 3-D are
/// needed (three poses: the paper's procedure). P reports which axis still lacks information.
struct HardIronFilterParams {
    double gravity = 9.81;                 ///< m/s^2. Default 9.81
    double gyr_noise_density = 1.75e-4;    ///< rad/s/sqrt(Hz), attitude random walk. Default 1.75e-4 (0.01 deg/s/sqrt(Hz), MTi-G710)
    double gyr_bias_walk = 2e-6;           ///< rad/s/sqrt(s), gyro bias random walk. Default 2e-6
    double acc_bias_walk = 1e-5;           ///< m/s^2/sqrt(s), accel bias random walk. Default 1e-5
    double gyr_rest_std = 0.003;           ///< rad/s, zero-rate observation std per sample. Default 0.003
    double acc_rest_std = 0.03;            ///< m/s^2, accel observation std per sample (noise + tremor). Default 0.03
    double mag_noise_rel = 0.004;          ///< magnetometer std per sample, fraction of the field. Default 0.004
    double initial_tilt_std = 0.05;        ///< rad, tilt after levelling on one sample. Default 0.05
    double initial_heading_std = 1e-4;     ///< rad, the gauge (see above). Default 1e-4
    double initial_gyr_bias_std = 0.01;    ///< rad/s. Default 0.01 (MTi-G710 initial bias 0.2 deg/s)
    double initial_acc_bias_std = 0.1;     ///< m/s^2. Default 0.1 (MTi-G710 initial bias 0.05)
    double initial_hard_iron_rel = 2.0;    ///< std of b_hi, fraction of the field. Default 2
    double initial_field_rel = 2.0;        ///< std of m_n, fraction of the field. Default 2
    double nominal_field = 0.0;            ///< mag units, the field's size for the relative figures; <= 0: |first m~|. Default 0
    double max_dt = 0.1;                   ///< s, longer steps are clamped (a gap). Default 0.1
    /// Known vertical field F sin(I) in mag units (positive down); NaN: unknown. Default NaN
    double reference_vertical = std::numeric_limits<double>::quiet_NaN();
    double reference_vertical_std = 0.0;   ///< mag units, its uncertainty; <= 0: 2 % of it. Default 0
};

class HardIronFilter {
public:
    static constexpr int kStates = 15;
    using StateVector = Eigen::Matrix<double, kStates, 1>;
    using Covariance = Eigen::Matrix<double, kStates, kStates>;

    struct State {
        bool initialized = false;
        Quat q_gyro = Quat::Identity();   ///< gyro-integrated attitude, sensor to level frame
        Quat q_corr = Quat::Identity();   ///< the filter's correction: attitude = q_corr * q_gyro
        Vec3 gyr_bias = Vec3::Zero();     ///< rad/s
        Vec3 acc_bias = Vec3::Zero();     ///< m/s^2
        Vec3 hard_iron = Vec3::Zero();    ///< mag units, sensor frame
        Vec3 field_g = Vec3::Zero();      ///< mag units, the Earth field in the frame of q_gyro
        Covariance P = Covariance::Zero();
        double field_scale = 1.0;         ///< mag units, the nominal field size
        std::int64_t last_time_us = 0;
    };

    explicit HardIronFilter(const HardIronFilterParams& params = {});

    /// One sample (sensor frame, uncorrected). `at_rest`: the detector's verdict for it.
    /// Propagates with the gyro; updates only at rest. The first sample at rest with accel and
    /// magnetometer initialises the filter; samples before that are ignored.
    void update(const ImuSample& sample, bool at_rest);

    bool initialized() const { return state_.initialized; }
    Vec3 hardIron() const { return state_.hard_iron; }
    Vec3 hardIronStd() const;
    Vec3 gyrBias() const { return state_.gyr_bias; }
    Vec3 gyrBiasStd() const;
    Vec3 accBias() const { return state_.acc_bias; }
    Vec3 accBiasStd() const;
    /// The Earth field in the filter's frame, and its intensity and dip (positive down), learned.
    Vec3 fieldInFilterFrame() const { return state_.q_corr * state_.field_g; }
    double fieldIntensity() const { return state_.field_g.norm(); }
    double fieldIntensityStd() const;
    double inclination() const;
    /// The heading of the filter's frame against magnetic north (rad): alpha.
    double frameHeadingOffset() const;
    /// Attitude q_ns in the filter's level frame, and against magnetic north (rotated by -alpha).
    Quat attitude() const { return (state_.q_corr * state_.q_gyro).normalized(); }
    Quat attitudeMagnetic() const;
    /// The sensor axis (0 x, 1 y, 2 z) whose hard iron is the least known: the axis to hold up next.
    int weakestAxis() const;
    /// The field's size used for the relative figures (mag units).
    double fieldScale() const { return state_.field_scale; }

    const State& state() const { return state_; }
    void setState(const State& state) { state_ = state; }
    void reset();
    const HardIronFilterParams& params() const { return params_; }

    // Exposed for the Jacobian tests: the observation functions and their Jacobians at the
    // current state (h: predicted measurement; H: d h / d error state).
    Vec3 predictAcc() const;
    Vec3 predictMag() const;
    Eigen::Matrix<double, 3, kStates> accJacobian() const;
    Eigen::Matrix<double, 3, kStates> magJacobian() const;
    /// The nominal state moved by an error-state vector (the definition the Jacobians refer to).
    State injected(const StateVector& dx) const;

private:
    void initialize(const ImuSample& sample);
    void propagate(const Vec3& gyr, double dt);
    template <int M>
    void applyUpdate(const Eigen::Matrix<double, M, kStates>& H,
                     const Eigen::Matrix<double, M, M>& R,
                     const Eigen::Matrix<double, M, 1>& z);

    HardIronFilterParams params_;
    State state_;
};

}  // namespace maghead::estimation
