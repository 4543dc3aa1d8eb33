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
    quality_ = judgedQuality();
    last_rejected_ = false;
    last_nis_ = 0.0;
    updated_ = false;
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
    if (maxHardIronStd() > params_.converged_std_rel * state_.field_scale)
        return OnlineHardIronQuality::kLowCoverage;
    if (state_.mean_nis > params_.residual_nis) return OnlineHardIronQuality::kHighResidual;
    return OnlineHardIronQuality::kConverged;
}

OnlineHardIronQuality OnlineHardIron::judgedQuality() const {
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
    State& s = state_;
    s.pending_dt += dt;
    if (at_rest) return;  // h held, F = I: only the random walks, added at the next update
    const Vec3 step = (gyr - s.gyr_bias) * dt;
    // The field turns against the sensor: h_{k+1} = R(step)^T h_k, composed since the last update.
    s.pending_rotation = quatFromRotationVector(-step) * s.pending_rotation;
    const Eigen::Vector4d q = s.pending_rotation.coeffs();
    s.pending_moments.noalias() += (dt * q) * q.transpose();
    s.pending_turn_time += dt;
    s.pending_turn = true;
    // The angle noise of step k turns h_k across itself; carried to now by the same rotation
    // that carries h_k to h, it stays var (|h|^2 I - h h^T): one scalar sums it exactly.
    s.pending_angle_var += params_.gyr_noise_density * params_.gyr_noise_density * dt +
                           params_.gyr_scale_error * params_.gyr_scale_error * step.squaredNorm();
}

OnlineHardIron::State OnlineHardIron::propagated() const {
    State s = state_;
    applyPropagation(s);
    return s;
}

void OnlineHardIron::applyPropagation(State& s) const {
    const double scale = s.field_scale;
    Covariance& P = s.P;
    if (s.pending_turn) {
        const Mat3 Rt = normalizedQuat(s.pending_rotation).toRotationMatrix();
        s.field_s = Rt * s.field_s;
        // S^T = sum dt C_k, each C_k = R(q_k) taken as linear in q_k q_k^T (R's unit-q form).
        const Eigen::Matrix4d& m = s.pending_moments;  // indices 0..3: x y z w
        const double t = s.pending_turn_time;
        Mat3 S;
        S << t - 2.0 * (m(1, 1) + m(2, 2)), 2.0 * (m(0, 1) + m(2, 3)), 2.0 * (m(0, 2) - m(1, 3)),
            2.0 * (m(0, 1) - m(2, 3)), t - 2.0 * (m(0, 0) + m(2, 2)), 2.0 * (m(1, 2) + m(0, 3)),
            2.0 * (m(0, 2) + m(1, 3)), 2.0 * (m(1, 2) - m(0, 3)), t - 2.0 * (m(0, 0) + m(1, 1));
        const Mat3 F_hbg = -skew(s.field_s) * (Rt * S);
        // P <- F P F^T with F = [[Rt 0 F_hbg]; [0 I 0]; [0 0 I]], blockwise: only the h rows
        // and columns change. With r = the new h rows of F P (3 x 9):
        // P_hh = r_h Rt^T + r_g F_hbg^T, P_hb = r_b, P_hg = r_g, and the mirror images.
        Eigen::Matrix<double, 3, kStates> r;
        r.noalias() = Rt.lazyProduct(P.topRows<3>());
        r.noalias() += F_hbg.lazyProduct(P.bottomRows<3>());
        Mat3 P_hh;
        P_hh.noalias() = r.leftCols<3>().lazyProduct(Rt.transpose());
        P_hh.noalias() += r.rightCols<3>().lazyProduct(F_hbg.transpose());
        P.block<3, 3>(0, 0) = P_hh;
        P.block<3, 6>(0, 3) = r.rightCols<6>();
        P.block<6, 3>(3, 0) = r.rightCols<6>().transpose();
        const Vec3& h = s.field_s;
        P.block<3, 3>(0, 0).noalias() +=
            s.pending_angle_var * (h.squaredNorm() * Mat3::Identity() - h * h.transpose());
    }
    // Q's random walks are isotropic per block, so the rotations leave them as they are (the
    // bias walk's path into h through F_hbg, of order walk^2 dt^3 |h|^2, is left out).
    const double dt = s.pending_dt;
    P.diagonal().head<3>().array() += std::pow(params_.field_walk_rel * scale, 2) * dt;
    P.diagonal().segment<3>(3).array() += std::pow(params_.hard_iron_walk_rel * scale, 2) * dt;
    P.diagonal().tail<3>().array() += params_.gyr_bias_walk * params_.gyr_bias_walk * dt;
    s.pending_rotation.setIdentity();
    s.pending_moments.setZero();
    s.pending_turn_time = 0.0;
    s.pending_angle_var = 0.0;
    s.pending_dt = 0.0;
    s.pending_turn = false;
}

