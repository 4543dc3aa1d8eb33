#include "estimation/heading_filter.hpp"

#include <algorithm>
#include <cmath>

#include "common/angles.hpp"
#include "estimation/kalman.hpp"

namespace maghead::estimation {

namespace {
constexpr int kPhi = 0;
constexpr int kBias = 3;
using Mat33 = Eigen::Matrix<double, 3, 3>;
using Vec3z = Eigen::Matrix<double, 3, 1>;
}  // namespace

const char* toString(MagStatus status) {
    switch (status) {
        case MagStatus::kUsed: return "used";
        case MagStatus::kNoSample: return "no_sample";
        case MagStatus::kRejectedNorm: return "rejected_norm";
        case MagStatus::kRejectedDip: return "rejected_dip";
        case MagStatus::kRejectedInnovation: return "rejected_innovation";
        case MagStatus::kNotInitialized: return "not_initialized";
    }
    return "unknown";
}

HeadingFilter::HeadingFilter(const HeadingFilterParams& params) : params_(params) {
    q_bs_ = Quat(params_.mounting).normalized();
    setReference(reference_);
    reset();
}

void HeadingFilter::reset() {
    state_ = State{};
    last_mag_status_ = MagStatus::kNoSample;
    last_mag_nis_ = 0.0;
}

void HeadingFilter::setReference(const HeadingReference& reference) {
    reference_ = reference;
    field_n_ = Vec3(reference.intensity * std::cos(reference.inclination), 0.0,
                    reference.intensity * std::sin(reference.inclination));
}

void HeadingFilter::initialize(const Quat& q_nb, std::int64_t time_us) {
    state_ = State{};
    state_.initialized = true;
    state_.q_nb = q_nb.normalized();
    state_.last_time_us = time_us;
    Covariance& P = state_.P;
    P.setZero();
    const double tilt2 = params_.initial_tilt_std * params_.initial_tilt_std;
    P(0, 0) = tilt2;
    P(1, 1) = tilt2;
    P(2, 2) = params_.initial_heading_std * params_.initial_heading_std;
    P.block<3, 3>(kBias, kBias).diagonal().setConstant(params_.initial_bias_std *
                                                       params_.initial_bias_std);
}

Quat HeadingFilter::attitudeTrue() const {
    return (Quat(rotationAboutDown(reference_.declination)) * state_.q_nb).normalized();
}

Quat HeadingFilter::sensorAttitudeTrue() const { return (attitudeTrue() * q_bs_).normalized(); }

double HeadingFilter::headingMagnetic() const { return headingOf(state_.q_nb.toRotationMatrix()); }

double HeadingFilter::headingTrue() const {
    return maghead::wrapRadPi(headingMagnetic() + reference_.declination);
}

Eigen::Matrix<double, 1, 3> HeadingFilter::headingJacobian() const {
    // psi = atan2(c_y, c_x) with c = C e1 and dc = phi x c:
    // d psi = (phi_z h^2 - c_z (c_x phi_x + c_y phi_y)) / h^2, h^2 = c_x^2 + c_y^2.
    const Vec3 c = state_.q_nb.toRotationMatrix().col(0);
    const double h2 = std::max(c.x() * c.x() + c.y() * c.y(), 1e-9);
    Eigen::Matrix<double, 1, 3> J;
    J << -c.z() * c.x() / h2, -c.z() * c.y() / h2, 1.0;
    return J;
}

double HeadingFilter::headingStd() const {
    const Eigen::Matrix<double, 1, 3> J = headingJacobian();
    return std::sqrt(std::max(0.0, (J * state_.P.block<3, 3>(kPhi, kPhi) * J.transpose())(0, 0)));
}

double HeadingFilter::roll() const { return rollOf(state_.q_nb.toRotationMatrix()); }
double HeadingFilter::pitch() const { return pitchOf(state_.q_nb.toRotationMatrix()); }

double HeadingFilter::rollStd() const {
    const Vec3 axis = state_.q_nb.toRotationMatrix().col(0);  // roll turns about body x
    return std::sqrt(std::max(0.0, axis.dot(state_.P.block<3, 3>(kPhi, kPhi) * axis)));
}

double HeadingFilter::pitchStd() const {
    const Vec3 axis = state_.q_nb.toRotationMatrix().col(1);  // pitch turns about body y
    return std::sqrt(std::max(0.0, axis.dot(state_.P.block<3, 3>(kPhi, kPhi) * axis)));
}

void HeadingFilter::propagate(const Vec3& gyr_b, double dt) {
    State& s = state_;
    const Mat3 C = s.q_nb.toRotationMatrix();
    s.q_nb = (s.q_nb * quatFromRotationVector((gyr_b - s.residual_gyr_bias) * dt)).normalized();
    Covariance& P = s.P;
    const Mat3 A = -C * dt;
    const Eigen::Matrix<double, 3, kStates> bias_rows = P.middleRows<3>(kBias);
    P.middleRows<3>(kPhi) += A * bias_rows;
    const Eigen::Matrix<double, kStates, 3> bias_cols = P.middleCols<3>(kBias);
    P.middleCols<3>(kPhi) += bias_cols * A.transpose();
    const double qa = params_.gyr_noise_density * params_.gyr_noise_density * dt;
    const double qb = params_.gyr_bias_walk * params_.gyr_bias_walk * dt;
    P.block<3, 3>(kPhi, kPhi).diagonal().array() += qa;
    P.block<3, 3>(kBias, kBias).diagonal().array() += qb;
}

HeadingFilter::State HeadingFilter::injected(const StateVector& dx) const {
    State s = state_;
    s.q_nb = (quatFromRotationVector(dx.segment<3>(kPhi)) * s.q_nb).normalized();
    s.residual_gyr_bias += dx.segment<3>(kBias);
    return s;
}

template <int M>
void HeadingFilter::applyUpdate(const Eigen::Matrix<double, M, kStates>& H,
                                const Eigen::Matrix<double, M, M>& R,
                                const Eigen::Matrix<double, M, 1>& z) {
    const auto result = kalmanUpdate<kStates, M>(state_.P, H, R, z);
    if (!result.ok) return;
    const Vec3 dphi = result.dx.template segment<3>(kPhi);
    state_.q_nb = (smallAngleQuat(dphi) * state_.q_nb).normalized();
    state_.residual_gyr_bias += result.dx.template segment<3>(kBias);
    resetAttitudeCovariance<kStates>(state_.P, kPhi, dphi);
}

Vec3 HeadingFilter::predictAcc() const {
    return state_.q_nb.toRotationMatrix().transpose() * Vec3(0.0, 0.0, -params_.gravity);
}

Vec3 HeadingFilter::predictMag() const {
    return state_.q_nb.toRotationMatrix().transpose() * field_n_;
}

Eigen::Vector2d HeadingFilter::predictLevel() const {
    const Vec3 down_axis = state_.q_nb.toRotationMatrix().col(2);  // body z in n
    return down_axis.head<2>();
}

Eigen::Matrix<double, 3, HeadingFilter::kStates> HeadingFilter::accJacobian() const {
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.block<3, 3>(0, kPhi) = state_.q_nb.toRotationMatrix().transpose() *
                             skew(Vec3(0.0, 0.0, -params_.gravity));
    return H;
}

Eigen::Matrix<double, 3, HeadingFilter::kStates> HeadingFilter::magJacobian() const {
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.block<3, 3>(0, kPhi) = state_.q_nb.toRotationMatrix().transpose() * skew(field_n_);
    return H;
}

Eigen::Matrix<double, 2, HeadingFilter::kStates> HeadingFilter::levelJacobian() const {
    const Vec3 down_axis = state_.q_nb.toRotationMatrix().col(2);
    Eigen::Matrix<double, 2, kStates> H = Eigen::Matrix<double, 2, kStates>::Zero();
    H.block<2, 3>(0, kPhi) = (-skew(down_axis)).topRows<2>();  // d(phi x u) = -[u x] phi
    return H;
}

MagStatus HeadingFilter::magUpdate(const Vec3& mag_b, double dt) {
    const double F = reference_.intensity;
    const double norm = mag_b.norm();
    if (params_.gate_norm && F > 0.0 && std::abs(norm - F) > params_.gate_norm_rel * F) {
        state_.nis_reject_time = 0.0;
        return MagStatus::kRejectedNorm;
    }
    if (params_.gate_dip && norm > 0.0) {
        const Vec3 m_n = state_.q_nb * mag_b;
        const double dip = std::asin(std::clamp(m_n.z() / norm, -1.0, 1.0));
        if (std::abs(dip - reference_.inclination) > params_.gate_dip_rad) {
            state_.nis_reject_time = 0.0;
            return MagStatus::kRejectedDip;
        }
    }
    const double sigma = params_.mag_noise_rel * (F > 0.0 ? F : norm);
    const Mat33 R = Mat33::Identity() * (sigma * sigma);
    const Vec3z z = mag_b - predictMag();
    const Eigen::Matrix<double, 3, kStates> H = magJacobian();
    last_mag_nis_ = normalisedInnovation<kStates, 3>(state_.P, H, R, z);
    if (params_.gate_nis && last_mag_nis_ > params_.gate_nis_threshold) {
        state_.nis_reject_time += dt;
        if (state_.nis_reject_time < params_.nis_lockout_s) return MagStatus::kRejectedInnovation;
    }
    state_.nis_reject_time = 0.0;
    applyUpdate<3>(H, R, z);
    return MagStatus::kUsed;
}

MagStatus HeadingFilter::update(const ImuSample& sample, bool at_rest) {
    const Mat3& R_bs = params_.mounting;
    const Vec3 gyr_b = R_bs * (sample.gyr - calibration_.gyr_bias);
    const Vec3 acc_b = R_bs * (sample.acc - calibration_.acc_bias);
    const Vec3 mag_b = R_bs * (sample.mag - calibration_.hard_iron);

    if (!state_.initialized) {
        if (sample.has_acc && sample.has_mag) {
            initialize(attitudeFromAccMag(acc_b, mag_b), sample.device_time_us);
            last_mag_status_ = MagStatus::kNotInitialized;
        } else {
            last_mag_status_ = sample.has_mag ? MagStatus::kNotInitialized : MagStatus::kNoSample;
        }
        return last_mag_status_;
    }

    double dt = static_cast<double>(sample.device_time_us - state_.last_time_us) * 1e-6;
    state_.last_time_us = sample.device_time_us;
    if (!(dt > 0.0)) dt = 0.0;
    dt = std::min(dt, params_.max_dt);
    if (sample.has_gyr && dt > 0.0) propagate(gyr_b, dt);

    if (at_rest) {
        if (sample.has_gyr) {
            Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
            H.block<3, 3>(0, kBias).setIdentity();
            const Mat33 R = Mat33::Identity() * (params_.gyr_rest_std * params_.gyr_rest_std);
            const Vec3z z = gyr_b - state_.residual_gyr_bias;
            applyUpdate<3>(H, R, z);
        }
        if (sample.has_acc) {
            const Mat33 R = Mat33::Identity() * (params_.acc_rest_std * params_.acc_rest_std);
            const Vec3z z = acc_b - predictAcc();
            applyUpdate<3>(accJacobian(), R, z);
        }
    } else if (params_.mode == MotionMode::kVehicle) {
        const Eigen::Matrix2d R = Eigen::Matrix2d::Identity() * (params_.level_std * params_.level_std);
        const Eigen::Vector2d z = -predictLevel();
        applyUpdate<2>(levelJacobian(), R, z);
    } else if (sample.has_acc) {
        const bool near_gravity =
            std::abs(acc_b.norm() - params_.gravity) < params_.free_acc_norm_tolerance;
        const bool slow = (gyr_b - state_.residual_gyr_bias).norm() < params_.free_max_rate;
        if (near_gravity && slow) {
            const Mat33 R = Mat33::Identity() * (params_.free_acc_std * params_.free_acc_std);
            const Vec3z z = acc_b - predictAcc();
            applyUpdate<3>(accJacobian(), R, z);
        }
    }

    last_mag_status_ = sample.has_mag ? magUpdate(mag_b, dt) : MagStatus::kNoSample;
    return last_mag_status_;
}

}  // namespace maghead::estimation
