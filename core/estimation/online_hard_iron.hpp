#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

#include "common/imu_sample.hpp"
#include "estimation/kalman.hpp"
#include "estimation/rotation.hpp"

namespace maghead::estimation {

/// Online hard-iron estimation while the sensor moves (issue 6): no separate procedure.
/// Everything is in the SENSOR frame s.
///
/// Idea: m~ = h + b_hi + n, where h is the Earth field seen in the sensor frame and b_hi the
/// hard iron. When the sensor turns, h turns the other way (h_dot = -w x h, w from the gyro)
/// while b_hi stays put, so the gyro tells the two apart; at rest nothing separates them, but
/// rests between moves keep what the moves taught, as in stage 1 (h is held still at rest, and
/// poses linked by gyro-tracked moves observe b_hi once they span 3-D).
///
/// State x (9): [h (0..2) mag units, b_hi (3..5) mag units, b_g (6..8) rad/s gyro bias].
/// Propagation (dt from the device clock):
///   h <- exp(-[(w~ - b_g) dt] x) h       (at rest: w := b_g, h held, as stage 1 holds its frame)
///   F_h,bg = [h x] dt;  Q_h = (gyr_noise^2 dt + (gyr_scale |w dt|)^2) |h|^2 (I - u u^T)
///            + (field_walk F)^2 dt I     (the room's field changes as the sensor translates)
///   b_hi: constant (a tiny random walk keeps P honest); b_g: random walk.
/// Observations: magnetometer z = m~ - h - b_hi (H = [I I 0], linear; its variance grows with
/// the rate, as a timing error between magnetometer and gyro does), zero rate at rest
/// z = w~ - b_g. The Kalman filter is exact for h and b_hi (linear); only b_g enters by a
/// first-order Jacobian.
///
/// Disturbances not fixed to the sensor (a magnet in the room): a uniform world-fixed field
/// turns with the Earth's and goes into h by construction; a field that varies as the sensor
/// passes by makes innovations that fit neither, and the NIS gate rejects them (robust: b_hi
/// converges with a small P and its gain falls, so what passes the gate moves h, not b_hi).
/// A hard iron that changes (a magnet attached or removed) makes most samples fail the gate:
/// when the rejected fraction (time-averaged) stays high, the filter re-acquires: b_hi and h
/// get their initial uncertainty back (m~ = h + b_hi kept exact), and the next rotations decide.
///
/// Cost: the updates run at most every update_interval_s (the gyro still turns h on every
/// sample; the covariance's propagation is composed in between and applied at the update).
///
/// converged(): hard-iron std below converged_std_rel F on every axis (3-D rotation coverage),
/// the innovations consistent with the model (mean NIS over the last residual_window_s below
/// residual_nis), the rejected fraction low, all three for settle_s (the first fast turn makes
/// the std small before the estimate has settled). quality() says which condition is missing.
struct OnlineHardIronParams {
    double gyr_noise_density = 1.75e-4;  ///< rad/s/sqrt(Hz). Default 1.75e-4 (MTi-G710)
    double gyr_scale_error = 0.01;  ///< fraction of each rotation step (scale, misalignment). Default 0.01
    double gyr_bias_walk = 2e-5;    ///< rad/s/sqrt(s). Default 2e-5
    /// Let the magnetometer move the gyro bias (else only the zero-rate update at rest does, and
    /// the magnetometer update treats the bias as a consider state: its uncertainty counts).
    /// In fast turns the bias absorbs gyro scale and timing errors. Default true
    bool gyr_bias_from_mag = true;
    double initial_gyr_bias_std = 0.01;  ///< rad/s. Default 0.01
    double gyr_rest_std = 0.003;         ///< rad/s, zero-rate observation at rest. Default 0.003
    double mag_noise_rel = 0.02;         ///< magnetometer std per sample, fraction of F. Default 0.02
    /// s: the magnetometer's timing against the gyro (sampling lag, its own filter). A rotation
    /// at w makes an error of about lag |w| F, added to its noise. Default 0.005 (BROAD's
    /// magnetometer repeats about 30 % of its samples at 286 Hz)
    double mag_lag_s = 0.005;
    double field_walk_rel = 0.02;      ///< world-field change, fraction of F per sqrt(s). Default 0.02
    double hard_iron_walk_rel = 1e-4;  ///< fraction of F per sqrt(s). Default 1e-4
    double initial_hard_iron_rel =
        2.0;                  ///< std of b_hi at start and re-acquisition, fraction of F. Default 2
    double gate_nis = 16.27;  ///< chi2(3) at 0.999: above it a sample is rejected. Default 16.27
    double reject_time_constant_s = 1.0;  ///< s, averaging of the rejected fraction. Default 1
    double reacquire_fraction = 0.7;      ///< rejected fraction that triggers re-acquisition. Default 0.7
    double converged_std_rel = 0.02;      ///< max hard-iron std, fraction of F. Default 0.02
    double residual_window_s = 2.0;       ///< s, time constant of the residual averages. Default 2
    /// Max mean NIS of the accepted samples (3 when the model holds; the innovation against its
    /// own expected size, so a fast turn with its timing error is not called inconsistent). Default 4
    double residual_nis = 4.0;
    double settle_s = 2.0;  ///< s the other conditions must hold before converged(). Default 2
    double converged_reject_fraction = 0.2;  ///< max rejected fraction. Default 0.2
    double nominal_field = 0.0;  ///< mag units, F for the relative figures; <= 0: |first m~|. Default 0
    double max_dt = 0.1;         ///< s, longer steps are clamped (a gap). Default 0.1
    /// s, the shortest time between two updates (the magnetometer's, and at rest the zero-rate
    /// one): the filter's cost is its updates, and at 285 Hz most samples say what their
    /// neighbours said. Between updates every gyro sample still turns h (the mean stays exact);
    /// the covariance's propagation is composed (F's h rows: a 3x3 rotation and the 3x3 Jacobian
    /// to b_g) and applied at the next update; the gyro samples at rest are averaged into one
    /// zero-rate observation (R / n). 0: every sample updates. Default 0.02 (at most 50 Hz)
    double update_interval_s = 0.02;
};

/// Why the estimate is or is not to be used.
enum class OnlineHardIronQuality : std::uint8_t {
    kConverged = 0,
    kNotInitialized = 1,  ///< no magnetometer sample yet
    kLowCoverage = 2,     ///< not enough rotation in 3-D yet (some axis' std too large)
    kHighResidual = 3,    ///< the innovations are larger than the model allows
    kDisturbed = 4,       ///< many samples rejected recently
    kSettling = 5,        ///< all conditions met for less than settle_s
};
const char* toString(OnlineHardIronQuality quality);

class OnlineHardIron {
public:
    static constexpr int kStates = 9;
    using StateVector = Eigen::Matrix<double, kStates, 1>;
    using Covariance = Eigen::Matrix<double, kStates, kStates>;

