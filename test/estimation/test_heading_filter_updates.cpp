// The heading filter's updates are written for speed (blockwise propagation, residuals rotated
// into the n frame, H restricted to the states it touches, closed-form S^-1). These tests hold
// each of them against the textbook EKF step computed densely from the filter's own b-frame
// predictions and Jacobians (whose finite-difference test is in test_heading_filter.cpp).
#include <catch2/catch.hpp>
#include <cmath>

#include "common/angles.hpp"
#include "common/rotation.hpp"
#include "estimation/heading_filter.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

using Covariance = HeadingFilter::Covariance;
using StateVector = HeadingFilter::StateVector;

const Mat3 kMounting = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
constexpr int kStates = HeadingFilter::kStates;
constexpr int kBias = 3;
constexpr int kVel = 6;

/// A prior with every state correlated with every other (a random SPD matrix, fixed seed).
Covariance correlatedPrior() {
    std::srand(3);
    const Covariance A = Covariance::Random();
    Covariance P = 1e-3 * (A * A.transpose()) + 1e-4 * Covariance::Identity();
    StateVector scale = StateVector::Ones();
    scale.segment<3>(kBias).setConstant(std::sqrt(1e-3));  // bias variances smaller, as after stage 1
    return scale.asDiagonal() * P * scale.asDiagonal();
}

/// A filter against a unit field of 62 deg dip, started at q_nb.
HeadingFilter startedFilter(const HeadingFilterParams& params, const Quat& q_nb) {
    HeadingFilter filter(params);
    HeadingReference reference;
    reference.intensity = 1.0;
    reference.inclination = degToRad(62.0);
    filter.setReference(reference);
    filter.initialize(q_nb, 1000000);
    return filter;
}

/// velocity: free mode's velocity bound on (free_velocity_std); off, the window and magnetometer
/// updates are tested alone (the velocity update has its own test).
HeadingFilter filterWithPrior(MotionMode mode, double free_acc_interval_s = 0.0, double mag_interval_s = 0.0,
                              bool velocity = false, double rest_interval_s = 0.0) {
    HeadingFilterParams params;
    params.mode = mode;
    if (!velocity) params.free_velocity_std = 0.0;
    params.free_acc_interval_s = free_acc_interval_s;
    params.mag_interval_s = mag_interval_s;
    params.rest_interval_s = rest_interval_s;
    params.level_interval_s = 0.0;  // vehicle mode: the level observation on every sample
    params.gate_nis = false;
    HeadingFilter filter = startedFilter(params, quatFromRotationVector(Vec3(0.2, -0.3, 2.1)));
    HeadingFilter::State s = filter.state();
    s.residual_gyr_bias = Vec3(1e-3, -2e-3, 5e-4);
    s.velocity = Eigen::Vector2d(0.3, -0.2);
    s.P = correlatedPrior();
    filter.setState(s);
    return filter;
}

/// The textbook update on a copy's state: Joseph form, then fold phi into q and reset P.
template <int M>
void textbookUpdate(HeadingFilter& ref, const Eigen::Matrix<double, M, kStates>& H,
                    const Eigen::Matrix<double, M, M>& R, const Eigen::Matrix<double, M, 1>& z) {
    HeadingFilter::State s = ref.state();

    const Eigen::Matrix<double, M, M> S = H * s.P * H.transpose() + R;
    const Eigen::Matrix<double, kStates, M> K = s.P * H.transpose() * S.inverse();
    const StateVector dx = K * z;
    const Covariance I_KH = Covariance::Identity() - K * H;
    Covariance P = I_KH * s.P * I_KH.transpose() + K * R * K.transpose();
    const Vec3 dphi = dx.head<3>();
    Covariance G = Covariance::Identity();
    G.topLeftCorner<3, 3>() += 0.5 * skew(dphi);
    s.P = G * P * G.transpose();
    s.q_nb = (quatFromRotationVector(dphi) * s.q_nb).normalized();  // exp(dphi): exact for any angle
    s.residual_gyr_bias += dx.segment<3>(kBias);
    s.velocity += dx.segment<2>(kVel);
    ref.setState(s);
}

