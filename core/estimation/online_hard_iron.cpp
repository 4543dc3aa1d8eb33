#include "estimation/online_hard_iron.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "estimation/kalman.hpp"

namespace maghead::estimation {

const char* toString(OnlineHardIronQuality quality) {
    switch (quality) {
        case OnlineHardIronQuality::kConverged:
            return "converged";
        case OnlineHardIronQuality::kNotInitialized:
            return "not_initialized";
        case OnlineHardIronQuality::kLowCoverage:
            return "low_coverage";
        case OnlineHardIronQuality::kHighResidual:
            return "high_residual";
        case OnlineHardIronQuality::kDisturbed:
            return "disturbed";
        case OnlineHardIronQuality::kSettling:
            return "settling";
    }
    return "unknown";
}

OnlineHardIron::OnlineHardIron(const OnlineHardIronParams& params) : params_(params) {}

void OnlineHardIron::reset() {
    state_ = State{};
    last_rejected_ = false;
    last_nis_ = 0.0;
    last_rate_.setZero();
}

double OnlineHardIron::fieldIntensityStd() const {
    const double norm = state_.field_s.norm();
    if (norm <= 0.0) return 0.0;
    const Vec3 u = state_.field_s / norm;
    return std::sqrt(std::max(0.0, u.dot(state_.P.block<3, 3>(0, 0) * u)));
}

double OnlineHardIron::residualRms() const {
    return std::sqrt(state_.residual_ms);
}

OnlineHardIronQuality OnlineHardIron::conditions() const {
    if (!state_.initialized) return OnlineHardIronQuality::kNotInitialized;
    if (state_.reject_fraction > params_.converged_reject_fraction) return OnlineHardIronQuality::kDisturbed;
    if (hardIronStd().maxCoeff() > params_.converged_std_rel * state_.field_scale)
        return OnlineHardIronQuality::kLowCoverage;
    if (state_.mean_nis > params_.residual_nis) return OnlineHardIronQuality::kHighResidual;
    return OnlineHardIronQuality::kConverged;
}

OnlineHardIronQuality OnlineHardIron::quality() const {
    const OnlineHardIronQuality q = conditions();
    if (q == OnlineHardIronQuality::kConverged && state_.settled_time < params_.settle_s)
        return OnlineHardIronQuality::kSettling;
    return q;
}

void OnlineHardIron::initialize(const Vec3& mag) {
    state_.initialized = true;
    state_.field_scale = params_.nominal_field > 0.0 ? params_.nominal_field : std::max(mag.norm(), 1e-9);
    state_.P.setZero();
    state_.P.block<3, 3>(6, 6) =
        Mat3::Identity() * (params_.initial_gyr_bias_std * params_.initial_gyr_bias_std);
    state_.hard_iron.setZero();
    state_.gyr_bias.setZero();
    state_.residual_ms = 0.0;
    state_.mean_nis = 0.0;
    reacquire(mag);
    state_.reacquisitions = 0;
}

void OnlineHardIron::reacquire(const Vec3& mag) {
    // m~ = h + b_hi stays exactly known; how it splits is open again (the next rotations decide).
    const double scale = state_.field_scale;
    const double var_b = std::pow(params_.initial_hard_iron_rel * scale, 2);
    const double var_m = std::pow(params_.mag_noise_rel * scale, 2);
    state_.field_s = mag - state_.hard_iron;
    state_.P.topRows<6>().setZero();
    state_.P.leftCols<6>().setZero();
    state_.P.block<3, 3>(0, 0) = Mat3::Identity() * (var_b + var_m);
    state_.P.block<3, 3>(3, 3) = Mat3::Identity() * var_b;
    state_.P.block<3, 3>(0, 3) = -Mat3::Identity() * var_b;
    state_.P.block<3, 3>(3, 0) = -Mat3::Identity() * var_b;
    state_.reject_fraction = 0.0;
    state_.settled_time = 0.0;
    ++state_.reacquisitions;
}

void OnlineHardIron::propagate(const Vec3& gyr, bool at_rest, double dt) {
    const double scale = state_.field_scale;
    Covariance Q = Covariance::Zero();
    Mat3 F_hbg = Mat3::Zero();
    Mat3 R_step = Mat3::Identity();
    const Vec3 h = state_.field_s;
    const double h2 = h.squaredNorm();
    if (!at_rest) {
        const Vec3 step = (gyr - state_.gyr_bias) * dt;
        // The field turns against the sensor: h_{k+1} = R(step)^T h_k.
        R_step = quatFromRotationVector(step).toRotationMatrix();
        state_.field_s = R_step.transpose() * h;
        F_hbg = -skew(state_.field_s) * dt;  // d h_{k+1} / d b_g (first order)
        const double angle_var = params_.gyr_noise_density * params_.gyr_noise_density * dt +
                                 std::pow(params_.gyr_scale_error * step.norm(), 2);
        const Vec3 u = h2 > 0.0 ? Vec3(state_.field_s / std::sqrt(h2)) : Vec3::Zero();
        Q.block<3, 3>(0, 0) = angle_var * h2 * (Mat3::Identity() - u * u.transpose());
    }
    Q.block<3, 3>(0, 0) += Mat3::Identity() * (std::pow(params_.field_walk_rel * scale, 2) * dt);
    Q.block<3, 3>(3, 3) = Mat3::Identity() * (std::pow(params_.hard_iron_walk_rel * scale, 2) * dt);
    Q.block<3, 3>(6, 6) = Mat3::Identity() * (params_.gyr_bias_walk * params_.gyr_bias_walk * dt);

    // P <- F P F^T + Q with F = [[R^T 0 F_hbg]; [0 I 0]; [0 0 I]], written blockwise (no 9x9 product).
    Covariance& P = state_.P;
    if (!at_rest) {
        const Mat3 Rt = R_step.transpose();
        // Rows of h: new_h_row = Rt * P_h_row + F_hbg * P_bg_row.
        const Eigen::Matrix<double, 3, kStates> rows = Rt * P.topRows<3>() + F_hbg * P.bottomRows<3>();
        P.topRows<3>() = rows;
        const Eigen::Matrix<double, kStates, 3> cols =
            P.leftCols<3>() * Rt.transpose() + P.rightCols<3>() * F_hbg.transpose();
        P.leftCols<3>() = cols;
    }
    P += Q;
}

void OnlineHardIron::magUpdate(const Vec3& mag, double dt) {
    const double scale = state_.field_scale;
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.block<3, 3>(0, 0).setIdentity();
    H.block<3, 3>(0, 3).setIdentity();
    const double timing = params_.mag_lag_s * last_rate_.norm() * state_.field_s.norm();
    const Mat3 R = Mat3::Identity() * (std::pow(params_.mag_noise_rel * scale, 2) + timing * timing);
    const Vec3 z = mag - state_.field_s - state_.hard_iron;

    last_nis_ = normalisedInnovation<kStates, 3>(state_.P, H, R, z);
    last_rejected_ = !(last_nis_ >= 0.0 && last_nis_ <= params_.gate_nis);
    const double alpha = std::clamp(dt / params_.reject_time_constant_s, 0.0, 1.0);
    state_.reject_fraction += alpha * ((last_rejected_ ? 1.0 : 0.0) - state_.reject_fraction);
    if (last_rejected_) {
        if (state_.reject_fraction > params_.reacquire_fraction) reacquire(mag);
        return;
    }
    const double beta = std::clamp(dt / params_.residual_window_s, 0.0, 1.0);
    state_.residual_ms += beta * (z.squaredNorm() - state_.residual_ms);
    state_.mean_nis += beta * (last_nis_ - state_.mean_nis);

    if (params_.gyr_bias_from_mag) {
        const auto result = kalmanUpdate<kStates, 3>(state_.P, H, R, z);
        if (!result.ok) return;
        state_.field_s += result.dx.segment<3>(0);
        state_.hard_iron += result.dx.segment<3>(3);
        state_.gyr_bias += result.dx.segment<3>(6);
        return;
    }
    // Schmidt (consider) update: the gyro bias' uncertainty counts, the bias is not moved.
    Covariance& P = state_.P;
    const Eigen::Matrix<double, kStates, 3> PHt = P.leftCols<3>() + P.middleCols<3>(3);
    const Mat3 S = PHt.topRows<3>() + PHt.middleRows<3>(3) + R;
    const Eigen::LLT<Mat3> llt(S);
    if (llt.info() != Eigen::Success) return;
    Eigen::Matrix<double, kStates, 3> K = llt.solve(PHt.transpose()).transpose();
    K.bottomRows<3>().setZero();
    const StateVector dx = K * z;
    const Covariance KPH = K * PHt.transpose();
    P += -KPH - KPH.transpose() + K * S * K.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    state_.field_s += dx.segment<3>(0);
    state_.hard_iron += dx.segment<3>(3);
}

void OnlineHardIron::update(const ImuSample& sample, bool at_rest) {
    if (!state_.initialized) {
        if (!sample.has_mag) return;
        initialize(sample.mag);
        state_.last_time_us = sample.device_time_us;
        return;
    }
    double dt = static_cast<double>(sample.device_time_us - state_.last_time_us) * 1e-6;
    state_.last_time_us = sample.device_time_us;
    dt = std::clamp(dt, 0.0, params_.max_dt);

    if (sample.has_gyr) {
        last_rate_ = at_rest ? Vec3::Zero() : Vec3(sample.gyr - state_.gyr_bias);
        propagate(sample.gyr, at_rest, dt);
        if (at_rest) {
            Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
            H.block<3, 3>(0, 6).setIdentity();
            const Mat3 R = Mat3::Identity() * (params_.gyr_rest_std * params_.gyr_rest_std);
            const Vec3 z = sample.gyr - state_.gyr_bias;
            const auto result = kalmanUpdate<kStates, 3>(state_.P, H, R, z);
            if (result.ok) {
                state_.field_s += result.dx.segment<3>(0);
                state_.hard_iron += result.dx.segment<3>(3);
                state_.gyr_bias += result.dx.segment<3>(6);
            }
        }
    }
    state_.time_since_mag += dt;
    if (sample.has_mag) {
        magUpdate(sample.mag, state_.time_since_mag);
        state_.time_since_mag = 0.0;
    }
    state_.settled_time = conditions() == OnlineHardIronQuality::kConverged ? state_.settled_time + dt : 0.0;
}

}  // namespace maghead::estimation