    struct State {
        bool initialized = false;
        Vec3 field_s = Vec3::Zero();    ///< h, mag units, sensor frame
        Vec3 hard_iron = Vec3::Zero();  ///< mag units, sensor frame
        Vec3 gyr_bias = Vec3::Zero();   ///< rad/s
        Covariance P = Covariance::Zero();
        double field_scale = 1.0;      ///< mag units
        double reject_fraction = 0.0;  ///< time-averaged share of rejected magnetometer samples
        double residual_ms = 0.0;      ///< time-averaged squared innovation norm, mag units^2
        double mean_nis = 0.0;         ///< time-averaged NIS of the accepted samples
        double settled_time = 0.0;     ///< s the conditions of converged() have held
        int reacquisitions = 0;
        double time_since_mag = 0.0;  ///< s since the last magnetometer update
        std::int64_t last_time_us = 0;
        // Propagation not yet applied to P or to field_s (both as of the last update, see
        // update_interval_s): h_now = C h_then with C the rotation of pending_rotation, and
        // d h_now / d b_g = -[h_now x] C S with S = sum over the steps k of C_k^T dt, C_k the
        // rotation after step k; S comes from the quaternions' dt-weighted second moments (a
        // rotation matrix is linear in q q^T), so no matrix is formed per step.
        Quat pending_rotation = Quat::Identity();
        /// sum dt q_k q_k^T, over q_k's coefficients (x y z w)
        Eigen::Matrix4d pending_moments = Eigen::Matrix4d::Zero();
        double pending_turn_time = 0.0;  ///< sum dt over the turning steps
        double pending_angle_var = 0.0;  ///< rad^2, gyro noise accumulated (turns h across itself)
        double pending_dt = 0.0;         ///< s of random walks not yet added
        bool pending_turn = false;       ///< a rotation is pending (else F = I)
        ObservationBatch<3> rest_gyr;    ///< rad/s, gyro samples at rest since the last update
    };

