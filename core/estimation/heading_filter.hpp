#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>

#include "common/imu_sample.hpp"
#include "estimation/calibration.hpp"
#include "estimation/kalman.hpp"
#include "estimation/rotation.hpp"

namespace maghead::estimation {

/// Why a magnetometer sample was or was not used by the heading filter.
enum class MagStatus : std::uint8_t {
    kUsed = 0,
    kNoSample = 1,            ///< this sample carried no magnetometer reading
    kRejectedNorm = 2,        ///< |m| too far from the reference intensity (disturbance)
    kRejectedDip = 3,         ///< dip angle too far from the reference inclination
    kRejectedInnovation = 4,  ///< innovation test (NIS) failed
    kNotInitialized = 5,      ///< the filter had no attitude yet (this sample initialised it)
    kWithheld = 6,            ///< not used: an outside heading leads (withholdMagnetometer)
};
const char* toString(MagStatus status);

enum class MotionMode : std::uint8_t {
    kVehicle = 0,  ///< ground vehicle: magnetometer only in motion, plus the flat-road pseudo-observation
    kFree = 1,     ///< handheld / 3-D: the accelerometer also corrects tilt in motion when |f| ~ g
};

/// Stage 2: the INS/magnetometer heading filter (error-state EKF) in the BODY frame b (FRD).
/// Samples arrive in the sensor frame s, are corrected with the stage-1 calibration and rotated
/// by the mounting R_bs: x_b = R_bs (x_s - bias_s).
///
/// Nominal state: q = q_nb [w x y z] (body to NED against MAGNETIC north), residual gyro bias
/// b_r (rad/s, body), and in free mode v (m/s, north and east), the horizontal velocity the
/// accelerometer integrates. Error state x (8): [phi(0..2), db_r(3..5), dv(6..7)], attitude
/// error on the left in n: C_true = exp([phi x]) C_hat; dv = v_true - v (zero, and unused,
/// in vehicle mode).
/// Models (dt from the device clock):
///   propagation  q <- q * exp((w_b - b_r) dt);  phi_dot = -C db_r + n_g;  db_r: random walk.
///                free: v <- v + (C f_b)_xy dt;  dv_dot = (phi x f_n)_xy ~ (-g phi_y, g phi_x)
///                + n (free_acc_std: what the accelerometer's own error adds).
///   static       zero rate  z = w_b - b_r           = db_r + n
///                accel      z = f_b - C^T (-g_n)    = C^T [(-g_n) x] phi + n
///   always       mag        z = m_b - C^T m_n       = C^T [m_n x] phi + n   (when the gate passes)
///   moving       vehicle: level  z = -(C e3)_xy     = -[(C e3) x]_xy phi + n (flat road, std level_std,
///                                once per level_interval_s)
///                free:    accel: the mean of (C f)_xy over a window of free_acc_interval_s,
///                         R from the window's own scatter (see free_acc_interval_s);
///                         velocity: z = 0 - v = dv + v_true at the end of each window, R =
///                         free_velocity_std^2 (the motion's velocity is bounded, see there).
///                         At rest v is zero, and known: v and its rows of P are zeroed.
/// The accel and mag residuals are used rotated into n (z_n = C z, H_n = C H = [v x] on phi;
/// R_n = C R_b C^T, isotropic for the accel; for the mag see mag_tilt_noise_rel): the same
/// update, with H on three states only; the accel's down row is zero in H_n and is dropped.
/// test_heading_filter_updates.cpp holds each update against the textbook one in the body frame. After each
/// update phi is folded into q (q <- [1, phi/2] * q, normalised), phi reset to zero and P transformed by G =
/// I + 1/2 [phi x] on the attitude block (consistent reset). Magnetometer gate (each check can be switched
/// off): norm | |m_b| - F | / F, dip against I, and NIS against chi2(3). While rejected the gyro carries the
/// heading and P grows, so the NIS test reopens by itself; a long run of NIS-only rejections with norm and
/// dip fine means the filter, not the field, is wrong: after nis_lockout_s the heading and the gyro bias
/// (which drove it off while the gyro carried it) get their initial uncertainty back, uncorrelated, and the
/// update is made. Forced against the collapsed P, one update would hardly move a heading tens of degrees
/// off, and the gate would then lock it out for another nis_lockout_s (test_heading_filter.cpp; BROAD 30 with
/// its gyro scaled by 1.005: 40.8 -> 6.0 deg RMSE). A disturbance's fading tail passes the gates before it is
/// gone: after a norm or dip rejection the magnetometer stays out for mag_holdoff_s, and R grows with the
/// field's visible departure from the reference (mag_disturbance_inflation). test_disturbance_recovery.cpp.
/// Heading psi = atan2(C[1,0], C[0,0]) (magnetic); true heading = psi + declination.
/// Hooks: setCalibration() may be called at any time (an online hard-iron estimator feeds it);
/// setReference() likewise (a WMM update from a new GNSS position).
struct HeadingFilterParams {
    Mat3 mounting = Eigen::Vector3d(1.0, -1.0, -1.0)
                        .asDiagonal();  ///< R_bs, sensor to body. Default diag(1,-1,-1): flat MTi, x forward
    MotionMode mode = MotionMode::kVehicle;  ///< Default kVehicle
    double gravity = 9.80665;                ///< m/s^2. Default 9.80665
    double gyr_noise_density = 1.75e-4;      ///< rad/s/sqrt(Hz). Default 1.75e-4 (MTi-G710)
    double gyr_bias_walk = 2e-5;             ///< rad/s/sqrt(s). Default 2e-5
    double gyr_rest_std = 0.003;             ///< rad/s, zero-rate observation at rest. Default 0.003
    double acc_rest_std = 0.3;    ///< m/s^2, accel observation at rest (weak: a stop that is not quite one
                                  ///< reads as tilt). Default 0.3
    double mag_noise_rel = 0.02;  ///< magnetometer std per sample, fraction of F. Default 0.02
    /// Free mode: the magnetometer's std per sample, fraction of F, in the two directions of its
    /// residual in n that see only the tilt (north and down: with the field in the north-down
    /// plane, z_n = m_n x phi puts the heading in the east row alone, with phi_x by the dip).
    /// The magnetometer's error is not white where the field is learnt and the hard iron
    /// estimated online: what is left of the hard iron (up to ~0.05 F on BROAD, see
    /// OnlineHardIronWiring::apply_rel), of soft iron and of the room's gradients stays as
    /// the sensor moves, and at mag_noise_rel every 20 ms the filter takes it for tilt, several
    /// degrees of it (BROAD 10 and 15 with the velocity bound: inclination error 4.6 and 3.4 deg
    /// at 0.02, 1.5 and 2.1 at 0.05). The heading row keeps mag_noise_rel: the magnetometer is
    /// the only heading there is. Set from the online hard iron's error (0.05 F), not fitted.
    /// Vehicle mode: isotropic mag_noise_rel. Default 0.05
    double mag_tilt_noise_rel = 0.05;
    /// Vehicle mode in motion: the flat-road pseudo-observation, roll and pitch 0 with this std
    /// (a road's grade and camber: 0.1 rad is 10 %). Default 0.1
    double level_std = 0.1;
    /// It is taken once per level_interval_s of motion, not per sample: a road's grade holds for
    /// hundreds of metres, so 100 observations a second of the same grade are one observation,
    /// and taken as independent they pin the pitch to 0 on a ramp (BROAD has no ramps; the
    /// simulator's 15 % grades: heading RMSE 3.2 deg, 21 % within 3 sigma). The interval is the
    /// grade's correlation time at town speed (about 150 m at 15 m/s). 0: every sample. Default 10
    double level_interval_s = 10.0;
    /// Free mode, the accelerometer in motion. Over a window of free_acc_interval_s the level
    /// part of the specific force in n, (C f)_xy, is averaged: what the motion adds to gravity
    /// there (a hand's back and forth, a turn's centripetal pull, which turns in n as the
    /// sensor turns) partly cancels in n, where it would not in the body frame. The mean is one
    /// tilt observation with R = free_acc_std^2 + s^2 / n_eff: s^2 the samples' own scatter
    /// about their mean (per axis), n_eff = min(n, window / free_acc_correlation_s) the
    /// window's independent pieces. A still sensor gets R = free_acc_std^2 and a firm tilt;
    /// shaking or fast turns widen R by what they show, so no threshold decides (the hard
    /// limits below drop a window that holds a gross sample: a free fall, an impact).
    /// Every sample counts: the window's mean of the true level acceleration is Delta v / T,
    /// which a back and forth brings back toward zero, but a mean over the samples that pass a
    /// test on their own |f| is not: it reads as a tilt. This is what VQF's low-pass of the
    /// accelerometer in its gyro-integrated frame does, with R from the data.
    /// Limit (as for any filter that learns the gyro bias from the accelerometer in motion): a
    /// pull fixed in the body, as on a turntable turning steadily with the sensor off its axis,
    /// looks like a gyro bias; over tens of seconds it is read as tilt, toward atan(w^2 r / g).
    /// make eval, BROAD heading RMSE with the former per-sample gate (0.5 m/s^2, 2 rad/s,
    /// R = 0.5^2 / n per 20 ms): 0.93/1.19/0.77/1.80/1.07 deg; with this: 0.82/1.29/0.39/2.04/0.98.
    double free_acc_std = 0.03;  ///< m/s^2, the window mean's floor (accel bias, misalignment). Default 0.03
    double free_acc_correlation_s = 0.015;  ///< s, the motion's correlation time for n_eff. Default 0.015
    double free_acc_norm_tolerance = 5.0;  ///< m/s^2, ||f| - g| beyond which the window is dropped. Default 5
    double free_max_rate = 20.0;           ///< rad/s, |w| beyond which the window is dropped. Default 20
    /// s, the window (one tilt update per window; the residuals lose what an update in between
    /// corrected, as the magnetometer's). 0: every sample alone, R = free_acc_std^2. Default 0.5
    double free_acc_interval_s = 0.5;
    /// m/s, free mode: how fast the sensor moves, the bound that keeps the tilt bounded whatever
    /// the motion does. A window's mean still holds Delta v / T of motion: over 0.5 s, a hand's
    /// back and forth at 1 to 2 Hz does not cancel (BROAD 15: 25 deg of apparent tilt in the
    /// median window), and its scatter, which assumes motion that decorrelates within
    /// free_acc_correlation_s, claims 10 to 16 times less than that. So the accelerometer is
    /// also integrated into v, and v is held to zero with this std at each window's end: a
    /// tilt error phi makes v grow as g phi t without bound, a motion's velocity does not
    /// (VQF's low-pass of the accelerometer in its gyro-integrated frame with tau = 3 s bounds
    /// it the same way: error ~ v / tau). Handheld and bench motion stays below about 1 m/s:
    /// 0.5 m/s is its scale, not fitted; a translation at speed (a car) would read as tilt,
    /// v / (g t), which is why vehicle mode does without. 0: off (the window alone). Default 0.5
    double free_velocity_std = 0.5;
    /// s, the magnetometer's batch. Each sample passes its gates (norm, dip, NIS against
    /// the current P) alone and reports kUsed; the accepted residuals (C m - m_n) are averaged
    /// and used as one update with R = sum(sigma_i^2) / n^2 at most this long after the last
    /// update. Both batches lose what any update in between corrected (z -= H dphi), so nothing is
    /// counted twice. The attitude error moves little in 50 ms, and an update costs what a few
    /// samples do. 0: every sample. Default 0.05
    double mag_interval_s = 0.05;
    /// s, the rest observations' batch: the zero-rate residuals (w_b - b_r) and the accelerometer's
    /// level residuals (C f)_xy at rest are averaged and used as one update each, R = std^2 / n,
    /// at most this long after the last one and when the rest ends. What a still sensor's
    /// observations say over 20 ms is what they say one by one, to first order; one by one they
    /// were most of a rest sample's cost. 0: every sample. Default 0.02
    double rest_interval_s = 0.02;
    double initial_tilt_std = 0.05;     ///< rad. Default 0.05
    double initial_heading_std = 0.2;   ///< rad. Default 0.2
    double initial_bias_std = 0.002;    ///< rad/s, residual after stage 1. Default 0.002
    bool gate_norm = true;              ///< Default true (needs a calibrated magnetometer)
    double gate_norm_rel = 0.06;        ///< fraction of F. Default 0.06
    bool gate_dip = true;               ///< Default true
    double gate_dip_rad = 0.07;         ///< rad (4 deg). Default 0.07
    bool gate_nis = true;               ///< Default true
    double gate_nis_threshold = 16.27;  ///< chi2(3) at 0.999. Default 16.27
    double nis_lockout_s = 5.0;         ///< s of NIS-only rejections before forcing. Default 5
    double max_dt = 0.1;                ///< s, longer steps are clamped (a gap). Default 0.1
    /// rad/s: how fast the sensor may have turned while the stream was broken (ImuSample::
    /// time_gap_us). A gap grows the attitude's variance by (rate T)^2; one that would take the
    /// heading's std past initial_heading_std starts the attitude again from the next
    /// accelerometer and magnetometer reading (the gyro bias estimate is kept). Default 0.5
    double gap_rate_std = 0.5;
    /// The field's visible departure from the reference, dn = |m| - F and dv = (C m)_down - F sin I,
    /// is a lower bound on a disturbance's size: each mag update gets R = (sigma^2 + k (dn^2 + dv^2)) I.
    /// k > 1 because the horizontal part across the field moves the heading and is invisible to
    /// both. Weakens the tails of a disturbance that pass the gates. Vehicle mode only (below).
    /// Default 10
    double mag_disturbance_inflation = 10.0;
    /// s: after a norm or dip rejection the magnetometer stays out until the field has passed
    /// both for this long (a fading disturbance passes the gates before it is gone); those samples
    /// report the rejection's reason. Vehicle mode only (below). Default 3
    double mag_holdoff_s = 3.0;
    /// Both of the above assume a calibrated magnetometer against a known field, as in a vehicle.
    /// In free mode the field is learnt at the first rest and the hard iron online, so |m| and
    /// the dip depart from the reference as the sensor turns: measured on BROAD (make eval), the
    /// two made 07 / 30 / 32 worse (1.20 -> 1.66, 1.79 -> 3.47, 1.74 -> 2.98 deg RMSE), so
    /// free mode does without them.
};

/// The Earth field the heading filter works against, in the magnetometer's units.
struct HeadingReference {
    double intensity = 1.0;    ///< F, mag units
    double inclination = 0.0;  ///< I, rad, positive down
    double declination = 0.0;  ///< D, rad, east positive (for the true heading only)
};

class HeadingFilter {
public:
    static constexpr int kStates = 8;
    using StateVector = Eigen::Matrix<double, kStates, 1>;
    using Covariance = Eigen::Matrix<double, kStates, kStates>;