template <int M>
void textbookUpdate(HeadingFilter& ref, const Eigen::Matrix<double, M, kStates>& H, double std,
                    const Eigen::Matrix<double, M, 1>& z) {
    textbookUpdate<M>(ref, H,
                      Eigen::Matrix<double, M, M>(Eigen::Matrix<double, M, M>::Identity() * (std * std)), z);
}

/// The magnetometer's R in the body frame: in n (NED, the field in the north-down plane) its
/// heading row (east) has the variance v, the two rows that see only the tilt
/// (mag_tilt_noise_rel / mag_noise_rel)^2 v in free mode; R_b = C^T R_n C.
Mat3 magBodyCovariance(const HeadingFilter& f, double variance) {
    Vec3 diagonal = Vec3::Constant(variance);
    if (f.params().mode == MotionMode::kFree) {
        const double k = f.params().mag_tilt_noise_rel / f.params().mag_noise_rel;
        diagonal.x() *= k * k;
        diagonal.z() *= k * k;
    }
    const Mat3 C = f.attitude().toRotationMatrix();
    return C.transpose() * diagonal.asDiagonal() * C;
}

void requireSameState(const HeadingFilter& fast, const HeadingFilter& ref) {
    const double angle = angleBetween(fast.attitude(), ref.attitude());
    const double bias = (fast.residualGyrBias() - ref.residualGyrBias()).norm();
    const double cov = (fast.state().P - ref.state().P).cwiseAbs().maxCoeff();
    INFO("attitude differs by " << angle << " rad, bias by " << bias << ", P by " << cov);
    CHECK(angle < 1e-12);
    CHECK(bias < 1e-12);
    CHECK((fast.state().velocity - ref.state().velocity).norm() < 1e-12);
    CHECK(cov < 1e-12 * ref.state().P.cwiseAbs().maxCoeff());
    CHECK((fast.state().P - fast.state().P.transpose()).cwiseAbs().maxCoeff() <=
          1e-15 * ref.state().P.cwiseAbs().maxCoeff());
}

ImuSample sampleAt(std::int64_t time_us) {
    ImuSample sample;
    sample.device_time_us = time_us;
    return sample;
}

}  // namespace

TEST_CASE("stage 2 propagation equals F P F^T + Q with the dense F", "[estimation][stage2]") {
    for (const bool velocity : {false, true}) {
        HeadingFilter fast = filterWithPrior(MotionMode::kFree, 0.0, 0.0, velocity);
        HeadingFilter ref = fast;
        ImuSample sample = sampleAt(1010000);
        sample.gyr = Vec3(0.3, -0.2, 0.5);
        sample.has_gyr = true;
        fast.update(sample, false);

        const double dt = 0.01;
        HeadingFilter::State s = ref.state();
        const Vec3 gyr_b = kMounting * sample.gyr;
        Covariance F = Covariance::Identity();  // attitude error from the gyro bias error
        F.block<3, 3>(0, kBias) = -s.q_nb.toRotationMatrix() * dt;
        Covariance F_v = Covariance::Identity();  // velocity error from the tilt error
        Covariance Q = Covariance::Zero();
        Q.diagonal().head<3>().setConstant(std::pow(ref.params().gyr_noise_density, 2) * dt);
        Q.diagonal().segment<3>(kBias).setConstant(std::pow(ref.params().gyr_bias_walk, 2) * dt);
        if (velocity) {
            const double g = ref.params().gravity;
            F_v(kVel, 1) = -g * dt;  // d(dv)/dt = (phi x f_n)_xy, f_n = -g_n
            F_v(kVel + 1, 0) = g * dt;
            Q.diagonal().segment<2>(kVel).setConstant(std::pow(ref.params().free_acc_std, 2) * dt);
        }
        s.P = F_v * F * s.P * F.transpose() * F_v.transpose() + Q;
        s.q_nb = (s.q_nb * quatFromRotationVector((gyr_b - s.residual_gyr_bias) * dt)).normalized();
        ref.setState(s);
        INFO((velocity ? "with the velocity bound" : "without"));
        requireSameState(fast, ref);
    }
}