    explicit OnlineHardIron(const OnlineHardIronParams& params = {});

    /// One sample (sensor frame, raw). `at_rest`: the detector's verdict (false if unknown).
    void update(const ImuSample& sample, bool at_rest);

    bool initialized() const { return state_.initialized; }
    Vec3 hardIron() const { return state_.hard_iron; }
    Vec3 hardIronStd() const { return state_.P.block<3, 3>(3, 3).diagonal().cwiseSqrt(); }
    /// hardIronStd().maxCoeff() with one square root (read on every sample).
    double maxHardIronStd() const { return std::sqrt(state_.P.block<3, 3>(3, 3).diagonal().maxCoeff()); }
    Eigen::Matrix3d hardIronCovariance() const { return state_.P.block<3, 3>(3, 3); }
    /// The Earth field as the sensor sees it now (h), its intensity and that intensity's std.
    Vec3 fieldInSensorFrame() const { return state_.pending_rotation * state_.field_s; }
    double fieldIntensity() const { return state_.field_s.norm(); }
    double fieldIntensityStd() const;
    Vec3 gyrBias() const { return state_.gyr_bias; }
    /// RMS of the recent innovations (mag units) and the recent rejected fraction.
    double residualRms() const;
    double meanNis() const { return state_.mean_nis; }
    double rejectFraction() const { return state_.reject_fraction; }
    int reacquisitions() const { return state_.reacquisitions; }
    bool lastRejected() const { return last_rejected_; }
    /// The last update() ran a magnetometer update (the estimate and quality can only change then).
    bool updated() const { return updated_; }
    double lastNis() const { return last_nis_; }
    double fieldScale() const { return state_.field_scale; }

    /// Read on every sample; it can change only where the state does, so it is kept from there.
    OnlineHardIronQuality quality() const { return quality_; }
    bool converged() const { return quality_ == OnlineHardIronQuality::kConverged; }

    const State& state() const { return state_; }
    /// The state with the pending propagation applied: h and P as of now, what the next update
    /// starts from.
    State propagated() const;
    void setState(const State& state) {
        state_ = state;
        quality_ = judgedQuality();
    }
    void reset();
    const OnlineHardIronParams& params() const { return params_; }

private:
    void initialize(const Vec3& mag);
    void reacquire(const Vec3& mag);
    void propagate(const Vec3& gyr, bool at_rest, double dt);
    void applyPropagation(State& s) const;  // the pending propagation into h and P
    void restUpdate();                      // the zero-rate observation from the pending rest samples
    void magUpdate(const Vec3& mag, double dt);
    OnlineHardIronQuality conditions() const;     // quality() without the settling time
    OnlineHardIronQuality judgedQuality() const;  // quality() from the state as it stands

    Vec3 last_rate_ = Vec3::Zero();  // rad/s, bias-corrected, of the last gyro sample

    OnlineHardIronParams params_;
    State state_;
    OnlineHardIronQuality quality_ = OnlineHardIronQuality::kNotInitialized;
    bool last_rejected_ = false;
    bool updated_ = false;
    double last_nis_ = 0.0;
};

}  // namespace maghead::estimation