    struct State {
        bool initialized = false;
        Quat q_nb = Quat::Identity();           ///< body to NED, magnetic north
        Vec3 residual_gyr_bias = Vec3::Zero();  ///< rad/s, body
        /// Free mode: m/s, the horizontal velocity in n (north, east) the accelerometer
        /// integrates, (C f)_xy dt; zero at rest (free_velocity_std).
        Eigen::Vector2d velocity = Eigen::Vector2d::Zero();
        Covariance P = Covariance::Zero();
        std::int64_t last_time_us = 0;
        double nis_reject_time = 0.0;  ///< s of consecutive NIS-only rejections
        double since_disturbed = 1e9;  ///< s since the last norm or dip rejection (mag_holdoff_s)
        MagStatus disturbed_reason = MagStatus::kRejectedNorm;  ///< that rejection's reason
        /// Free mode: accel samples not yet used (free_acc_interval_s), (C f)_xy in m/s^2.
        ObservationBatch<2> free_acc;
        bool free_acc_gross = false;  ///< the window holds a gross sample: it is not used
        double level_time = 0.0;      ///< vehicle mode: s of motion since the last level update
        /// Magnetometer samples accepted, not yet used (mag_interval_s): C m - m_n.
        ObservationBatch<3> mag;
        /// At rest, not yet used (rest_interval_s): w_b - b_r in rad/s, and (C f)_xy in m/s^2.
        ObservationBatch<3> rest_gyr;
        ObservationBatch<2> rest_acc;
        double rest_time = 0.0;  ///< s at rest since the rest observations were last used
        /// rad^2: a heading error P does not hold (carryHeadingError), as the updates leave it.
        double carried_heading_var = 0.0;
        bool mag_withheld = false;     ///< withholdMagnetometer
        bool realign_heading = false;  ///< realignHeading
    };