TEST_CASE(
    "stage 2 free mode: v integrates every (C f)_xy dt; a window with a gross sample is not used, "
    "and ends with the velocity bound, one textbook update of z = -v with R = free_velocity_std^2",
    "[estimation][stage2]") {
    HeadingFilter fast = filterWithPrior(MotionMode::kFree, 0.02, 0.0, true);
    HeadingFilter ref = fast;
    const Vec3 predicted_b = fast.predictAcc();
    const Mat3 C = ref.attitude().toRotationMatrix();
    Eigen::Vector2d velocity = ref.state().velocity;
    const Vec3 axes[2] = {Vec3(0.8, -0.5, 0.1), Vec3(-0.2, 0.9, 0.3)};
    for (int k = 0; k < 2; ++k) {  // no gyro: the attitude is not propagated between them
        ImuSample sample = sampleAt(1000000 + 10000 * (k + 1));
        // The first 0.6 g off g, beyond free_acc_norm_tolerance: the window is dropped, v keeps it.
        const double scale = k == 0 ? 1.6 : 1.0;
        sample.acc = kMounting.transpose() *
                     (scale * (Eigen::AngleAxisd(degToRad(1.0 + k), axes[k].normalized()) * predicted_b));
        sample.has_acc = true;
        fast.update(sample, false);
        velocity += (C * kMounting * sample.acc).head<2>() * 0.01;
        if (k == 0) {
            CHECK((fast.state().velocity - velocity).norm() < 1e-15);
            CHECK(angleBetween(fast.attitude(), ref.attitude()) == 0.0);  // 10 ms: not yet used
        }
    }
    HeadingFilter::State s = ref.state();
    s.velocity = velocity;
    ref.setState(s);
    Eigen::Matrix<double, 2, kStates> H = Eigen::Matrix<double, 2, kStates>::Zero();
    H.middleCols<2>(kVel).setIdentity();
    textbookUpdate<2>(ref, H, ref.params().free_velocity_std, Eigen::Vector2d(-velocity));
    requireSameState(fast, ref);
}

TEST_CASE("stage 2 free mode: a tilt error makes v grow, and the velocity bound takes it out",
          "[estimation][stage2]") {
    // A still sensor, 2 deg off in tilt, every window dropped (a zero norm tolerance): only the
    // velocity bound can see the tilt, as g phi t in v.
    HeadingFilterParams params;
    params.mode = MotionMode::kFree;
    params.free_acc_norm_tolerance = 0.0;
    params.gate_nis = false;
    HeadingFilter filter(params);
    HeadingReference reference;
    reference.intensity = 1.0;
    reference.inclination = degToRad(62.0);
    filter.setReference(reference);
    const Quat truth = Quat::Identity();
    filter.initialize(quatFromRotationVector(Vec3(degToRad(2.0), 0.0, 0.0)), 0);
    const Vec3 f_b = truth.conjugate() * Vec3(0.0, 0.0, -params.gravity);
    for (int i = 1; i <= 3000; ++i) {  // 30 s at 100 Hz
        ImuSample sample = sampleAt(10000 * i);
        sample.acc = kMounting.transpose() * f_b;
        sample.gyr = Vec3::Zero();
        sample.has_acc = sample.has_gyr = true;
        filter.update(sample, false);
    }
    const double tilt = angleBetween(filter.attitude(), truth);
    INFO("tilt error after 30 s: " << radToDeg(tilt) << " deg, v " << filter.state().velocity.transpose());
    CHECK(tilt < degToRad(0.5));
}