void OnlineHardIron::restUpdate() {
    // Zero rate, the rest samples' mean: H = [0 0 I], so P H^T is the bias column block. For a
    // constant bias n samples of variance R say what their mean says with R / n.
    State& s = state_;
    const Mat3 R = Mat3::Identity() * s.rest_gyr.meanVariance();
    const Vec3 z = s.rest_gyr.mean() - s.gyr_bias;
    s.rest_gyr.clear();
    const Eigen::Matrix<double, kStates, 3> PHt = s.P.rightCols<3>();
    const auto innov = innovationOf<kStates, 3>(PHt, PHt.bottomRows<3>(), R, z);
    const StateVector dx = kalmanApply<kStates, 3>(s.P, innov);
    s.field_s += dx.segment<3>(0);
    s.hard_iron += dx.segment<3>(3);
    s.gyr_bias += dx.segment<3>(6);
}

void OnlineHardIron::magUpdate(const Vec3& mag, double dt) {
    const double scale = state_.field_scale;
    const double timing = params_.mag_lag_s * last_rate_.norm() * state_.field_s.norm();
    const Mat3 R = Mat3::Identity() * (std::pow(params_.mag_noise_rel * scale, 2) + timing * timing);
    const Vec3 z = mag - state_.field_s - state_.hard_iron;
    // H = [I I 0]: P H^T is the sum of the first two column blocks, H P H^T that of its rows.
    Covariance& P = state_.P;
    const Eigen::Matrix<double, kStates, 3> PHt = P.leftCols<3>() + P.middleCols<3>(3);
    const Mat3 HPHt = PHt.topRows<3>() + PHt.middleRows<3>(3);
    const auto innov = innovationOf<kStates, 3>(PHt, HPHt, R, z);

    last_nis_ = innov.nis;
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
        const StateVector dx = kalmanApply<kStates, 3>(P, innov);
        state_.field_s += dx.segment<3>(0);
        state_.hard_iron += dx.segment<3>(3);
        state_.gyr_bias += dx.segment<3>(6);
        return;
    }
    // Schmidt (consider) update: the gyro bias' uncertainty counts, the bias is not moved.
    Eigen::Matrix<double, kStates, 3> K = PHt * innov.S_inv;
    K.bottomRows<3>().setZero();
    const StateVector dx = K * z;
    const Covariance KPH = K * PHt.transpose();
    P += -KPH - KPH.transpose() + K * innov.S * K.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    state_.field_s += dx.segment<3>(0);
    state_.hard_iron += dx.segment<3>(3);
}

void OnlineHardIron::update(const ImuSample& sample, bool at_rest) {
    updated_ = false;
    if (!state_.initialized) {
        if (!sample.has_mag) return;
        initialize(sample.mag);
        state_.last_time_us = sample.device_time_us;
        quality_ = judgedQuality();
        return;
    }
    double dt = static_cast<double>(sample.device_time_us - state_.last_time_us) * 1e-6;
    state_.last_time_us = sample.device_time_us;
    dt = std::clamp(dt, 0.0, params_.max_dt);

    if (sample.has_gyr) {
        last_rate_ = at_rest ? Vec3::Zero() : Vec3(sample.gyr - state_.gyr_bias);
        propagate(sample.gyr, at_rest, dt);
        if (at_rest) {
            state_.rest_gyr.add(sample.gyr, params_.gyr_rest_std * params_.gyr_rest_std);
            state_.rest_gyr.time += dt;
        }
    }
    state_.time_since_mag += dt;
    const bool due = state_.time_since_mag >= params_.update_interval_s;
    // The rest samples are used at the same pace, and at once when the rest ends.
    const bool rest_due =
        !state_.rest_gyr.empty() && (!at_rest || state_.rest_gyr.time >= params_.update_interval_s);
    if (!(sample.has_mag && due) && !rest_due) return;
    applyPropagation(state_);
    if (rest_due) restUpdate();
    if (sample.has_mag && due) {
        const double interval = state_.time_since_mag;
        magUpdate(sample.mag, interval);
        state_.time_since_mag = 0.0;
        updated_ = true;
        state_.settled_time =
            conditions() == OnlineHardIronQuality::kConverged ? state_.settled_time + interval : 0.0;
    }
    quality_ = judgedQuality();
}

}  // namespace maghead::estimation
