#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "common/imu_sample.hpp"
#include "estimation/calibration.hpp"
#include "estimation/rotation.hpp"
#include "estimation/travel_direction.hpp"

namespace maghead::estimation {

/// Learning while driving (issue 14, item 2): the car's iron in the level plane, refined during
/// normal driving, and the mounting's yaw misalignment from the GNSS course on straight road, as
/// ArduPilot's in-flight compass learning uses the GNSS.
///
/// Frames and model. m is the magnetometer after the stage-1 correction, in the body frame
/// (R_bs (m~ - hard_iron)), taken as level, as the in-vehicle calibration takes it: levelled
/// with the heading filter's roll and pitch, the magnetometer's own errors came back (before the
/// car's iron is known, the magnetometer tilts the filter, and at I = 64 deg 1 deg of tilt puts
/// 2 deg of heading into the level field; simulated seed 13: misalignment -3.8 deg where it is 0).
/// A constant tilt of the mounting is a constant offset, taken into o. On a level road,
///   m_xy = A H e(psi) + o_xy,  e(psi) = [cos psi, -sin psi],   m_z = Z + o_z
/// (H = F cos I, Z = F sin I), psi the IMU's magnetic heading, A the symmetric 2x2 level soft
/// iron (its rotation part cannot be told from a yaw misalignment, so it has none), o the car's
/// hard iron (with what of the vertical field the soft iron leaks into x and y). Stage 2 gets
/// the correction K = A^-1: K (m_xy - o_xy) = H e(psi).
/// State (7): x = [o_x, o_y, o_z, m_xx, m_xy, m_yx, m_yy], M = H A Rot(delta) the level map
/// row by row, delta the misalignment: the GNSS course minus the IMU's heading, so
/// psi = course - D - delta on straight road, and A H e(psi) = M e(course - D). A and delta are
/// M's polar decomposition (delta makes M Rot(-delta) symmetric); their stds from M's covariance.
/// Observations (an EKF, one update each):
///   course   on straight road (speed above min_speed_mps, yaw rate below max_yaw_rate for
///            straight_s), travelling forward (TravelDirection: reversing, the course points
///            against the car; before its direction is known, either way):
///            z = m_xy - M e(course - D) - o_xy, 2 rows, linear in the whole state (so a
///            wrong start, o off by the car's whole iron, is no linearisation trouble, and
///            one heading observes no delta however far the estimate moves); R: the
///            magnetometer's noise plus the course's (gnss_velocity_std / speed, at least
///            course_std_floor) along M e'. Observes o, A and delta together once the car has
///            driven straight in a few directions.
///   circle   each time the heading has turned by circle_step_rad, with or without GNSS:
///            z = |A^-1 (m_xy - o_xy)| - H = H |M^-1 (m_xy - o_xy)| - H, the heading left out,
///            so it observes o and K only as the headings spread (the in-vehicle calibration's
///            ellipse, recursively), never delta (until a course is observed, delta stays the
///            prior's, see holdMisalignmentAtPrior). By the turn, not by the time: a straight
///            road says the same thing for minutes, and its errors (the car's roll, the drive
///            current's field) with it.
///   vertical every vertical_interval_s in motion when the reference field is known:
///            z = m_z - o_z - Z.
/// A field not fixed to the car (power lines, a parked car beside, steel in the road) would be
/// taken for the car's iron: each magnetometer reading is first held against the field the
/// estimate predicts, its level norm H and vertical Z, with the estimate's own uncertainty
/// (a NIS test at disturbance_nis), and on a straight stretch against the level field at the
/// stretch's start (two readings' noise and what the heading turned since, at disturbance_nis),
/// which holds however uncertain the estimate still is; a reading that fails keeps every
/// observation out until the readings have passed for holdoff_s. Each update has its own NIS gate
/// too. A field that fails the check for relearn_after_s of driving is not a disturbance but a
/// wrong estimate (one learnt while a disturbance lasted, power lines along a straight road look
/// like the car's iron): the offset, soft iron and misalignment get their initial uncertainty
/// back and are learnt again.
/// Process: o walks by offset_walk_rel F / sqrt(s) (the car's iron drifts, cargo moves).
/// The prior is the vehicle correction in use when there is one (its stds: an in-vehicle
/// calibration, or a learnt correction kept from an earlier drive with its misalignment), else
/// o = 0 with initial_offset_rel F, K = I with initial_soft_iron_std; delta = 0 with
/// initial_misalignment_std. Without GNSS, delta keeps its prior: nothing observes it.
/// No I/O, no clocks, no allocation.
struct VehicleLearningParams {
    /// Learn while driving (vehicle mode only). Default true
    bool enabled = true;
    /// While no vehicle correction is in use, fit the car's iron to the drive's own turns as the
    /// in-vehicle calibration does (every 45 deg sector turned through both ways) and use the fit
    /// once done. Default true
    bool calibrate_from_turns = true;
    /// Turn the published heading by the estimated misalignment (the vehicle's heading instead of
    /// the IMU's). Default false
    bool apply_misalignment = false;
    double min_speed_mps = 4.0;  ///< m/s, slower: no course. Default 4
    /// rad/s, |turn rate| on straight road, low-passed over yaw_rate_tau_s (a road's vibration
    /// shakes the gyro by several deg/s at 1-15 Hz). Default 0.03 (1.7 deg/s)
    double max_yaw_rate = 0.03;
    double yaw_rate_tau_s = 1.0;       ///< s. Default 1
    double straight_s = 3.0;           ///< s of straight road before the course is used. Default 3
    double gnss_velocity_std = 0.1;    ///< m/s per axis, the receiver's. Default 0.1
    double course_std_floor = 0.0175;  ///< rad: lane changes, the antenna's lever arm. Default 0.0175 (1 deg)
    double mag_noise_rel = 0.02;       ///< the levelled field's noise, fraction of F. Default 0.02
    /// The circle observation's noise, fraction of F: beyond the sensor's noise, what levelling
    /// with a flat-road attitude leaves of the car's roll in turns. Default 0.03
    double circle_noise_rel = 0.03;
    double circle_step_rad = 0.0873;  ///< rad of turning between circle observations. Default 5 deg
    /// The vertical observation's noise, fraction of F: the leak of the horizontal field into z,
    /// which circles do not separate here, and the pitch's error times H. Default 0.05
    double vertical_noise_rel = 0.05;
    double vertical_interval_s = 1.0;  ///< s between vertical observations. Default 1
    double max_tilt = 0.15;         ///< rad, roll or pitch beyond which no observation is made. Default 0.15
    double offset_walk_rel = 2e-4;  ///< fraction of F per sqrt(s). Default 2e-4
    double initial_offset_rel = 0.5;     ///< fraction of F, without an in-vehicle calibration. Default 0.5
    double initial_soft_iron_std = 0.1;  ///< without one. Default 0.1
    double initial_misalignment_std = 0.17;  ///< rad. Default 0.17 (10 deg)
    /// The learnt correction replaces the one in use once the heading error it predicts is below
    /// this (rad) and below that of the one in use. Default 0.05 (3 deg)
    double apply_heading_std = 0.05;
    /// s, a GNSS speed older than this is not used, and fixes further apart are a gap (a
    /// receiver at 1 Hz, a consumer GPS beside the IMU, gives one a second). Default 1.5
    double max_fix_age_s = 1.5;
    /// rad: the course is a heading observation for stage 2 (course - D - delta) only once delta
    /// is known this well. Delta's error is the same in every observation, so taken as
    /// independent noise they would pin the heading to it (a drive without any iron: 2.2 deg
    /// off while delta was -2.2 +- 3.1 deg). Default 0.0175 (1 deg)
    double heading_observation_max_misalignment_std = 0.0175;
    double disturbance_nis = 9.0;   ///< the field check's NIS bound (3 sigma) on norm and vertical. Default 9
    double holdoff_s = 3.0;         ///< s of readings that pass before observations resume. Default 3
    double relearn_after_s = 30.0;  ///< s of driving with the check failing before relearning. Default 30
};

/// What the learning knows (fixed size; the daemon reports it).
struct VehicleLearningEstimate {
    bool running = false;              ///< started (a reference field is known)
    Vec3 offset_b = Vec3::Zero();      ///< o, mag units, body frame
    Vec3 offset_std_b = Vec3::Zero();  ///< mag units
    Eigen::Vector3d soft_iron =
        Eigen::Vector3d(1.0, 0.0, 1.0);                       ///< the correction K = A^-1: k_xx, k_xy, k_yy
    Eigen::Vector3d soft_iron_std = Eigen::Vector3d::Zero();  ///< A's (to first order, K's)
    double misalignment = 0.0;                                ///< rad, GNSS course minus the IMU's heading
    double misalignment_std = 0.0;                            ///< rad
    double predicted_heading_std = 0.0;  ///< rad, the heading error the learnt o and K leave
    /// rad, the heading error the iron as estimated makes where nothing corrects it, at the worst
    /// heading: what the heading is off by before a vehicle correction is in use
    double uncorrected_heading_error = 0.0;
    std::int64_t course_updates = 0;  ///< straight-road course observations made
    std::int64_t circle_updates = 0;
    std::int64_t disturbed_readings = 0;  ///< readings the field check kept out
    int relearned = 0;                    ///< times the field check started the learning again
    bool straight = false;                ///< on straight road at speed now
    /// Forward or reversing, as the IMU's acceleration against the GNSS speed tells since the
    /// last stop (TravelDirection); courses are taken travelling forward only
    TravelDirectionState direction = TravelDirectionState::kUnknown;
};

class VehicleLearning {
public:
    static constexpr int kStates = 7;
    using StateVector = Eigen::Matrix<double, kStates, 1>;
    using Covariance = Eigen::Matrix<double, kStates, kStates>;