TEST_CASE("stage 2 magnetometer update equals the textbook update in the body frame",
          "[estimation][stage2]") {
    for (const MotionMode mode : {MotionMode::kFree, MotionMode::kVehicle}) {
        HeadingFilter fast = filterWithPrior(mode);
        HeadingFilter ref = fast;
        ImuSample sample = sampleAt(1000000);  // same time: no propagation
        // The predicted field turned by 2 deg and 3 % too strong: the gates let it through.
        const Vec3 predicted_b = fast.predictMag();
        sample.mag = 1.03 * kMounting.transpose() *
                     (Eigen::AngleAxisd(degToRad(2.0), Vec3(0.3, 0.5, 0.8).normalized()) * predicted_b);
        sample.has_mag = true;
        REQUIRE(fast.update(sample, false) == MagStatus::kUsed);

        double variance = std::pow(ref.params().mag_noise_rel, 2);
        if (mode == MotionMode::kVehicle) {  // the level pseudo-observation comes first
            textbookUpdate<2>(ref, ref.levelJacobian(), ref.params().level_std,
                              Eigen::Vector2d(-ref.predictLevel()));
            // R as documented: sigma^2 + k (dn^2 + dv^2), the field's departure from the reference.
            const Vec3 mag_b = kMounting * sample.mag;
            const double dn = mag_b.norm() - 1.0;
            const double dv = (ref.attitude() * mag_b).z() - std::sin(degToRad(62.0));
            REQUIRE(dn * dn + dv * dv > 2.0 * variance);  // the case exercises the inflation
            variance += ref.params().mag_disturbance_inflation * (dn * dn + dv * dv);
        }
        const Vec3 z = kMounting * sample.mag - ref.predictMag();
        textbookUpdate<3>(ref, ref.magJacobian(), magBodyCovariance(ref, variance), z);
        INFO((mode == MotionMode::kVehicle ? "vehicle mode" : "free mode"));
        requireSameState(fast, ref);
    }
}

TEST_CASE(
    "stage 2 magnetometer samples averaged over mag_interval_s equal one textbook update of "
    "their mean with R = sum of their variances / n^2",
    "[estimation][stage2]") {
    HeadingFilter fast = filterWithPrior(MotionMode::kFree, 0.0, 0.02);
    HeadingFilter ref = fast;
    const Vec3 predicted_b = fast.predictMag();
    Vec3 z_sum = Vec3::Zero();
    const Vec3 axes[2] = {Vec3(0.3, 0.5, 0.8), Vec3(-0.6, 0.2, 0.4)};
    for (int k = 0; k < 2; ++k) {  // no gyro: the attitude is not propagated between them
        ImuSample sample = sampleAt(1000000 + 10000 * (k + 1));
        sample.mag = kMounting.transpose() *
                     (Eigen::AngleAxisd(degToRad(1.0 + k), axes[k].normalized()) * predicted_b);
        sample.has_mag = true;
        REQUIRE(fast.update(sample, false) == MagStatus::kUsed);
        z_sum += kMounting * sample.mag - ref.predictMag();
        if (k == 0) {  // 10 ms: accepted, not yet used
            CHECK(angleBetween(fast.attitude(), ref.attitude()) == 0.0);
            CHECK(fast.state().P == ref.state().P);
        }
    }
    // Free mode: no inflation, each sample's variance is sigma^2.
    const double sigma = ref.params().mag_noise_rel;
    textbookUpdate<3>(ref, ref.magJacobian(), magBodyCovariance(ref, 2.0 * sigma * sigma / 4.0), z_sum / 2.0);
    requireSameState(fast, ref);
}

