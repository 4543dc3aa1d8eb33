#include "estimation/hard_iron_filter.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "estimation/kalman.hpp"

namespace maghead::estimation {

namespace {
constexpr int kPhi = 0;
constexpr int kGyrBias = 3;
constexpr int kAccBias = 6;
constexpr int kHardIron = 9;
constexpr int kField = 12;

Vec3 blockStd(const HardIronFilter::Covariance& P, int i0) {
    return P.block<3, 3>(i0, i0).diagonal().cwiseMax(0.0).cwiseSqrt();
}
}  // namespace

HardIronFilter::HardIronFilter(const HardIronFilterParams& params) : params_(params) {
    reset();
}

void HardIronFilter::reset() {
    state_ = State{};
}

Vec3 HardIronFilter::hardIronStd() const {
    return blockStd(state_.P, kHardIron);
}
Vec3 HardIronFilter::gyrBiasStd() const {
    return blockStd(state_.P, kGyrBias);
}
Vec3 HardIronFilter::accBiasStd() const {
    return blockStd(state_.P, kAccBias);
}

double HardIronFilter::fieldIntensityStd() const {
    const double norm = state_.field_g.norm();
    if (norm <= 0.0) return 0.0;
    const Vec3 u = state_.field_g / norm;
    return std::sqrt(std::max(0.0, u.dot(state_.P.block<3, 3>(kField, kField) * u)));
}

double HardIronFilter::inclination() const {
    const Vec3 m = fieldInFilterFrame();
    return std::atan2(m.z(), std::hypot(m.x(), m.y()));
}

double HardIronFilter::frameHeadingOffset() const {
    const Vec3 m = fieldInFilterFrame();
    return std::atan2(m.y(), m.x());
}

Quat HardIronFilter::attitudeMagnetic() const {
    return (Quat(rotationAboutDown(-frameHeadingOffset())) * attitude()).normalized();
}

int HardIronFilter::weakestAxis() const {
    const Eigen::SelfAdjointEigenSolver<Mat3> eig(state_.P.block<3, 3>(kHardIron, kHardIron));
    const Vec3 direction = eig.eigenvectors().col(2).cwiseAbs();  // largest eigenvalue last
    int axis = 0;
    direction.maxCoeff(&axis);
    return axis;
}

void HardIronFilter::initialize(const ImuSample& sample) {
    State& s = state_;
    s = State{};
    s.field_scale = params_.nominal_field > 0.0 ? params_.nominal_field : sample.mag.norm();
    if (!(s.field_scale > 0.0)) s.field_scale = 1.0;
    // Level from the accelerometer; heading from the raw field (only a gauge: any value works).
    s.q_gyro = attitudeFromAccMag(sample.acc, sample.mag);
    s.q_corr = Quat::Identity();
    s.field_g = s.q_gyro * sample.mag;  // all of it is taken as Earth field at first
    s.initialized = true;
    s.last_time_us = sample.device_time_us;

    Covariance& P = s.P;
    P.setZero();
    const double tilt2 = params_.initial_tilt_std * params_.initial_tilt_std;
    P(0, 0) = tilt2;
    P(1, 1) = tilt2;
    P(2, 2) = params_.initial_heading_std * params_.initial_heading_std;
    P.block<3, 3>(kGyrBias, kGyrBias)
        .diagonal()
        .setConstant(params_.initial_gyr_bias_std * params_.initial_gyr_bias_std);
    P.block<3, 3>(kAccBias, kAccBias)
        .diagonal()
        .setConstant(params_.initial_acc_bias_std * params_.initial_acc_bias_std);
    const double hi = params_.initial_hard_iron_rel * s.field_scale;
    const double fi = params_.initial_field_rel * s.field_scale;
    P.block<3, 3>(kHardIron, kHardIron).diagonal().setConstant(hi * hi);
    P.block<3, 3>(kField, kField).diagonal().setConstant(fi * fi);
    // The initial field is the raw reading rotated: b_hi + C^T m_n = m~ exactly, so their errors
    // are anti-correlated (dm_n = -C db_hi); without this the first updates would fight.
    const Mat3 C = s.q_gyro.toRotationMatrix();
    P.block<3, 3>(kField, kField) = C * P.block<3, 3>(kHardIron, kHardIron) * C.transpose();
    P.block<3, 3>(kField, kHardIron) = -C * P.block<3, 3>(kHardIron, kHardIron);
    P.block<3, 3>(kHardIron, kField) = P.block<3, 3>(kField, kHardIron).transpose();
    // Plus an independent part so that m_n is not pinned to the first reading.
    P.block<3, 3>(kField, kField).diagonal().array() += 0.01 * fi * fi;

    if (std::isfinite(params_.reference_vertical)) {  // linear, so applying it once here is exact
        double sigma = params_.reference_vertical_std;
        if (!(sigma > 0.0)) sigma = 0.02 * std::abs(params_.reference_vertical);
        sigma = std::max(sigma, 1e-9 * s.field_scale);
        Eigen::Matrix<double, 1, kStates> H = Eigen::Matrix<double, 1, kStates>::Zero();
        H(0, kField + 2) = 1.0;  // the vertical of the gyro frame = of n (C_c = I here)
        Eigen::Matrix<double, 1, 1> R;
        R(0, 0) = sigma * sigma;
        Eigen::Matrix<double, 1, 1> z;
        z(0) = params_.reference_vertical - s.field_g.z();
        applyUpdate<1>(H, R, z);
    }
}

void HardIronFilter::propagate(const Vec3& gyr, double dt) {
    State& s = state_;
    const Mat3 Cg = s.q_gyro.toRotationMatrix();
    const Mat3 Cc = s.q_corr.toRotationMatrix();
    s.q_gyro = (s.q_gyro * quatFromRotationVector((gyr - s.gyr_bias) * dt)).normalized();

    // F = I except d phi / d db_g = -C dt and d m_g / d db_g = [m_g x] C_g dt.
    // P <- F P F^T + Q, written blockwise (F is sparse: only the phi and m_g rows move).
    Covariance& P = s.P;
    const Mat3 field_skew = skew(s.field_g);
    const Mat3 A_phi = -Cc * Cg * dt;
    const Mat3 A_field = field_skew * Cg * dt;
    const Eigen::Matrix<double, 3, kStates> bias_rows = P.middleRows<3>(kGyrBias);
    P.middleRows<3>(kPhi) += A_phi * bias_rows;
    P.middleRows<3>(kField) += A_field * bias_rows;
    const Eigen::Matrix<double, kStates, 3> bias_cols = P.middleCols<3>(kGyrBias);
    P.middleCols<3>(kPhi) += bias_cols * A_phi.transpose();
    P.middleCols<3>(kField) += bias_cols * A_field.transpose();

    // Gyro noise turns the true frame against the gyro frame: phi += w, m_g -= [m_g x] C_c^T w.
    const double qa = params_.gyr_noise_density * params_.gyr_noise_density * dt;
    const Mat3 Gm = -field_skew * Cc.transpose();
    P.block<3, 3>(kPhi, kPhi).diagonal().array() += qa;
    P.block<3, 3>(kField, kPhi) += qa * Gm;
    P.block<3, 3>(kPhi, kField) += qa * Gm.transpose();
    P.block<3, 3>(kField, kField) += qa * Gm * Gm.transpose();
    const double qbg = params_.gyr_bias_walk * params_.gyr_bias_walk * dt;
    const double qba = params_.acc_bias_walk * params_.acc_bias_walk * dt;
    P.block<3, 3>(kGyrBias, kGyrBias).diagonal().array() += qbg;
    P.block<3, 3>(kAccBias, kAccBias).diagonal().array() += qba;
}

HardIronFilter::State HardIronFilter::injected(const StateVector& dx) const {
    State s = state_;
    s.q_corr = (quatFromRotationVector(dx.segment<3>(kPhi)) * s.q_corr).normalized();
    s.gyr_bias += dx.segment<3>(kGyrBias);
    s.acc_bias += dx.segment<3>(kAccBias);
    s.hard_iron += dx.segment<3>(kHardIron);
    s.field_g += dx.segment<3>(kField);
    return s;
}

template <int M>
void HardIronFilter::applyUpdate(const Eigen::Matrix<double, M, kStates>& H,
                                 const Eigen::Matrix<double, M, M>& R, const Eigen::Matrix<double, M, 1>& z) {
    const auto innov = innovation<kStates, M, kStates>(state_.P, 0, H, R, z);
    if (!innov.ok) return;
    const StateVector dx = kalmanApply<kStates, M>(state_.P, innov);
    State& s = state_;
    const Vec3 dphi = dx.template segment<3>(kPhi);
    s.q_corr = (smallAngleQuat(dphi) * s.q_corr).normalized();
    s.gyr_bias += dx.template segment<3>(kGyrBias);
    s.acc_bias += dx.template segment<3>(kAccBias);
    s.hard_iron += dx.template segment<3>(kHardIron);
    s.field_g += dx.template segment<3>(kField);
    resetAttitudeCovariance<kStates>(s.P, kPhi, dphi);
}

Vec3 HardIronFilter::predictAcc() const {
    const Mat3 C = attitude().toRotationMatrix();
    return C.transpose() * Vec3(0.0, 0.0, -params_.gravity) + state_.acc_bias;
}

Vec3 HardIronFilter::predictMag() const {
    const Mat3 Cg = state_.q_gyro.toRotationMatrix();
    return Cg.transpose() * state_.field_g + state_.hard_iron;
}

Eigen::Matrix<double, 3, HardIronFilter::kStates> HardIronFilter::accJacobian() const {
    const Mat3 C = attitude().toRotationMatrix();
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.block<3, 3>(0, kPhi) = C.transpose() * skew(Vec3(0.0, 0.0, -params_.gravity));
    H.block<3, 3>(0, kAccBias).setIdentity();
    return H;
}

Eigen::Matrix<double, 3, HardIronFilter::kStates> HardIronFilter::magJacobian() const {
    const Mat3 Cg = state_.q_gyro.toRotationMatrix();
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.block<3, 3>(0, kHardIron).setIdentity();
    H.block<3, 3>(0, kField) = Cg.transpose();
    return H;
}

void HardIronFilter::update(const ImuSample& sample, bool at_rest) {
    if (!state_.initialized) {
        if (at_rest && sample.has_acc && sample.has_mag) initialize(sample);
        return;
    }
    double dt = static_cast<double>(sample.device_time_us - state_.last_time_us) * 1e-6;
    state_.last_time_us = sample.device_time_us;
    if (!(dt > 0.0)) dt = 0.0;
    dt = std::min(dt, params_.max_dt);
    // At rest the true rate is zero: hold the gyro frame still (rate = bias estimate) so that
    // gyro noise does not random-walk it; the field in that frame then stays put while it is
    // still poorly known (its Jacobian couples frame drift and field error).
    if (sample.has_gyr && dt > 0.0) propagate(at_rest ? state_.gyr_bias : sample.gyr, dt);
    if (!at_rest) return;

    using Mat33 = Eigen::Matrix<double, 3, 3>;
    using Vec3z = Eigen::Matrix<double, 3, 1>;
    if (sample.has_gyr) {
        Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
        H.block<3, 3>(0, kGyrBias).setIdentity();
        const Mat33 R = Mat33::Identity() * (params_.gyr_rest_std * params_.gyr_rest_std);
        const Vec3z z = sample.gyr - state_.gyr_bias;
        applyUpdate<3>(H, R, z);
    }
    if (sample.has_acc) {
        const Mat33 R = Mat33::Identity() * (params_.acc_rest_std * params_.acc_rest_std);
        const Vec3z z = sample.acc - predictAcc();
        applyUpdate<3>(accJacobian(), R, z);
    }
    if (sample.has_mag) {
        const double sigma = params_.mag_noise_rel * state_.field_scale;
        const Mat33 R = Mat33::Identity() * (sigma * sigma);
        const Vec3z z = sample.mag - predictMag();
        applyUpdate<3>(magJacobian(), R, z);
    }
}

}  // namespace maghead::estimation
