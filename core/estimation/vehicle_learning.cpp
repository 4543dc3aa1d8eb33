#include "estimation/vehicle_learning.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/angles.hpp"
#include "estimation/kalman.hpp"

namespace maghead::estimation {
namespace {

constexpr int kOffset = 0;  // o_x, o_y, o_z
constexpr int kMap = 3;     // M row by row: m_xx, m_xy, m_yx, m_yy
// rad: the least std a kept misalignment starts with (a mounting settles on its screws); below
// heading_observation_max_misalignment_std's default, so the courses steer the heading from the start.
constexpr double kMisalignmentStdFloor = 0.0087;

/// M row by row from the soft iron A (a_xx, a_xy, a_yy) and the misalignment delta: M = H A Rot(delta),
/// and its Jacobian, columns a_xx, a_xy, a_yy, delta.
Eigen::Vector4d mapOf(const Eigen::Vector3d& a, double delta, double horizontal, Eigen::Matrix4d& jacobian) {
    const double c = std::cos(delta), s = std::sin(delta);
    const Eigen::Vector4d m(horizontal * (a(0) * c + a(1) * s), horizontal * (-a(0) * s + a(1) * c),
                            horizontal * (a(1) * c + a(2) * s), horizontal * (-a(1) * s + a(2) * c));
    jacobian.col(0) << horizontal * c, -horizontal * s, 0.0, 0.0;
    jacobian.col(1) << horizontal * s, horizontal * c, horizontal * c, -horizontal * s;
    jacobian.col(2) << 0.0, 0.0, horizontal * s, horizontal * c;
    jacobian.col(3) << m(1), -m(0), m(3), -m(2);
    return m;
}

}  // namespace

VehicleLearning::Decomposition VehicleLearning::decompose() const {
    // M = H A Rot(delta): delta makes M Rot(-delta) symmetric (the polar decomposition of a 2x2).
    const double m_xx = x_(kMap), m_xy = x_(kMap + 1), m_yx = x_(kMap + 2), m_yy = x_(kMap + 3);
    const double s = m_yx - m_xy, t = m_xx + m_yy;
    Decomposition d;
    d.delta = std::atan2(s, t);
    const double c = std::cos(d.delta), sn = std::sin(d.delta), h = horizontal_;
    d.a = Eigen::Vector3d(m_xx * c - m_xy * sn, 0.5 * (m_xx * sn + m_xy * c + m_yx * c - m_yy * sn),
                          m_yx * sn + m_yy * c) /
          h;
    const double r2 = std::max(s * s + t * t, 1e-300);
    const Eigen::RowVector4d d_delta(-s / r2, -t / r2, t / r2, -s / r2);
    d.jacobian.row(0) = Eigen::RowVector4d(c, -sn, 0.0, 0.0) / h - d.a(1) * d_delta;
    d.jacobian.row(1) = 0.5 * Eigen::RowVector4d(sn, c, c, -sn) / h + 0.5 * (d.a(0) - d.a(2)) * d_delta;
    d.jacobian.row(2) = Eigen::RowVector4d(0.0, 0.0, sn, c) / h + d.a(1) * d_delta;
    d.jacobian.row(3) = d_delta;
    return d;
}

namespace {

TravelDirectionParams directionParams(const VehicleLearningParams& params) {
    TravelDirectionParams direction;
    direction.gnss_velocity_std = params.gnss_velocity_std;
    direction.max_fix_gap_s = params.max_fix_age_s;
    return direction;
}

}  // namespace

VehicleLearning::VehicleLearning(const VehicleLearningParams& params)
    : params_(params), direction_(directionParams(params)) {}

void VehicleLearning::start(const VehicleCorrection& prior, double field_intensity, double inclination,
                            bool vertical_known) {
    field_ = field_intensity;
    horizontal_ = field_intensity * std::cos(inclination);
    vertical_ = field_intensity * std::sin(inclination);
    vertical_known_ = vertical_known;
    x_.setZero();
    P_.setZero();
    Eigen::Vector3d soft(1.0, 0.0, 1.0);  // A: a_xx, a_xy, a_yy
    Eigen::Vector3d soft_std = Eigen::Vector3d::Constant(params_.initial_soft_iron_std);
    prior_soft_iron_b_ = Mat3::Identity();
    from_calibration_ = prior.valid;
    if (prior.valid) {
        x_.segment<3>(kOffset) = prior.offset_b;
        const Eigen::Matrix2d k = prior.soft_iron_b.topLeftCorner<2, 2>();
        const Eigen::Matrix2d a = k.inverse();
        soft = Eigen::Vector3d(a(0, 0), 0.5 * (a(0, 1) + a(1, 0)), a(1, 1));
        prior_soft_iron_b_ = prior.soft_iron_b;
        // A fit's own std says what it knew; a floor keeps the learning able to move it.
        const double floor = 0.005 * field_;
        for (int i = 0; i < 3; ++i) {
            const double s = std::max(prior.offset_std_b[i], floor);
            P_(kOffset + i, kOffset + i) = s * s;
            soft_std(i) = std::max(prior.soft_iron_std[i], 0.005);
        }
        if (!prior.vertical_from_reference) {
            const double s = params_.initial_offset_rel * field_;
            P_(kOffset + 2, kOffset + 2) = s * s;
        }
    } else {
        const double s = params_.initial_offset_rel * field_;
        P_.diagonal().segment<3>(kOffset).setConstant(s * s);
    }
    // A misalignment learnt before (a kept learnt correction) holds while the mounting does.
    double misalignment = 0.0;
    double misalignment_std = params_.initial_misalignment_std;
    if (prior.valid && prior.misalignment_std > 0.0) {
        misalignment = prior.misalignment;
        misalignment_std =
            std::min(std::max(prior.misalignment_std, kMisalignmentStdFloor), misalignment_std);
    }
    // The prior on A and delta, carried onto M to first order.
    Eigen::Matrix4d jacobian;
    x_.segment<4>(kMap) = mapOf(soft, misalignment, horizontal_, jacobian);
    Eigen::Vector4d prior_variance;
    prior_variance << soft_std.cwiseAbs2(), misalignment_std * misalignment_std;
    P_.block<4, 4>(kMap, kMap) = jacobian * prior_variance.asDiagonal() * jacobian.transpose();
    prior_misalignment_ = misalignment;
    prior_misalignment_variance_ = misalignment_std * misalignment_std;
    misalignment_observed_ = false;
    speed_ = 0.0;
    fix_age_ = 1e9;
    straight_time_ = 0.0;
    direction_.reset();
    vertical_time_ = 0.0;
    yaw_rate_lp_ = 0.0;
    undisturbed_time_ = 0.0;
    have_circle_heading_ = false;
    have_stretch_field_ = false;
    const VehicleLearningEstimate counts = estimate_;
    estimate_ = VehicleLearningEstimate{};
    estimate_.course_updates = counts.course_updates;
    estimate_.circle_updates = counts.circle_updates;
    estimate_.disturbed_readings = counts.disturbed_readings;
    estimate_.relearned = counts.relearned;
    initial_P_ = P_;
    disturbed_time_ = 0.0;
    estimate_.running = true;
    map_changed_ = true;
    refreshEstimate();
}

Eigen::Matrix2d VehicleLearning::A() const {
    Eigen::Matrix2d a;
    a << soft_iron_(0), soft_iron_(1), soft_iron_(1), soft_iron_(2);
    return a;
}

Eigen::Matrix2d VehicleLearning::map() const {
    Eigen::Matrix2d m;
    m << x_(kMap), x_(kMap + 1), x_(kMap + 2), x_(kMap + 3);
    return m;
}

double VehicleLearning::levelNorm(const Vec3& m, Eigen::Matrix<double, 1, kStates>& jacobian) const {
    // r = |A^-1 (m - o)| = H |M^-1 (m - o)| (A^-1 = H Rot(delta) M^-1, and a rotation keeps the norm).
    const Eigen::Matrix2d m_inv = map().inverse();
    const Eigen::Vector2d v = m_inv * (m.head<2>() - x_.segment<2>(kOffset));
    const Eigen::Vector2d w = m_inv.transpose() * v;
    const double v_norm = v.norm();
    jacobian.setZero();
    if (!(v_norm > 0.0)) return 0.0;
    // dr = -(H / |v|) w^T (do + dM v), w = M^-T v.
    const double g = -horizontal_ / v_norm;
    jacobian.block<1, 2>(0, kOffset) = g * w.transpose();
    jacobian(0, kMap) = g * w.x() * v.x();
    jacobian(0, kMap + 1) = g * w.x() * v.y();
    jacobian(0, kMap + 2) = g * w.y() * v.x();
    jacobian(0, kMap + 3) = g * w.y() * v.y();
    return horizontal_ * v_norm;
}

template <int M>
bool VehicleLearning::applyUpdate(const Eigen::Matrix<double, M, kStates>& H,
                                  const Eigen::Matrix<double, M, M>& R,
                                  const Eigen::Matrix<double, M, 1>& z) {
    Eigen::Matrix<double, kStates, M> PHt;
    PHt.noalias() = P_.lazyProduct(H.transpose());
    Eigen::Matrix<double, M, M> HPHt;
    HPHt.noalias() = H.lazyProduct(PHt);
    const KalmanInnovation<kStates, M> innovation = innovationOf<kStates, M>(PHt, HPHt, R, z);
    const double gate = M == 1 ? 10.83 : 13.82;  // chi2 at 0.999 for 1 and 2 dof
    if (!innovation.ok || innovation.nis > gate) return false;
    x_ += kalmanApply<kStates, M>(P_, innovation);
    map_changed_ = true;
    return true;
}

void VehicleLearning::holdMisalignmentAtPrior() {
    // The circles see |A^-1 (m - o)|, whatever the rotation in M; but each made where M then is,
    // their linearisations would together claim to observe it (simulated seed 33 without GNSS:
    // delta 10.1 +- 4.4 deg where nothing observed it). Until a course has been observed, delta is
    // the prior's, independent of the rest: set so in A and delta, and carried back onto M.
    using Transform = Eigen::Matrix<double, kStates, kStates>;
    const Decomposition d = decompose();
    Transform to_soft = Transform::Identity();
    to_soft.block<4, 4>(kMap, kMap) = d.jacobian;
    Covariance p = to_soft * P_ * to_soft.transpose();
    p.row(kMap + 3).setZero();
    p.col(kMap + 3).setZero();
    p(kMap + 3, kMap + 3) = prior_misalignment_variance_;
    Eigen::Matrix4d jacobian;
    x_.segment<4>(kMap) = mapOf(d.a, prior_misalignment_, horizontal_, jacobian);
    Transform to_map = Transform::Identity();
    to_map.block<4, 4>(kMap, kMap) = jacobian;
    P_ = to_map * p * to_map.transpose();
}

bool VehicleLearning::disturbed(const Vec3& m) const {
    Eigen::Matrix<double, 1, kStates> H;
    const double r = levelNorm(m, H);
    if (!(r > 0.0)) return true;
    const double sigma_c = params_.circle_noise_rel * field_;
    const double norm_variance = (H * P_ * H.transpose())(0, 0) + sigma_c * sigma_c;
    const double norm_error = r - horizontal_;
    if (norm_error * norm_error > params_.disturbance_nis * norm_variance) return true;
    if (!vertical_known_) return false;
    const double sigma_z = params_.vertical_noise_rel * field_;
    const double vertical_variance = P_(kOffset + 2, kOffset + 2) + sigma_z * sigma_z;
    const double vertical_error = m.z() - vertical_ - x_(kOffset + 2);
    return vertical_error * vertical_error > params_.disturbance_nis * vertical_variance;
}

bool VehicleLearning::changedOnStretch(const Vec3& m, double heading) {
    if (!estimate_.straight) return false;
    if (!have_stretch_field_) {
        stretch_field_ = m.head<2>();
        stretch_heading_ = heading;
        have_stretch_field_ = true;
        return false;
    }
    // Two readings' noise, and what the heading turned since (a straight road is not quite).
    const double sigma_m = params_.mag_noise_rel * field_;
    const double turned = horizontal_ * wrapRadPi(heading - stretch_heading_);
    const double tolerance = params_.disturbance_nis * 2.0 * sigma_m * sigma_m + turned * turned;
    return (m.head<2>() - stretch_field_).squaredNorm() > tolerance;
}

bool VehicleLearning::update(const ImuSample& sample, const Vec3& mag_b, bool has_mag, const Vec3& acc_b,
                             const Mat3& c_level, double heading, double yaw_rate, bool at_rest, double dt,
                             double declination) {
    if (!estimate_.running) return false;
    // Process noise: the car's iron drifts.
    const double walk = params_.offset_walk_rel * field_;
    P_.diagonal().segment<3>(kOffset).array() += walk * walk * dt;

    fix_age_ += dt;
    if (sample.has_gnss_velocity) {
        speed_ = sample.gnss_velocity_ne.norm();
        course_ = std::atan2(sample.gnss_velocity_ne.y(), sample.gnss_velocity_ne.x());
        fix_age_ = 0.0;
    }
    direction_.update((c_level * acc_b).head<2>(), yaw_rate, dt, sample.has_gnss_velocity, speed_);
    estimate_.direction = direction_.state();
    const bool fast = fix_age_ <= params_.max_fix_age_s && speed_ >= params_.min_speed_mps &&
                      estimate_.direction == TravelDirectionState::kForward;
    yaw_rate_lp_ += (yaw_rate - yaw_rate_lp_) * std::min(1.0, dt / std::max(params_.yaw_rate_tau_s, 1e-6));
    straight_time_ = fast && std::abs(yaw_rate_lp_) <= params_.max_yaw_rate ? straight_time_ + dt : 0.0;
    estimate_.straight = straight_time_ >= params_.straight_s;

    // The road is taken as level (see the header); where the filter sees the car tilted beyond
    // max_tilt (a ramp, a hard turn) nothing is observed.
    const Vec3& m = mag_b;
    const double tilt = std::acos(std::clamp(c_level(2, 2), -1.0, 1.0));
    bool usable = has_mag && tilt <= params_.max_tilt;
    if (!estimate_.straight) have_stretch_field_ = false;
    if (usable && (disturbed(m) || changedOnStretch(m, heading))) {
        undisturbed_time_ = 0.0;
        ++estimate_.disturbed_readings;
        if (!at_rest) disturbed_time_ += dt;
        if (disturbed_time_ >= params_.relearn_after_s) {
            // Back to the prior's uncertainty: delta was learnt together with the wrong o and A.
            P_ = initial_P_;
            map_changed_ = true;
            disturbed_time_ = 0.0;
            ++estimate_.relearned;
        }
    } else {
        undisturbed_time_ += dt;
        if (usable) disturbed_time_ = 0.0;
    }
    usable = usable && undisturbed_time_ >= params_.holdoff_s;
    bool course_made = false;
    const double sigma_m = params_.mag_noise_rel * field_;

    if (usable && estimate_.straight && sample.has_gnss_velocity) {
        const double course_std = std::max(params_.course_std_floor, params_.gnss_velocity_std / speed_);
        const double magnetic_course = course_ - declination;
        const Eigen::Vector2d e(std::cos(magnetic_course), -std::sin(magnetic_course));
        const Eigen::Vector2d de(-std::sin(magnetic_course), -std::cos(magnetic_course));  // d e / d course
        // h = M e(course - D) + o_xy: linear in the state. In A and delta it is not, and its
        // Jacobian, turning with their estimates along one straight road, observed the delta one
        // heading cannot (simulated seed 901 reversing first: 14 +- 4 deg after 30 s at one
        // heading, 0.45 +- 0.10 deg at the end, where it is 0).
        Eigen::Matrix<double, 2, kStates> H = Eigen::Matrix<double, 2, kStates>::Zero();
        H.block<2, 2>(0, kOffset).setIdentity();
        H.block<1, 2>(0, kMap) = e.transpose();
        H.block<1, 2>(1, kMap + 2) = e.transpose();
        const Eigen::Matrix2d mm = map();
        const Eigen::Vector2d turn = mm * de;  // d h / d course
        const Eigen::Matrix2d R = sigma_m * sigma_m * Eigen::Matrix2d::Identity() +
                                  course_std * course_std * turn * turn.transpose();
        const Eigen::Vector2d z = m.head<2>() - (mm * e + x_.segment<2>(kOffset));
        if (applyUpdate<2>(H, R, z)) misalignment_observed_ = true;
        last_course_ = course_;
        last_course_variance_ = course_std * course_std;
        ++estimate_.course_updates;
        course_made = true;
    }

    if (!have_circle_heading_) {
        last_circle_heading_ = heading;
        have_circle_heading_ = true;
    }
    if (usable && std::abs(wrapRadPi(heading - last_circle_heading_)) >= params_.circle_step_rad) {
        last_circle_heading_ = heading;
        const double sigma_c = params_.circle_noise_rel * field_;
        Eigen::Matrix<double, 1, kStates> H;
        const double r = levelNorm(m, H);  // the corrected level field's norm
        if (r > 0.1 * horizontal_) {
            Eigen::Matrix<double, 1, 1> R, z;
            R(0) = sigma_c * sigma_c;
            z(0) = horizontal_ - r;
            if (applyUpdate<1>(H, R, z) && !misalignment_observed_) holdMisalignmentAtPrior();
            ++estimate_.circle_updates;
        }
    }
    vertical_time_ += dt;
    if (usable && !at_rest && vertical_known_ && vertical_time_ >= params_.vertical_interval_s) {
        vertical_time_ = 0.0;
        Eigen::Matrix<double, 1, kStates> H = Eigen::Matrix<double, 1, kStates>::Zero();
        H(0, kOffset + 2) = 1.0;
        Eigen::Matrix<double, 1, 1> R, z;
        const double sigma_z = params_.vertical_noise_rel * field_;
        R(0) = sigma_z * sigma_z;
        z(0) = m.z() - vertical_ - x_(kOffset + 2);
        applyUpdate<1>(H, R, z);
    }
    refreshEstimate();
    return course_made;
}

void VehicleLearning::refreshEstimate() {
    estimate_.offset_b = x_.segment<3>(kOffset);
    estimate_.offset_std_b = P_.diagonal().segment<3>(kOffset).cwiseMax(0.0).cwiseSqrt();
    // P_o's largest eigenvalue: the level offset's variance in its worst direction (the offsets'
    // walk moves it on every sample).
    const Eigen::Matrix2d P_o = P_.block<2, 2>(kOffset, kOffset);
    const double split = P_o(0, 0) - P_o(1, 1);
    const double offset_var =
        std::max(0.0, 0.5 * (P_o.trace() + std::sqrt(split * split + 4.0 * P_o(0, 1) * P_o(0, 1))));
    if (map_changed_) {  // also set whenever x_ moved: what depends on the state alone is here
        // A and delta and their covariance, to first order, from M's.
        const Decomposition d = decompose();
        soft_iron_ = d.a;
        const Eigen::Matrix4d covariance = d.jacobian * P_.block<4, 4>(kMap, kMap) * d.jacobian.transpose();
        const Eigen::Matrix2d k = A().inverse();
        estimate_.soft_iron = Eigen::Vector3d(k(0, 0), 0.5 * (k(0, 1) + k(1, 0)), k(1, 1));
        estimate_.soft_iron_std = covariance.diagonal().head<3>().cwiseMax(0.0).cwiseSqrt();
        estimate_.misalignment = d.delta;
        estimate_.misalignment_std = std::sqrt(std::max(0.0, covariance(3, 3)));
        // An offset o turns a level field of H by up to asin(|o| / H) (any angle once |o| >= H),
        // a soft iron A by up to about its largest eigenvalue of A - I. |o| is taken one std up:
        // asin grows without bound as |o| nears H, where the estimate alone says far too little.
        const double offset_ratio =
            horizontal_ > 0.0 ? (x_.segment<2>(kOffset).norm() + std::sqrt(offset_var)) / horizontal_ : 1e9;
        const double mean_dev = 0.5 * (soft_iron_(0) + soft_iron_(2)) - 1.0;
        const double half_split = 0.5 * (soft_iron_(0) - soft_iron_(2));
        const double soft_dev =
            std::abs(mean_dev) + std::sqrt(half_split * half_split + soft_iron_(1) * soft_iron_(1));
        estimate_.uncorrected_heading_error =
            offset_ratio < 1.0 ? std::min(std::numbers::pi, std::asin(offset_ratio) + soft_dev)
                               : std::numbers::pi;
        map_changed_ = false;
    }
    // A horizontal offset error db turns the heading by up to |db| / H; a soft-iron error dk by
    // up to about dk. The worst direction of each, together.
    const double soft_var = estimate_.soft_iron_std.cwiseAbs2().maxCoeff();
    estimate_.predicted_heading_std =
        horizontal_ > 0.0 ? std::sqrt(offset_var / (horizontal_ * horizontal_) + soft_var) : 1e9;
}

VehicleCorrection VehicleLearning::correction(const Mat3& mounting) const {
    VehicleCorrection c;
    c.valid = true;
    c.soft_iron_b = prior_soft_iron_b_;
    c.soft_iron_b.block<2, 2>(0, 0) = A().inverse();
    c.offset_b = estimate_.offset_b;
    c.offset_std_b = estimate_.offset_std_b;
    c.soft_iron_std = estimate_.soft_iron_std;
    c.mounting = mounting;
    c.predicted_heading_std = estimate_.predicted_heading_std;
    c.vertical_from_reference = vertical_known_;
    c.source = VehicleCorrectionSource::kLearnt;
    c.misalignment = estimate_.misalignment;
    c.misalignment_std = estimate_.misalignment_std;
    return c;
}

}  // namespace maghead::estimation