    explicit HeadingFilter(const HeadingFilterParams& params = {});

    void setCalibration(const Calibration& calibration) { calibration_ = calibration; }
    const Calibration& calibration() const { return calibration_; }
    void setReference(const HeadingReference& reference);
    const HeadingReference& reference() const { return reference_; }
    /// The reference field's horizontal intensity, F cos I (mag units).
    double horizontalIntensity() const { return field_n_.x(); }

    /// One sample (sensor frame, raw). `at_rest`: the detector's verdict.
    /// Returns what happened to the magnetometer reading.
    MagStatus update(const ImuSample& sample, bool at_rest);

    /// An outside observation of the heading (magnetic, rad) with its variance (rad^2): the GNSS
    /// course on straight road (VehicleLearning). Not used (false) when its NIS exceeds
    /// nis_threshold: the filter's heading and the observation disagree beyond both their stds.
    /// `shared_variance`: an error every such observation has in common (a mounting
    /// misalignment), which repeating them does not average away; the gain is not computed with
    /// it, it is carried (carryHeadingError) as a fully correlated error: the carried std moves
    /// toward its std by the gain, sigma_c <- (1 - K) sigma_c + K sigma_shared.
    bool updateHeading(double heading_magnetic, double variance, double nis_threshold,
                       double shared_variance = 0.0);

