#include "estimation/heading_filter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "common/angles.hpp"
#include "estimation/kalman.hpp"

namespace maghead::estimation {

namespace {
constexpr int kPhi = 0;
constexpr int kBias = 3;
constexpr int kVel = 6;
using Mat33 = Eigen::Matrix<double, 3, 3>;
using Vec3z = Eigen::Matrix<double, 3, 1>;
}  // namespace

const char* toString(MagStatus status) {
    switch (status) {
        case MagStatus::kUsed:
            return "used";
        case MagStatus::kNoSample:
            return "no_sample";
        case MagStatus::kRejectedNorm:
            return "rejected_norm";
        case MagStatus::kRejectedDip:
            return "rejected_dip";
        case MagStatus::kRejectedInnovation:
            return "rejected_innovation";
        case MagStatus::kNotInitialized:
            return "not_initialized";
        case MagStatus::kWithheld:
            return "withheld";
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
    reacquire_.reset();
    refreshAttitudeMatrix();
    last_mag_status_ = MagStatus::kNoSample;
    last_mag_nis_ = std::numeric_limits<double>::quiet_NaN();
    last_mag_norm_ratio_ = std::numeric_limits<double>::quiet_NaN();
    last_mag_dip_error_ = std::numeric_limits<double>::quiet_NaN();
}

void HeadingFilter::setReference(const HeadingReference& reference) {
    reference_ = reference;
    field_n_ = Vec3(reference.intensity * std::cos(reference.inclination), 0.0,
                    reference.intensity * std::sin(reference.inclination));
    q_declination_ = Quat(Eigen::AngleAxisd(reference.declination, Vec3::UnitZ()));
    const double half_pi = 0.5 * std::numbers::pi;
    const double high = reference.inclination + params_.gate_dip_rad;
    const double low = reference.inclination - params_.gate_dip_rad;
    dip_sin_high_ = high >= half_pi ? 2.0 : std::sin(high);  // 2: no |m| can exceed it
    dip_sin_low_ = low <= -half_pi ? -2.0 : std::sin(low);
}

void HeadingFilter::setState(const State& state) {
    state_ = state;
    refreshAttitudeMatrix();
}

void HeadingFilter::setAttitude(const Quat& q_nb) {
    state_.q_nb = normalizedQuat(q_nb);
    refreshAttitudeMatrix();
}

void HeadingFilter::refreshAttitudeMatrix() {
    c_nb_ = state_.q_nb.toRotationMatrix();
    heading_magnetic_known_ = false;
}

void HeadingFilter::initialize(const Quat& q_nb, std::int64_t time_us) {
    state_ = State{};
    state_.initialized = true;
    setAttitude(q_nb);
    state_.last_time_us = time_us;
    Covariance& P = state_.P;
    P.setZero();
    const double tilt2 = params_.initial_tilt_std * params_.initial_tilt_std;
    P(0, 0) = tilt2;
    P(1, 1) = tilt2;
    P(2, 2) = params_.initial_heading_std * params_.initial_heading_std;
    P.block<3, 3>(kBias, kBias).diagonal().setConstant(params_.initial_bias_std * params_.initial_bias_std);
    if (usesVelocity())
        P.block<2, 2>(kVel, kVel)
            .diagonal()
            .setConstant(params_.free_velocity_std * params_.free_velocity_std);
}

void HeadingFilter::bridgeGap(double gap_s) {
    if (!state_.initialized || !(gap_s > 0.0)) return;
    // The batches hold residuals from before the gap, against an attitude that no longer holds.
    state_.mag.clear();
    state_.free_acc.clear();
    state_.rest_gyr.clear();
    state_.rest_acc.clear();
    state_.rest_time = 0.0;
    Covariance& P = state_.P;
    const double turned = params_.gap_rate_std * gap_s;
    const double heading_var = P(kPhi + 2, kPhi + 2) + turned * turned;
    if (heading_var > params_.initial_heading_std * params_.initial_heading_std) {
        // Unknown again: start from the next reading, keeping what is known of the gyro bias.
        const Vec3 bias = state_.residual_gyr_bias;
        const Mat3 P_bias = P.block<3, 3>(kBias, kBias);
        reacquire_ = {bias, P_bias};
        state_.initialized = false;
        return;
    }
    P.diagonal().head<3>().array() +=
        turned * turned + params_.gyr_noise_density * params_.gyr_noise_density * gap_s;
    P.diagonal().segment<3>(kBias).array() += params_.gyr_bias_walk * params_.gyr_bias_walk * gap_s;
    if (usesVelocity()) {  // what the accelerometer would have integrated is lost: v unknown again
        state_.velocity.setZero();
        P.middleRows<2>(kVel).setZero();
        P.middleCols<2>(kVel).setZero();
        P.block<2, 2>(kVel, kVel)
            .diagonal()
            .setConstant(params_.free_velocity_std * params_.free_velocity_std);
    }
}

Quat HeadingFilter::attitudeTrue() const {
    return normalizedQuat(q_declination_ * state_.q_nb);
}

double HeadingFilter::headingMagnetic() const {
    // Asked for more than once a sample in vehicle mode (the output, the learning): one atan2.
    if (!heading_magnetic_known_) {
        heading_magnetic_ = headingOf(c_nb_);
        heading_magnetic_known_ = true;
    }
    return heading_magnetic_;
}

double HeadingFilter::headingTrue() const {
    return maghead::wrapRadPi(headingMagnetic() + reference_.declination);
}

Eigen::Matrix<double, 1, 3> HeadingFilter::headingJacobian() const {
    // psi = atan2(c_y, c_x) with c = C e1 and dc = phi x c:
    // d psi = (phi_z h^2 - c_z (c_x phi_x + c_y phi_y)) / h^2, h^2 = c_x^2 + c_y^2.
    const Vec3 c = c_nb_.col(0);
    const double h2 = std::max(c.x() * c.x() + c.y() * c.y(), 1e-9);
    Eigen::Matrix<double, 1, 3> J;
    const double k = -c.z() / h2;
    J << k * c.x(), k * c.y(), 1.0;
    return J;
}

double HeadingFilter::headingVariance() const {
    const Eigen::Matrix<double, 1, 3> J = headingJacobian();
    return std::max(0.0, (J * state_.P.block<3, 3>(kPhi, kPhi) * J.transpose())(0, 0));
}

double HeadingFilter::headingStd() const {
    return std::sqrt(headingVariance());
}

double HeadingFilter::roll() const {
    return rollOf(c_nb_);
}
double HeadingFilter::pitch() const {
    return pitchOf(c_nb_);
}

double HeadingFilter::rollStd() const {
    const Vec3 axis = c_nb_.col(0);  // roll turns about body x
    return std::sqrt(std::max(0.0, axis.dot(state_.P.block<3, 3>(kPhi, kPhi) * axis)));
}

double HeadingFilter::pitchStd() const {
    const Vec3 axis = c_nb_.col(1);  // pitch turns about body y
    return std::sqrt(std::max(0.0, axis.dot(state_.P.block<3, 3>(kPhi, kPhi) * axis)));
}

void HeadingFilter::propagate(const Vec3& gyr_b, double dt) {
    State& s = state_;
    // P <- F P F^T + Q with F = [[I, A, 0], [0, I, 0], [0, 0, I]], A = -C dt, blockwise on the
    // 3x3 blocks: P_ab <- P_ab + A P_bb, P_aa <- P_aa + A P_ba + P_ab(new) A^T, P_av <- P_av +
    // A P_bv, the rest unchanged.
    Covariance& P = s.P;
    const Mat3 A = -c_nb_ * dt;
    Mat3 P_ab = P.block<3, 3>(kPhi, kBias);
    P_ab.noalias() += A.lazyProduct(P.block<3, 3>(kBias, kBias));
    Mat3 P_aa = P.block<3, 3>(kPhi, kPhi);
    P_aa.noalias() += A.lazyProduct(P.block<3, 3>(kBias, kPhi));
    P_aa.noalias() += P_ab.lazyProduct(A.transpose());
    P.block<3, 3>(kPhi, kPhi) = 0.5 * (P_aa + P_aa.transpose());
    P.block<3, 3>(kPhi, kBias) = P_ab;
    P.block<3, 3>(kBias, kPhi) = P_ab.transpose();
    Eigen::Matrix<double, 3, 2> P_av = P.block<3, 2>(kPhi, kVel);
    P_av.noalias() += A.lazyProduct(P.block<3, 2>(kBias, kVel));
    P.block<3, 2>(kPhi, kVel) = P_av;
    P.block<2, 3>(kVel, kPhi) = P_av.transpose();
    if (usesVelocity()) {
        // Then F_v = I + E_v: the velocity error dv = v_true - v grows with the tilt error,
        // d(dv)/dt = (phi x f_n)_xy, with f_n ~ -g_n: (-g phi_y, g phi_x) (the accelerometer's
        // level H, negated). F_v P F_v^T = P + E P + (E P)^T + E P E^T, where E P = D, the phi
        // rows of P turned into the two velocity rows, and E P E^T touches only P_vv.
        const double gdt = params_.gravity * dt;
        Eigen::Matrix<double, 2, kStates> D;
        D.row(0) = -gdt * P.row(kPhi + 1);
        D.row(1) = gdt * P.row(kPhi);
        Eigen::Matrix2d P_vv =
            P.block<2, 2>(kVel, kVel) + D.middleCols<2>(kVel) + D.middleCols<2>(kVel).transpose();
        P_vv(0, 0) -= gdt * D(0, kPhi + 1);
        P_vv(0, 1) += gdt * D(0, kPhi);
        P_vv(1, 0) -= gdt * D(1, kPhi + 1);
        P_vv(1, 1) += gdt * D(1, kPhi);
        P.middleRows<2>(kVel) += D;
        P.middleCols<2>(kVel) += D.transpose();
        P.block<2, 2>(kVel, kVel) = 0.5 * (P_vv + P_vv.transpose());
        P.diagonal().segment<2>(kVel).array() += params_.free_acc_std * params_.free_acc_std * dt;
    }
    const double qa = params_.gyr_noise_density * params_.gyr_noise_density * dt;
    const double qb = params_.gyr_bias_walk * params_.gyr_bias_walk * dt;
    P.diagonal().segment<3>(kPhi).array() += qa;
    P.diagonal().segment<3>(kBias).array() += qb;
    setAttitude(s.q_nb * quatFromRotationVector((gyr_b - s.residual_gyr_bias) * dt));
}

HeadingFilter::State HeadingFilter::injected(const StateVector& dx) const {
    State s = state_;
    s.q_nb = (quatFromRotationVector(dx.segment<3>(kPhi)) * s.q_nb).normalized();
    s.residual_gyr_bias += dx.segment<3>(kBias);
    s.velocity += dx.segment<2>(kVel);
    return s;
}

template <int M>
void HeadingFilter::applyUpdate(const KalmanInnovation<kStates, M>& innovation) {
    if (!innovation.ok) return;
    const double variance_before = state_.carried_heading_var > 0.0 ? headingVariance() : 0.0;
    const StateVector dx = kalmanApply<kStates, M>(state_.P, innovation);
    const Vec3 dphi = dx.template segment<3>(kPhi);
    // exp(dphi), exact for any angle: [1, dphi/2] turns by 2 atan(|dphi| / 2), far short of a
    // large correction (a heading set by a GNSS course from 180 deg off) while P says it is done.
    setAttitude(quatFromRotationVector(dphi) * state_.q_nb);
    state_.residual_gyr_bias += dx.template segment<3>(kBias);
    state_.velocity += dx.template segment<2>(kVel);
    resetAttitudeCovariance<kStates>(state_.P, kPhi, dphi);
    // Residuals waiting in a batch were taken against the attitude before this correction:
    // z = H phi and phi is now phi - dphi, so each loses H dphi (first order).
    state_.mag.correct(field_n_.cross(dphi));
    state_.free_acc.correct(accLevelJacobian() * dphi.head<2>());
    state_.rest_acc.correct(accLevelJacobian() * dphi.head<2>());
    state_.rest_gyr.correct(dx.template segment<3>(kBias));  // z = w - b_r: H = [0 I 0]
    if (variance_before > 0.0) {
        const double left = std::min(1.0, headingVariance() / variance_before);
        state_.carried_heading_var *= left * left;
    }
}

bool HeadingFilter::updateHeading(double heading_magnetic, double variance, double nis_threshold,
                                  double shared_variance) {
    if (!state_.initialized) return false;
    Eigen::Matrix<double, 1, 1> z, R;
    z(0) = wrapRadPi(heading_magnetic - headingMagnetic());
    R(0) = variance;
    const KalmanInnovation<kStates, 1> in =
        innovation<kStates, 1, 3>(state_.P, kPhi, headingJacobian(), R, z);
    if (!in.ok || in.nis > nis_threshold) return false;
    const double variance_before = headingVariance();
    applyUpdate<1>(in);  // scales the carried std by 1 - K
    if (shared_variance > 0.0 && variance_before > 0.0) {
        const double gain = 1.0 - std::min(1.0, headingVariance() / variance_before);
        const double carried = std::sqrt(state_.carried_heading_var) + gain * std::sqrt(shared_variance);
        state_.carried_heading_var = carried * carried;
    }
    return true;
}

void HeadingFilter::withholdMagnetometer(bool withheld) {
    if (withheld && !state_.mag_withheld) state_.mag.clear();  // taken against a heading led from outside now
    state_.mag_withheld = withheld;
}

void HeadingFilter::absorbHeadingError(double variance) {
    if (!state_.initialized) return;
    constexpr int kHeading = kPhi + 2;  // phi is in n (NED): its down component is the heading
    state_.P(kHeading, kHeading) += state_.carried_heading_var + std::max(variance, 0.0);
    state_.carried_heading_var = 0.0;
}

void HeadingFilter::realignHeading() {
    if (!state_.initialized) return;
    state_.realign_heading = true;
    state_.mag.clear();
    state_.rest_acc.clear();  // (C f)_xy turns with the heading
}

void HeadingFilter::realignOnto(const Vec3& m_n, double sigma) {
    // Turned about the vertical onto the reading, exactly: a linear update of a large heading
    // error would move the tilt by its second order.
    setAttitude(Quat(rotationAboutDown(-std::atan2(m_n.y(), m_n.x()))) * state_.q_nb);
    const double horizontal = std::hypot(m_n.x(), m_n.y());
    const double reading_std = horizontal > 0.0 ? sigma / horizontal : params_.initial_heading_std;
    // Tilt and gyro bias keep their values, not their certainty: they were learnt against the
    // readings as they were before.
    constexpr int kAttitudeAndBias = kBias + 3;
    Covariance& P = state_.P;
    P.topRows<kAttitudeAndBias>().setZero();
    P.leftCols<kAttitudeAndBias>().setZero();
    const double tilt_var = params_.initial_tilt_std * params_.initial_tilt_std;
    const double bias_var = params_.initial_bias_std * params_.initial_bias_std;
    P.diagonal().head<kAttitudeAndBias>() << tilt_var, tilt_var, reading_std * reading_std, bias_var,
        bias_var, bias_var;
    state_.carried_heading_var = 0.0;
    state_.realign_heading = false;
}

Eigen::Matrix2d HeadingFilter::accLevelJacobian() const {
    // In the n frame (z rotated by C, R isotropic so unchanged): z = C f_b - (-g_n) = [(-g_n) x] phi.
    // Its down row is zero in H (tilt cannot change the vertical), so two rows carry it all:
    // z_xy = (C f_b)_xy = [[0, g], [-g, 0]] phi_xy.
    const double g = params_.gravity;
    Eigen::Matrix2d H;
    H << 0.0, g, -g, 0.0;
    return H;
}

void HeadingFilter::accLevelUpdate(const Eigen::Vector2d& z, double variance) {
    const Eigen::Matrix2d R = Eigen::Matrix2d::Identity() * variance;
    applyUpdate<2>(innovation<kStates, 2, 2>(state_.P, kPhi, accLevelJacobian(), R, z));
}

Vec3 HeadingFilter::predictAcc() const {
    return c_nb_.transpose() * Vec3(0.0, 0.0, -params_.gravity);
}

Vec3 HeadingFilter::predictMag() const {
    return c_nb_.transpose() * field_n_;
}

Eigen::Vector2d HeadingFilter::predictLevel() const {
    const Vec3 down_axis = c_nb_.col(2);  // body z in n
    return down_axis.head<2>();
}

Eigen::Matrix<double, 3, HeadingFilter::kStates> HeadingFilter::accJacobian() const {
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.block<3, 3>(0, kPhi) = c_nb_.transpose() * skew(Vec3(0.0, 0.0, -params_.gravity));
    return H;
}

Eigen::Matrix<double, 3, HeadingFilter::kStates> HeadingFilter::magJacobian() const {
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.block<3, 3>(0, kPhi) = c_nb_.transpose() * skew(field_n_);
    return H;
}

Eigen::Matrix<double, 2, HeadingFilter::kStates> HeadingFilter::levelJacobian() const {
    const Vec3 down_axis = c_nb_.col(2);
    Eigen::Matrix<double, 2, kStates> H = Eigen::Matrix<double, 2, kStates>::Zero();
    H.block<2, 3>(0, kPhi) = (-skew(down_axis)).topRows<2>();  // d(phi x u) = -[u x] phi
    return H;
}

void HeadingFilter::reopenHeading() {
    // Zeroing a state's rows and columns and setting its variance keeps P positive definite.
    Covariance& P = state_.P;
    constexpr int kHeading = kPhi + 2;  // phi is in n (NED): its down component is the heading
    P.row(kHeading).setZero();
    P.col(kHeading).setZero();
    P(kHeading, kHeading) = params_.initial_heading_std * params_.initial_heading_std;
    P.middleRows<3>(kBias).setZero();
    P.middleCols<3>(kBias).setZero();
    P.block<3, 3>(kBias, kBias).diagonal().setConstant(params_.initial_bias_std * params_.initial_bias_std);
}

MagStatus HeadingFilter::magUpdate(const Vec3& mag_b, double dt) {
    last_mag_nis_ = std::numeric_limits<double>::quiet_NaN();  // until computed (heading_t.mag_nis)
    const double F = reference_.intensity;
    const double norm = mag_b.norm();
    // What the gates judge, kept for the output: the published diagnostics are the decision's.
    const Vec3 m_n = c_nb_ * mag_b;
    last_mag_norm_ratio_ = F > 0.0 ? norm / F : std::numeric_limits<double>::quiet_NaN();
    last_mag_dip_error_ = norm > 0.0
                              ? std::asin(std::clamp(m_n.z() / norm, -1.0, 1.0)) - reference_.inclination
                              : std::numeric_limits<double>::quiet_NaN();
    state_.since_disturbed += dt;
    if (state_.mag_withheld) return MagStatus::kWithheld;
    if (params_.gate_norm && F > 0.0 && std::abs(norm - F) > params_.gate_norm_rel * F) {
        state_.nis_reject_time = 0.0;
        state_.since_disturbed = 0.0;
        state_.disturbed_reason = MagStatus::kRejectedNorm;
        return MagStatus::kRejectedNorm;
    }
    if (params_.gate_dip && norm > 0.0) {
        // |asin(m_z / |m|) - I| > gate, as bounds on m_z (asin is monotonic): no asin per sample.
        if (m_n.z() > dip_sin_high_ * norm || m_n.z() < dip_sin_low_ * norm) {
            state_.nis_reject_time = 0.0;
            state_.since_disturbed = 0.0;
            state_.disturbed_reason = MagStatus::kRejectedDip;
            return MagStatus::kRejectedDip;
        }
    }
    const bool vehicle = params_.mode == MotionMode::kVehicle;
    if (vehicle && state_.since_disturbed < params_.mag_holdoff_s) return state_.disturbed_reason;
    // In the n frame (z rotated by C, R isotropic so unchanged): z = C m_b - m_n = [m_n x] phi.
    const double sigma = params_.mag_noise_rel * (F > 0.0 ? F : norm);
    if (state_.realign_heading) {
        realignOnto(m_n, sigma);
        return MagStatus::kUsed;
    }
    const double dnorm = F > 0.0 ? norm - F : 0.0;
    const double dvert = m_n.z() - field_n_.z();
    const double inflation = vehicle ? params_.mag_disturbance_inflation : 0.0;
    const double variance = sigma * sigma + inflation * (dnorm * dnorm + dvert * dvert);
    const Mat33 R = magCovariance(variance);
    const Vec3z z = m_n - field_n_;
    // NIS of this sample alone: S = H P_aa H^T + R, on the attitude block (H touches only phi).
    Mat33 S_inv;
    last_mag_nis_ = invertSymmetricPositive<3>(magHPHt() + R, S_inv) ? z.dot(S_inv * z) : -1.0;
    if (params_.gate_nis && last_mag_nis_ > params_.gate_nis_threshold) {
        state_.nis_reject_time += dt;
        if (state_.nis_reject_time < params_.nis_lockout_s) return MagStatus::kRejectedInnovation;
        flushMagBatch();  // moves the attitude: this sample's residual is taken again
        reopenHeading();
        state_.nis_reject_time = 0.0;
        applyUpdate<3>(magInnovation(R, c_nb_ * mag_b - field_n_));
        return MagStatus::kUsed;
    }
    state_.nis_reject_time = 0.0;
    state_.mag.add(z, variance);
    if (!(params_.mag_interval_s > 0.0)) flushMagBatch();
    return MagStatus::kUsed;
}

Eigen::Matrix3d HeadingFilter::magCovariance(double variance) const {
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity() * variance;
    if (params_.mode == MotionMode::kFree) {
        const double k = params_.mag_tilt_noise_rel / params_.mag_noise_rel;
        R(0, 0) *= k * k;
        R(2, 2) *= k * k;
    }
    return R;
}

Eigen::Matrix3d HeadingFilter::magHPHt() const {
    // H = [m_n x] with m_n = (h, 0, v) (setReference): six distinct entries, from H's four.
    const double h = field_n_.x(), v = field_n_.z();
    const auto P_aa = state_.P.block<3, 3>(kPhi, kPhi);
    Mat33 S;
    S(0, 0) = v * v * P_aa(1, 1);
    S(0, 1) = S(1, 0) = v * (h * P_aa(1, 2) - v * P_aa(0, 1));
    S(0, 2) = S(2, 0) = -v * h * P_aa(1, 1);
    S(1, 1) = v * v * P_aa(0, 0) - 2.0 * v * h * P_aa(0, 2) + h * h * P_aa(2, 2);
    S(1, 2) = S(2, 1) = h * (v * P_aa(0, 1) - h * P_aa(1, 2));
    S(2, 2) = h * h * P_aa(1, 1);
    return S;
}

KalmanInnovation<HeadingFilter::kStates, 3> HeadingFilter::magInnovation(const Mat33& R,
                                                                         const Vec3& z) const {
    // P H^T with H = [m_n x], m_n = (h, 0, v): three columns of P, scaled and combined.
    const double h = field_n_.x(), v = field_n_.z();
    const Covariance& P = state_.P;
    Eigen::Matrix<double, kStates, 3> PHt;
    PHt.col(0) = -v * P.col(kPhi + 1);
    PHt.col(1) = v * P.col(kPhi) - h * P.col(kPhi + 2);
    PHt.col(2) = h * P.col(kPhi + 1);
    return innovationOf<kStates, 3>(PHt, magHPHt(), R, z);
}

void HeadingFilter::flushMagBatch() {
    ObservationBatch<3>& batch = state_.mag;
    if (!batch.empty()) applyUpdate<3>(magInnovation(magCovariance(batch.meanVariance()), batch.mean()));
    batch.clear();
}

void HeadingFilter::flushFreeAccWindow() {
    ObservationBatch<2>& window = state_.free_acc;
    if (!window.empty() && !state_.free_acc_gross) {
        const double n = static_cast<double>(window.count);
        const double independent = std::min(n, std::max(1.0, window.time / params_.free_acc_correlation_s));
        accLevelUpdate(window.mean(),
                       params_.free_acc_std * params_.free_acc_std + window.spread() / independent);
    }
    window.clear();
    state_.free_acc_gross = false;
    if (usesVelocity()) {  // the motion's velocity is bounded: z = 0 - v = dv + v_true, v_true ~ N(0, std^2)
        const double bound = params_.free_velocity_std;
        const Eigen::Matrix2d R = Eigen::Matrix2d::Identity() * (bound * bound);
        const Eigen::Vector2d z = -state_.velocity;
        applyUpdate<2>(innovation<kStates, 2, 2>(state_.P, kVel, Eigen::Matrix2d::Identity(), R, z));
    }
}

void HeadingFilter::flushRestRate() {
    ObservationBatch<3>& rate = state_.rest_gyr;
    if (rate.empty()) return;
    // Zero rate: H = [0 I], so P H^T is the bias column block.
    const Mat33 R = Mat33::Identity() * rate.meanVariance();
    const Vec3z z = rate.mean();
    rate.clear();  // before the update, which would correct it
    const Eigen::Matrix<double, kStates, 3> PHt = state_.P.middleCols<3>(kBias);
    applyUpdate<3>(innovationOf<kStates, 3>(PHt, PHt.middleRows<3>(kBias), R, z));
}

void HeadingFilter::flushRestLevel() {
    ObservationBatch<2>& level = state_.rest_acc;
    if (level.empty()) return;
    const double variance = level.meanVariance();
    const Eigen::Vector2d z = level.mean();
    level.clear();
    accLevelUpdate(z, variance);
}

MagStatus HeadingFilter::update(const ImuSample& sample, bool at_rest) {
    const Mat3& R_bs = params_.mounting;
    const Vec3 gyr_b = R_bs * (sample.gyr - calibration_.gyr_bias);
    const Vec3 acc_b = R_bs * (sample.acc - calibration_.acc_bias);
    const Vec3 mag_b = R_bs * (sample.mag - calibration_.hard_iron);

    if (state_.initialized && sample.time_gap_us > 0) {
        // An unknown gap (a restart in a file) cannot be bridged: as one longer than any.
        bridgeGap(sample.time_gap_us == kUnknownTimeGapUs ? std::numeric_limits<double>::infinity()
                                                          : static_cast<double>(sample.time_gap_us) * 1e-6);
        state_.last_time_us = sample.device_time_us;  // nothing to integrate across the gap
    }
    if (!state_.initialized) {
        if (sample.has_acc && sample.has_mag) {
            // A vehicle in motion: its acceleration is in the accelerometer, the flat road is the
            // better guess of the tilt (within level_std), the one the level observation makes.
            // Only for a body the accelerometer sees upright: upside down, level means nothing.
            const bool level_start = params_.mode == MotionMode::kVehicle && !at_rest && acc_b.z() < 0.0;
            initialize(attitudeFromAccMag(level_start ? Vec3(0.0, 0.0, -params_.gravity) : acc_b, mag_b),
                       sample.device_time_us);
            if (level_start) {
                const double level2 = params_.level_std * params_.level_std;
                state_.P(0, 0) = std::max(state_.P(0, 0), level2);
                state_.P(1, 1) = std::max(state_.P(1, 1), level2);
            }
            if (reacquire_) {
                state_.residual_gyr_bias = reacquire_->bias;
                state_.P.block<3, 3>(kBias, kBias) = reacquire_->P_bias;
                reacquire_.reset();
            }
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

    // The rest has ended: what it gathered is used now.
    if (!at_rest && !(state_.rest_gyr.empty() && state_.rest_acc.empty())) {
        flushRestRate();
        flushRestLevel();
        state_.rest_time = 0.0;
    }
    if (at_rest) {
        state_.rest_time += dt;
        // Due now: the zero rate is used before this sample's level residual is taken, which
        // then sees its correction exactly (rest_interval_s 0: the updates of every sample).
        const bool due = state_.rest_time >= params_.rest_interval_s;
        if (sample.has_gyr)
            state_.rest_gyr.add(gyr_b - state_.residual_gyr_bias,
                                params_.gyr_rest_std * params_.gyr_rest_std);
        if (due) flushRestRate();
        if (sample.has_acc)
            state_.rest_acc.add((c_nb_ * acc_b).head<2>(), params_.acc_rest_std * params_.acc_rest_std);
        if (due) {
            flushRestLevel();
            state_.rest_time = 0.0;
        }
        if (usesVelocity()) {  // at rest the velocity is zero, and known
            state_.velocity.setZero();
            state_.P.middleRows<2>(kVel).setZero();
            state_.P.middleCols<2>(kVel).setZero();
        }
    } else if (params_.mode == MotionMode::kVehicle) {
        state_.level_time += dt;
        if (state_.level_time >= params_.level_interval_s) {
            state_.level_time = 0.0;
            const Eigen::Matrix2d R = Eigen::Matrix2d::Identity() * (params_.level_std * params_.level_std);
            const Eigen::Vector2d z = -predictLevel();
            const Eigen::Matrix<double, 2, 3> H = (-skew(c_nb_.col(2))).topRows<2>();
            applyUpdate<2>(innovation<kStates, 2, 3>(state_.P, kPhi, H, R, z));
        }
    } else if (sample.has_acc) {
        const bool near_gravity = std::abs(acc_b.norm() - params_.gravity) < params_.free_acc_norm_tolerance;
        const bool slow = (gyr_b - state_.residual_gyr_bias).norm() < params_.free_max_rate;
        ObservationBatch<2>& window = state_.free_acc;
        const Eigen::Vector2d level = (c_nb_ * acc_b).head<2>();
        // Every sample goes into the window and the velocity: a mean over some of them is no
        // longer Delta v / T (flushFreeAccWindow). A gross one drops the whole window.
        window.add(level, 0.0);  // R: flushFreeAccWindow
        if (!(near_gravity && slow)) state_.free_acc_gross = true;
        if (usesVelocity()) state_.velocity += level * dt;
        window.time += dt;
        if (window.time >= params_.free_acc_interval_s) flushFreeAccWindow();
    }

    last_mag_status_ = sample.has_mag ? magUpdate(mag_b, dt) : MagStatus::kNoSample;
    state_.mag.time += dt;
    if (state_.mag.time >= params_.mag_interval_s) flushMagBatch();
    return last_mag_status_;
}

}  // namespace maghead::estimation