TEST_CASE("stage 2 magnetometer batch across an accelerometer update counts that correction once",
          "[estimation][stage2]") {
    // 10 ms: a magnetometer sample waits in the batch; 15 ms: an accelerometer update turns the
    // attitude; 20 ms: a second magnetometer sample, and the batch is used. The reference takes
    // both residuals against the attitude after the accelerometer update.
    HeadingFilter fast = filterWithPrior(MotionMode::kFree, 0.0, 0.02);
    HeadingFilter ref = fast;
    const Vec3 field_b = fast.predictMag();
    const Vec3 gravity_b = fast.predictAcc();
    ImuSample first = sampleAt(1010000);
    first.mag = kMounting.transpose() *
                (Eigen::AngleAxisd(degToRad(1.0), Vec3(0.3, 0.5, 0.8).normalized()) * field_b);
    first.has_mag = true;
    ImuSample tilt = sampleAt(1015000);
    tilt.acc = kMounting.transpose() *
               (Eigen::AngleAxisd(degToRad(1.0), Vec3(0.8, -0.5, 0.1).normalized()) * gravity_b);
    tilt.has_acc = true;
    ImuSample second = sampleAt(1020000);
    second.mag = kMounting.transpose() *
                 (Eigen::AngleAxisd(degToRad(1.5), Vec3(-0.6, 0.2, 0.4).normalized()) * field_b);
    second.has_mag = true;
    REQUIRE(fast.update(first, false) == MagStatus::kUsed);
    fast.update(tilt, false);
    REQUIRE(fast.update(second, false) == MagStatus::kUsed);

    const Quat before = ref.attitude();
    textbookUpdate<3>(ref, ref.accJacobian(), ref.params().free_acc_std,
                      Vec3(kMounting * tilt.acc - ref.predictAcc()));
    const double accel_turn = angleBetween(before, ref.attitude());
    const Vec3 z_mean =
        0.5 * ((kMounting * first.mag - ref.predictMag()) + (kMounting * second.mag - ref.predictMag()));
    const double sigma = ref.params().mag_noise_rel;
    textbookUpdate<3>(ref, ref.magJacobian(), magBodyCovariance(ref, sigma * sigma / 2.0), z_mean);
    const double difference = angleBetween(fast.attitude(), ref.attitude());
    INFO("the accelerometer turned the attitude by " << accel_turn << " rad; batched and reference differ by "
                                                     << difference << " rad");
    REQUIRE(accel_turn > 1e-3);
    CHECK(difference < 1e-2 * accel_turn);  // first order: the correction counted once
}

TEST_CASE("stage 2 accelerometer update in motion (free mode) equals the textbook update",
          "[estimation][stage2]") {
    HeadingFilter fast = filterWithPrior(MotionMode::kFree);
    HeadingFilter ref = fast;
    ImuSample sample = sampleAt(1000000);
    const Vec3 predicted_b = fast.predictAcc();
    sample.acc = kMounting.transpose() *
                 (Eigen::AngleAxisd(degToRad(1.5), Vec3(0.8, -0.5, 0.1).normalized()) * predicted_b);
    sample.has_acc = true;
    fast.update(sample, false);

    const Vec3 z = kMounting * sample.acc - ref.predictAcc();
    textbookUpdate<3>(ref, ref.accJacobian(), ref.params().free_acc_std, z);
    requireSameState(fast, ref);
}

TEST_CASE(
    "stage 2 free-mode accelerometer window: its mean is one textbook update with R = "
    "free_acc_std^2 + scatter / n_eff",
    "[estimation][stage2]") {
    HeadingFilter fast = filterWithPrior(MotionMode::kFree, 0.02);
    HeadingFilter ref = fast;
    const Vec3 predicted_b = fast.predictAcc();
    const Mat3 C = ref.attitude().toRotationMatrix();
    Vec3 z_sum = Vec3::Zero();
    Eigen::Vector2d level[2];
    const Vec3 axes[2] = {Vec3(0.8, -0.5, 0.1), Vec3(-0.2, 0.9, 0.3)};
    for (int k = 0; k < 2; ++k) {  // no gyro: the attitude is not propagated between them
        ImuSample sample = sampleAt(1000000 + 10000 * (k + 1));
        sample.acc = kMounting.transpose() *
                     (Eigen::AngleAxisd(degToRad(1.0 + k), axes[k].normalized()) * predicted_b);
        sample.has_acc = true;
        fast.update(sample, false);
        const Vec3 z = kMounting * sample.acc - ref.predictAcc();
        z_sum += z;
        level[k] = (C * z).head<2>();
        if (k == 0) {  // 10 ms: not yet used
            INFO("after the first sample the attitude moved by "
                 << angleBetween(fast.attitude(), ref.attitude()));
            CHECK(angleBetween(fast.attitude(), ref.attitude()) == 0.0);
            CHECK(fast.state().P == ref.state().P);
        }
    }
    // Per axis, the two samples' variance about their mean; 20 ms hold 20 / 15 independent pieces.
    const Eigen::Vector2d mean = 0.5 * (level[0] + level[1]);
    const double scatter = 0.25 * ((level[0] - mean).squaredNorm() + (level[1] - mean).squaredNorm());
    const double n_eff = 0.02 / ref.params().free_acc_correlation_s;
    REQUIRE(n_eff > 1.0);
    REQUIRE(n_eff < 2.0);
    const double floor = ref.params().free_acc_std;
    REQUIRE(scatter / n_eff > 0.1 * floor * floor);  // the scatter matters in this test
    textbookUpdate<3>(ref, ref.accJacobian(), std::sqrt(floor * floor + scatter / n_eff), z_sum / 2.0);
    requireSameState(fast, ref);
}