    /// While withheld, magnetometer readings are judged (the published diagnostics) but not used
    /// (kWithheld): an outside heading leads, the magnetometer's calibration being known to be
    /// worse. initialize() and reset() use it again.
    void withholdMagnetometer(bool withheld);
    bool magnetometerWithheld() const { return state_.mag_withheld; }
    /// The carried heading error and `variance` more (rad^2) become part of P's heading, so that
    /// the observations that follow weigh the heading by all it may be off.
    void absorbHeadingError(double variance);
    /// The next magnetometer reading that passes the gates sets the heading: the attitude turned
    /// about the vertical onto it, P's heading that reading's noise, the carried error gone, and
    /// tilt and gyro bias as uncertain as at the start (their values kept). For a correction
    /// changed under the filter by more than its updates can take.
    void realignHeading();

    /// Starts from a known attitude (body to NED, magnetic north), e.g. stage 1's.
    void initialize(const Quat& q_nb, std::int64_t time_us);

    bool initialized() const { return state_.initialized; }
    Quat attitude() const { return state_.q_nb; }         ///< q_nb, magnetic north
    const Mat3& attitudeMatrix() const { return c_nb_; }  ///< q_nb as the rotation matrix C_nb
    Quat attitudeTrue() const;                            ///< q_nb, true north
    double headingMagnetic() const;                       ///< rad, (-pi, pi]
    double headingTrue() const;                           ///< rad, (-pi, pi]
    double headingStd() const;                            ///< rad
    double roll() const;                                  ///< rad
    double pitch() const;                                 ///< rad
    double rollStd() const;                               ///< rad, first order
    double pitchStd() const;                              ///< rad, first order
    /// q_ns = q_nb(true) * q_bs, from the q_nb(true) attitudeTrue() gave.
    Quat sensorAttitudeFrom(const Quat& q_nb_true) const { return normalizedQuat(q_nb_true * q_bs_); }
    /// A heading error the covariance does not hold (variance, rad^2): a correction replaced under
    /// the filter, whose error stays in the heading until the updates move it. Each update leaves
    /// of it what it leaves of the heading's own variance (a scalar update leaves 1 - K of any
    /// error). Published beside headingStd(); the filter's own gains do not see it.
    void carryHeadingError(double variance) {
        if (state_.initialized) state_.carried_heading_var += variance;
    }
    double carriedHeadingStd() const { return std::sqrt(state_.carried_heading_var); }  ///< rad
    double carriedHeadingVariance() const { return state_.carried_heading_var; }        ///< rad^2
    Vec3 residualGyrBias() const { return state_.residual_gyr_bias; }
    MagStatus lastMagStatus() const { return last_mag_status_; }
    double lastMagNis() const { return last_mag_nis_; }
    /// |m| / F of the last magnetometer reading, as the norm gate saw it (NaN before one).
    double lastMagNormRatio() const { return last_mag_norm_ratio_; }
    /// Its dip in the filter's attitude minus the reference inclination, rad, as the dip gate saw it.
    double lastMagDipError() const { return last_mag_dip_error_; }