    explicit VehicleLearning(const VehicleLearningParams& params = {});

    /// Starts from `prior` (its vehicle correction when valid) against the field (mag units,
    /// inclination rad); vertical_known: the reference's vertical part is trusted (configured or
    /// from the WMM), not learnt from the data.
    void start(const VehicleCorrection& prior, double field_intensity, double inclination,
               bool vertical_known);
    void stop() { estimate_.running = false; }
    bool running() const { return estimate_.running; }

    /// One sample. mag_b: stage-1 corrected, body frame (when has_mag); acc_b: the specific
    /// force, bias-corrected, body frame (zero without one); c_level: the heading
    /// filter's C_nb with its heading taken out (roll and pitch only: max_tilt), heading: its heading (rad,
    /// for the circle observations' spacing); yaw_rate: rad/s about
    /// the vertical; declination: rad, to turn the (true) course to magnetic. Returns true when
    /// a course observation was made on this sample (courseObservation() then holds it).
    bool update(const ImuSample& sample, const Vec3& mag_b, bool has_mag, const Vec3& acc_b,
                const Mat3& c_level, double heading, double yaw_rate, bool at_rest, double dt,
                double declination);

    /// The last course observation made (true heading of the vehicle, rad) and its variance.
    double lastCourse() const { return last_course_; }
    double lastCourseVariance() const { return last_course_variance_; }