TEST_CASE("ObservationBatch: a correction shifts the mean and leaves the scatter", "[estimation][kalman]") {
    ObservationBatch<2> batch;
    batch.add(Eigen::Vector2d(1.0, 2.0), 0.0);
    batch.add(Eigen::Vector2d(3.0, -2.0), 0.0);
    batch.add(Eigen::Vector2d(2.0, 3.0), 0.0);
    // Per axis about the mean (2, 1): x 1, 1, 0; y 1, 9, 4. Mean over both axes of sum / n.
    const double scatter = ((1.0 + 1.0 + 0.0) / 3.0 + (1.0 + 9.0 + 4.0) / 3.0) / 2.0;
    CHECK(batch.spread() == Approx(scatter).epsilon(1e-12));
    batch.correct(Eigen::Vector2d(0.5, -4.0));
    CHECK((batch.mean() - Eigen::Vector2d(1.5, 5.0)).norm() < 1e-12);
    CHECK(batch.spread() == Approx(scatter).epsilon(1e-12));
    ObservationBatch<2> one;
    one.add(Eigen::Vector2d(4.0, -1.0), 0.0);
    CHECK(one.spread() == 0.0);
}

TEST_CASE("stage 2 rest updates (zero rate, then accelerometer) equal the textbook updates",
          "[estimation][stage2]") {
    HeadingFilter fast = filterWithPrior(MotionMode::kVehicle);
    HeadingFilter ref = fast;
    ImuSample sample = sampleAt(1000000);
    sample.gyr = Vec3(2e-3, 1e-3, -3e-3);
    sample.acc = kMounting.transpose() *
                 (Eigen::AngleAxisd(degToRad(0.5), Vec3(0.1, 0.9, 0.2).normalized()) * fast.predictAcc());
    sample.has_gyr = sample.has_acc = true;
    fast.update(sample, true);

    Eigen::Matrix<double, 3, kStates> H_rate = Eigen::Matrix<double, 3, kStates>::Zero();
    H_rate.middleCols<3>(kBias).setIdentity();
    const Vec3 z_rate = kMounting * sample.gyr - ref.residualGyrBias();
    textbookUpdate<3>(ref, H_rate, ref.params().gyr_rest_std, z_rate);
    const Vec3 z_acc = kMounting * sample.acc - ref.predictAcc();
    textbookUpdate<3>(ref, ref.accJacobian(), ref.params().acc_rest_std, z_acc);
    requireSameState(fast, ref);
}