    const State& state() const { return state_; }
    void setState(const State& state);
    void reset();
    /// Nothing was measured for `gap_s`: grow the uncertainty by it (HeadingFilterParams::gap_rate_std).
    void bridgeGap(double gap_s);
    const HeadingFilterParams& params() const { return params_; }

    // For the Jacobian tests: predictions and Jacobians at the current state.
    Vec3 predictAcc() const;
    Vec3 predictMag() const;
    Eigen::Vector2d predictLevel() const;
    Eigen::Matrix<double, 3, kStates> accJacobian() const;
    Eigen::Matrix<double, 3, kStates> magJacobian() const;
    Eigen::Matrix<double, 2, kStates> levelJacobian() const;
    State injected(const StateVector& dx) const;
    Eigen::Matrix<double, 1, 3> headingJacobian() const;  ///< d psi / d phi
    double headingVariance() const;                       ///< rad^2, of P

private:
    /// Free mode's velocity bound is on (free_velocity_std > 0).
    bool usesVelocity() const { return params_.mode == MotionMode::kFree && params_.free_velocity_std > 0.0; }
    void propagate(const Vec3& gyr_b, double dt);
    void setAttitude(const Quat& q_nb);  ///< q_nb and its rotation matrix, together
    template <int M>
    void applyUpdate(const KalmanInnovation<kStates, M>& innovation);
    void refreshAttitudeMatrix();  ///< c_nb_ from state_.q_nb (and the heading read off it anew)
    /// H of the accelerometer's level residual z = (C f)_xy on phi_xy (accLevelUpdate, and the
    /// correction of the free-mode window's residuals after an update).
    Eigen::Matrix2d accLevelJacobian() const;
    void accLevelUpdate(const Eigen::Vector2d& z, double variance);  // z = (C f)_xy
    MagStatus magUpdate(const Vec3& mag_b, double dt);
    /// After nis_lockout_s: the heading and the gyro bias back to their initial uncertainty,
    /// uncorrelated with the rest, so that the forced update can move them.
    void reopenHeading();
    void realignOnto(const Vec3& m_n, double sigma);  ///< realignHeading, on a reading (n frame)
    /// The accepted magnetometer residuals as one update (mag_interval_s); empties them.
    void flushMagBatch();
    /// The magnetometer's R in n for a per-axis variance (mag_tilt_noise_rel in free mode).
    Eigen::Matrix3d magCovariance(double variance) const;
    /// H P H^T of a magnetometer residual (H = [m_n x] on phi), in closed form.
    Eigen::Matrix3d magHPHt() const;
    /// The innovation of a magnetometer residual z = C m_b - m_n (n frame), H = [m_n x] on phi.
    KalmanInnovation<kStates, 3> magInnovation(const Eigen::Matrix3d& R, const Vec3& z) const;
    /// The free-mode accelerometer window as one tilt update, R from its scatter
    /// (free_acc_interval_s); empties it.
    void flushFreeAccWindow();
    /// The rest observations gathered since their last use (rest_interval_s) as one update
    /// each, the zero rate first; each empties its batch.
    void flushRestRate();
    void flushRestLevel();