    const VehicleLearningEstimate& estimate() const { return estimate_; }
    /// The learnt correction as stage 2 applies it (on top of `prior`'s vertical leak row), with
    /// the misalignment, as a calibration file keeps it for the next start.
    VehicleCorrection correction(const Mat3& mounting) const;
    /// The learnt correction is good enough to use: its predicted heading error is below
    /// apply_heading_std, and it has been held against an outside heading (a GNSS course) or
    /// refines an in-vehicle calibration. The circles of a drive alone, from a wrong start, claim
    /// more than they know: their errors (the car's roll in the turns, the few corners of a
    /// route) repeat (simulated seeds 11 to 14 without GNSS: 12 deg RMSE against 2 deg predicted
    /// on one of them).
    bool converged() const {
        return estimate_.running && estimate_.predicted_heading_std < params_.apply_heading_std &&
               (estimate_.course_updates > 0 || from_calibration_);
    }
    const VehicleLearningParams& params() const { return params_; }
    const Covariance& covariance() const { return P_; }

private:
    template <int M>
    bool applyUpdate(const Eigen::Matrix<double, M, kStates>& H, const Eigen::Matrix<double, M, M>& R,
                     const Eigen::Matrix<double, M, 1>& z);
    void refreshEstimate();
    /// The field check: the reading m (levelled, body) departs from the field the estimate predicts.
    bool disturbed(const Vec3& m) const;
    /// On a straight stretch the level field stays what it was at its start, whatever the
    /// estimate knows: a reading that departs from it is a field not fixed to the car.
    bool changedOnStretch(const Vec3& m, double heading);
    /// The state's level map M = H A Rot(delta), 2x2.
    Eigen::Matrix2d map() const;
    /// The soft iron A as last decomposed from M.
    Eigen::Matrix2d A() const;
    struct Decomposition {
        Eigen::Vector3d a;         ///< A: a_xx, a_xy, a_yy
        double delta = 0.0;        ///< rad
        Eigen::Matrix4d jacobian;  ///< of (a_xx, a_xy, a_yy, delta) by M row by row
    };
    Decomposition decompose() const;
    void holdMisalignmentAtPrior();
    /// The corrected level field's norm |A^-1 (m_xy - o_xy)| and its Jacobian by the state.
    double levelNorm(const Vec3& m, Eigen::Matrix<double, 1, kStates>& jacobian) const;

    VehicleLearningParams params_;
    VehicleLearningEstimate estimate_;
    StateVector x_ = StateVector::Zero();
    Covariance P_ = Covariance::Zero();
    Mat3 prior_soft_iron_b_ = Mat3::Identity();                   // the prior's vertical leak row is kept
    Eigen::Vector3d soft_iron_ = Eigen::Vector3d(1.0, 0.0, 1.0);  // A from M, refreshed with the map
    bool map_changed_ = true;  // the state or M's covariance changed since refreshEstimate used them
    double prior_misalignment_ = 0.0, prior_misalignment_variance_ = 0.0;  // rad, rad^2
    bool misalignment_observed_ = false;  // a course observation has been made since the start
    double field_ = 1.0, horizontal_ = 1.0, vertical_ = 0.0;
    bool vertical_known_ = false;
    bool from_calibration_ = false;  // the prior is an in-vehicle calibration
    double speed_ = 0.0, course_ = 0.0, fix_age_ = 1e9;
    double straight_time_ = 0.0, vertical_time_ = 0.0;
    TravelDirection direction_;
    double yaw_rate_lp_ = 0.0, last_circle_heading_ = 0.0, undisturbed_time_ = 0.0, disturbed_time_ = 0.0;
    Covariance initial_P_ = Covariance::Zero();
    bool have_circle_heading_ = false;
    Eigen::Vector2d stretch_field_ = Eigen::Vector2d::Zero();  // the level field at the stretch's start
    double stretch_heading_ = 0.0;
    bool have_stretch_field_ = false;
    double last_course_ = 0.0, last_course_variance_ = 0.0;
};

}  // namespace maghead::estimation