namespace {

/// A gyro-only sample: in free mode, moving, it only propagates (no accelerometer window, no
/// magnetometer).
ImuSample gyroOnly(const ImuSample& sample) {
    ImuSample gyro = sample;
    gyro.has_acc = gyro.has_mag = false;
    return gyro;
}

/// A rest sample 10 ms * (k + 1) after the prior's time: the gyro reads the bias and a small
/// rate, the accelerometer gravity tilted by (0.5 + k) deg.
ImuSample restSample(const HeadingFilter& filter, int k, bool gyro, bool accel) {
    ImuSample sample = sampleAt(1000000 + 10000 * (k + 1));
    sample.gyr = kMounting.transpose() * filter.residualGyrBias() + Vec3(4e-3, -2e-3, 3e-3 * (1 - k));
    const Vec3 axis = k == 0 ? Vec3(0.1, 0.9, 0.2) : Vec3(-0.7, 0.3, 0.5);
    sample.acc = kMounting.transpose() *
                 (Eigen::AngleAxisd(degToRad(0.5 + k), axis.normalized()) * filter.predictAcc());
    sample.has_gyr = gyro;
    sample.has_acc = accel;
    return sample;
}

/// Free mode, the rest observations batched over 20 ms, the accelerometer's motion window (0.5 s)
/// and the magnetometer out of the way.
HeadingFilter restBatchingFilter() {
    return filterWithPrior(MotionMode::kFree, 0.5, 0.0, false, 0.02);
}

Eigen::Matrix<double, 3, kStates> zeroRateJacobian() {
    Eigen::Matrix<double, 3, kStates> H = Eigen::Matrix<double, 3, kStates>::Zero();
    H.middleCols<3>(kBias).setIdentity();
    return H;
}

/// The accelerometer's level residual (C f)_xy as the body-frame textbook update: (C f)_xy is
/// f_b - C^T (-g_n) rotated into n less its down row, which the tilt does not change (a zero
/// row of H_n), so any value there says nothing.
void textbookLevelUpdate(HeadingFilter& ref, const Eigen::Vector2d& level, double std) {
    const Mat3 C = ref.attitude().toRotationMatrix();
    textbookUpdate<3>(ref, ref.accJacobian(), std, Vec3(C.transpose() * Vec3(level.x(), level.y(), 0.0)));
}

Eigen::Vector2d levelResidual(const HeadingFilter& filter, const ImuSample& sample) {
    return (filter.attitude().toRotationMatrix() * kMounting * sample.acc).head<2>();
}

}  // namespace

TEST_CASE(
    "stage 2 zero-rate observations averaged over rest_interval_s equal one textbook update of "
    "their mean with R = gyr_rest_std^2 / n; the accelerometer's that follows sees it",
    "[estimation][stage2]") {
    HeadingFilter fast = restBatchingFilter();
    HeadingFilter ref = fast;
    const ImuSample first = restSample(fast, 0, true, false);
    const ImuSample second = restSample(fast, 1, true, true);
    fast.update(first, true);
    ref.update(first, false);  // gyro only, moving: the same propagation, nothing else
    Vec3 rate_sum = kMounting * first.gyr - ref.residualGyrBias();
    CHECK(angleBetween(fast.attitude(), ref.attitude()) == 0.0);  // 10 ms: gathered, not yet used
    CHECK(fast.state().P == ref.state().P);
    fast.update(second, true);
    ref.update(gyroOnly(second), false);
    rate_sum += kMounting * second.gyr - ref.residualGyrBias();
    REQUIRE(rate_sum.norm() > 1e-3);  // the mean is not zero: the update moves the state
    textbookUpdate<3>(ref, zeroRateJacobian(), ref.params().gyr_rest_std / std::sqrt(2.0),
                      Vec3(rate_sum / 2.0));
    textbookLevelUpdate(ref, levelResidual(ref, second), ref.params().acc_rest_std);
    requireSameState(fast, ref);
}

TEST_CASE(
    "stage 2 accelerometer observations at rest averaged over rest_interval_s equal one "
    "textbook update of their mean with R = acc_rest_std^2 / n",
    "[estimation][stage2]") {
    HeadingFilter fast = restBatchingFilter();
    HeadingFilter ref = fast;
    Eigen::Vector2d level_sum = Eigen::Vector2d::Zero();
    for (int k = 0; k < 2; ++k) {  // no gyro: the attitude is not propagated between them
        const ImuSample sample = restSample(fast, k, false, true);
        level_sum += levelResidual(ref, sample);
        fast.update(sample, true);
        if (k == 0) CHECK(fast.state().P == ref.state().P);  // 10 ms: gathered, not yet used
    }
    textbookLevelUpdate(ref, level_sum / 2.0, ref.params().acc_rest_std / std::sqrt(2.0));
    requireSameState(fast, ref);
}