    HeadingFilterParams params_;
    Calibration calibration_;
    HeadingReference reference_;
    Vec3 field_n_ = Vec3::UnitX();
    Quat q_bs_ = Quat::Identity();
    Quat q_declination_ = Quat::Identity();  ///< about down by the declination: magnetic to true
    struct Reacquire {
        Vec3 bias;
        Mat3 P_bias;
    };
    std::optional<Reacquire> reacquire_;  ///< after a long gap: the bias to keep at the re-initialisation
    double last_mag_norm_ratio_ = std::numeric_limits<double>::quiet_NaN();
    double last_mag_dip_error_ = std::numeric_limits<double>::quiet_NaN();
    double dip_sin_high_ = 2.0;  ///< sin(I + gate_dip_rad), the dip gate's bounds on m_z / |m|
    double dip_sin_low_ = -2.0;  ///< sin(I - gate_dip_rad)
    State state_;
    Mat3 c_nb_ = Mat3::Identity();           ///< state_.q_nb as a matrix, kept with it (setAttitude)
    mutable double heading_magnetic_ = 0.0;  ///< headingOf(c_nb_) once asked, until c_nb_ changes
    mutable bool heading_magnetic_known_ = false;
    MagStatus last_mag_status_ = MagStatus::kNoSample;
    double last_mag_nis_ = 0.0;
};

}  // namespace maghead::estimation
