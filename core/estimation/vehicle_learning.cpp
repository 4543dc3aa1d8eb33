#include "estimation/vehicle_learning.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/angles.hpp"
#include "estimation/kalman.hpp"

namespace maghead::estimation {
namespace {

constexpr int kOffset = 0;  // o_x, o_y, o_z
constexpr int kSoft = 3;    // a_xx, a_xy, a_yy
constexpr int kMisalignment = 6;
// rad: the least std a kept misalignment starts with (a mounting settles on its screws); below
// heading_observation_max_misalignment_std's default, so the courses steer the heading from the start.
constexpr double kMisalignmentStdFloor = 0.0087;

}  // namespace

VehicleLearning::VehicleLearning(const VehicleLearningParams& params) : params_(params) {}

void VehicleLearning::start(const VehicleCorrection& prior, double field_intensity, double inclination,
                            bool vertical_known) {
    field_ = field_intensity;
    horizontal_ = field_intensity * std::cos(inclination);
    vertical_ = field_intensity * std::sin(inclination);
    vertical_known_ = vertical_known;
    x_.setZero();
    P_.setZero();
    x_(kSoft) = 1.0;
    x_(kSoft + 2) = 1.0;
    prior_soft_iron_b_ = Mat3::Identity();
    from_calibration_ = prior.valid;
    if (prior.valid) {
        x_.segment<3>(kOffset) = prior.offset_b;
        const Eigen::Matrix2d k = prior.soft_iron_b.topLeftCorner<2, 2>();
        const Eigen::Matrix2d a = k.inverse();
        x_(kSoft) = a(0, 0);
        x_(kSoft + 1) = 0.5 * (a(0, 1) + a(1, 0));
        x_(kSoft + 2) = a(1, 1);
        prior_soft_iron_b_ = prior.soft_iron_b;
        // A fit's own std says what it knew; a floor keeps the learning able to move it.
        const double floor = 0.005 * field_;
        for (int i = 0; i < 3; ++i) {
            const double s = std::max(prior.offset_std_b[i], floor);
            P_(kOffset + i, kOffset + i) = s * s;
            const double soft = std::max(prior.soft_iron_std[i], 0.005);
            P_(kSoft + i, kSoft + i) = soft * soft;
        }
        if (!prior.vertical_from_reference) {
            const double s = params_.initial_offset_rel * field_;
            P_(kOffset + 2, kOffset + 2) = s * s;
        }
    } else {
        const double s = params_.initial_offset_rel * field_;
        P_.diagonal().segment<3>(kOffset).setConstant(s * s);
        P_.diagonal().segment<3>(kSoft).setConstant(params_.initial_soft_iron_std *
                                                    params_.initial_soft_iron_std);
    }
    // A misalignment learnt before (a kept learnt correction) holds while the mounting does.
    double misalignment_std = params_.initial_misalignment_std;
    if (prior.valid && prior.misalignment_std > 0.0) {
        x_(kMisalignment) = prior.misalignment;
        misalignment_std =
            std::min(std::max(prior.misalignment_std, kMisalignmentStdFloor), misalignment_std);
    }
    P_(kMisalignment, kMisalignment) = misalignment_std * misalignment_std;
    speed_ = 0.0;
    fix_age_ = 1e9;
    straight_time_ = 0.0;
    against_time_ = 0.0;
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
    refreshEstimate();
}

Eigen::Matrix2d VehicleLearning::A() const {
    Eigen::Matrix2d a;
    a << x_(kSoft), x_(kSoft + 1), x_(kSoft + 1), x_(kSoft + 2);
    return a;
}

template <int M>
void VehicleLearning::applyUpdate(const Eigen::Matrix<double, M, kStates>& H,
                                  const Eigen::Matrix<double, M, M>& R,
                                  const Eigen::Matrix<double, M, 1>& z) {
    Eigen::Matrix<double, kStates, M> PHt;
    PHt.noalias() = P_.lazyProduct(H.transpose());
    Eigen::Matrix<double, M, M> HPHt;
    HPHt.noalias() = H.lazyProduct(PHt);
    const KalmanInnovation<kStates, M> innovation = innovationOf<kStates, M>(PHt, HPHt, R, z);
    const double gate = M == 1 ? 10.83 : 13.82;  // chi2 at 0.999 for 1 and 2 dof
    if (!innovation.ok || innovation.nis > gate) return;
    x_ += kalmanApply<kStates, M>(P_, innovation);
}

bool VehicleLearning::disturbed(const Vec3& m) const {
    const Eigen::Vector2d d = m.head<2>() - x_.segment<2>(kOffset);
    const Eigen::Matrix2d a_inv = A().inverse();
    const Eigen::Vector2d u = a_inv * d;
    const Eigen::Vector2d w = a_inv * u;
    const double r = u.norm();
    if (!(r > 0.0)) return true;
    Eigen::Matrix<double, 1, kStates> H = Eigen::Matrix<double, 1, kStates>::Zero();
    H.block<1, 2>(0, kOffset) = -w.transpose() / r;
    H(0, kSoft) = -w.x() * u.x() / r;
    H(0, kSoft + 1) = -(w.x() * u.y() + w.y() * u.x()) / r;
    H(0, kSoft + 2) = -w.y() * u.y() / r;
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

bool VehicleLearning::update(const ImuSample& sample, const Vec3& mag_b, bool has_mag, const Mat3& c_level,
                             double heading, double yaw_rate, bool at_rest, double dt, double declination) {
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
    bool fast = fix_age_ <= params_.max_fix_age_s && speed_ >= params_.min_speed_mps;
    if (fast) {
        const double off = wrapRadPi(course_ - declination - x_(kMisalignment) - heading);
        against_time_ = std::abs(off) > 0.5 * std::numbers::pi ? against_time_ + dt : 0.0;
    }
    estimate_.reversing = against_time_ > 0.0 && against_time_ <= params_.max_reverse_s;
    fast = fast && !estimate_.reversing;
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
        const double psi = course_ - declination - x_(kMisalignment);
        const Eigen::Vector2d e(std::cos(psi), -std::sin(psi));
        const Eigen::Vector2d de(-std::sin(psi), -std::cos(psi));  // d e / d psi
        const Eigen::Matrix2d a = A();
        // h = A H e(psi) + o_xy, psi = course - D - delta.
        Eigen::Matrix<double, 2, kStates> H = Eigen::Matrix<double, 2, kStates>::Zero();
        H.block<2, 2>(0, kOffset).setIdentity();
        H(0, kSoft) = horizontal_ * e.x();
        H(0, kSoft + 1) = horizontal_ * e.y();
        H(1, kSoft + 1) = horizontal_ * e.x();
        H(1, kSoft + 2) = horizontal_ * e.y();
        const Eigen::Vector2d turn = horizontal_ * (a * de);  // d h / d psi
        H.col(kMisalignment) = -turn;
        const Eigen::Matrix2d R = sigma_m * sigma_m * Eigen::Matrix2d::Identity() +
                                  course_std * course_std * turn * turn.transpose();
        const Eigen::Vector2d z = m.head<2>() - (horizontal_ * (a * e) + x_.segment<2>(kOffset));
        applyUpdate<2>(H, R, z);
        x_(kMisalignment) = wrapRadPi(x_(kMisalignment));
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
        const Eigen::Vector2d d = m.head<2>() - x_.segment<2>(kOffset);
        const Eigen::Matrix2d a_inv = A().inverse();
        const Eigen::Vector2d u = a_inv * d;  // the corrected level field
        const Eigen::Vector2d w = a_inv * u;
        const double r = u.norm();
        if (r > 0.1 * horizontal_) {
            // r = |A^-1 (m - o)|: dr/do = -u^T A^-1 / r, dr/dA = -(w^T dA u) / r, w = A^-1 u.
            Eigen::Matrix<double, 1, kStates> H = Eigen::Matrix<double, 1, kStates>::Zero();
            H.block<1, 2>(0, kOffset) = -w.transpose() / r;
            H(0, kSoft) = -w.x() * u.x() / r;
            H(0, kSoft + 1) = -(w.x() * u.y() + w.y() * u.x()) / r;
            H(0, kSoft + 2) = -w.y() * u.y() / r;
            Eigen::Matrix<double, 1, 1> R, z;
            R(0) = sigma_c * sigma_c;
            z(0) = horizontal_ - r;
            applyUpdate<1>(H, R, z);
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
    const Eigen::Matrix2d k = A().inverse();
    estimate_.soft_iron = Eigen::Vector3d(k(0, 0), 0.5 * (k(0, 1) + k(1, 0)), k(1, 1));
    estimate_.soft_iron_std = P_.diagonal().segment<3>(kSoft).cwiseMax(0.0).cwiseSqrt();
    estimate_.misalignment = x_(kMisalignment);
    estimate_.misalignment_std = std::sqrt(std::max(0.0, P_(kMisalignment, kMisalignment)));
    // A horizontal offset error db turns the heading by up to |db| / H; a soft-iron error dk by
    // up to about dk. The worst direction of each, together.
    const Eigen::Matrix2d P_o = P_.block<2, 2>(kOffset, kOffset);
    const double offset_var = 0.5 * (P_o.trace() + std::hypot(P_o(0, 0) - P_o(1, 1), 2.0 * P_o(0, 1)));
    const double soft_var = P_.block<3, 3>(kSoft, kSoft).diagonal().maxCoeff();
    estimate_.predicted_heading_std =
        horizontal_ > 0.0 ? std::sqrt(std::max(0.0, offset_var) / (horizontal_ * horizontal_) + soft_var)
                          : 1e9;
    // An offset o turns a level field of H by up to asin(|o| / H) (any angle once |o| >= H), a
    // soft iron A by up to about its largest eigenvalue of A - I.
    const double offset_ratio = horizontal_ > 0.0 ? x_.segment<2>(kOffset).norm() / horizontal_ : 1e9;
    const double mean_dev = 0.5 * (x_(kSoft) + x_(kSoft + 2)) - 1.0;
    const double soft_dev = std::abs(mean_dev) + std::hypot(0.5 * (x_(kSoft) - x_(kSoft + 2)), x_(kSoft + 1));
    estimate_.uncorrected_heading_error = offset_ratio < 1.0
                                              ? std::min(std::numbers::pi, std::asin(offset_ratio) + soft_dev)
                                              : std::numbers::pi;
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