TEST_CASE(
    "stage 2 rest observations gathered are used when the rest ends, the accelerometer's "
    "residual losing the zero rate's correction once",
    "[estimation][stage2]") {
    HeadingFilter fast = restBatchingFilter();
    HeadingFilter ref = fast;
    const ImuSample at_rest = restSample(fast, 0, true, true);
    const ImuSample moving = gyroOnly(restSample(fast, 1, true, false));
    fast.update(at_rest, true);
    ref.update(gyroOnly(at_rest), false);
    const Vec3 rate = kMounting * at_rest.gyr - ref.residualGyrBias();
    const Eigen::Vector2d level = levelResidual(ref, at_rest);
    const Quat captured = ref.attitude();
    fast.update(moving, false);  // moving: it propagates, then the rest's sample is used
    ref.update(moving, false);
    const Quat before = ref.attitude();
    textbookUpdate<3>(ref, zeroRateJacobian(), ref.params().gyr_rest_std, rate);
    const double rate_turn = angleBetween(before, ref.attitude());
    // The level residual was taken before the zero rate's update turned the attitude: taken
    // again now, as one-by-one updates would.
    const Vec3 f_n_then = captured.toRotationMatrix() * (kMounting * at_rest.acc);
    const Vec3 f_n_now = (ref.attitude() * before.conjugate()).toRotationMatrix() * f_n_then;
    textbookLevelUpdate(ref, f_n_now.head<2>(), ref.params().acc_rest_std);
    const double difference = angleBetween(fast.attitude(), ref.attitude());
    INFO("the zero rate turned the attitude by " << rate_turn << " rad; batched and reference differ by "
                                                 << difference << " rad (level residual " << level.transpose()
                                                 << ")");
    REQUIRE(rate_turn > 1e-3);
    CHECK(difference < 1e-2 * rate_turn);  // first order: the correction counted once
    CHECK(fast.state().rest_gyr.empty());
    CHECK(fast.state().rest_acc.empty());
}

TEST_CASE("stage 2 level pseudo-observation (vehicle mode) equals the textbook update",
          "[estimation][stage2]") {
    HeadingFilter fast = filterWithPrior(MotionMode::kVehicle);
    HeadingFilter ref = fast;
    fast.update(sampleAt(1000000), false);

    const Eigen::Vector2d z = -ref.predictLevel();
    textbookUpdate<2>(ref, ref.levelJacobian(), ref.params().level_std, z);
    requireSameState(fast, ref);
}

TEST_CASE("the level pseudo-observation is taken once per level_interval_s of motion",
          "[estimation][stage2]") {
    HeadingFilterParams params;
    params.mode = MotionMode::kVehicle;
    params.level_interval_s = 10.0;
    HeadingFilter filter = startedFilter(params, quatFromRotationVector(Vec3(0.05, -0.03, 1.0)));
    // 25 s of motion at 100 Hz with the gyro only: the tilt variance grows, except where the
    // flat-road observation is taken.
    int shrinks = 0;
    double tilt_variance = filter.state().P(0, 0) + filter.state().P(1, 1);
    for (int k = 1; k <= 2500; ++k) {
        ImuSample sample = sampleAt(1000000 + 10000 * k);
        sample.gyr = Vec3(0.01, -0.02, 0.1);
        sample.has_gyr = true;
        filter.update(sample, false);
        const double now = filter.state().P(0, 0) + filter.state().P(1, 1);
        shrinks += now < tilt_variance;
        tilt_variance = now;
    }
    CHECK(shrinks == 2);  // at 10 s and at 20 s
}

TEST_CASE("quatFromRotationVector: the small-angle series agrees with Eigen's angle-axis",
          "[estimation][rotation]") {
    for (const double angle : {1e-12, 1e-6, 1e-3, 0.02, 0.0999, 0.1001, 0.5, 3.0}) {
        const Vec3 axis = Vec3(0.3, -0.7, 0.4).normalized();
        const Quat q = quatFromRotationVector(angle * axis);
        const Quat expected(Eigen::AngleAxisd(angle, axis));
        INFO("angle " << angle);
        CHECK(std::abs(q.norm() - 1.0) < 4e-16);
        CHECK((q.coeffs() - expected.coeffs()).cwiseAbs().maxCoeff() < 4e-16);
    }
}
