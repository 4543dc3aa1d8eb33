#include "estimation/vehicle_calibration.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "common/angles.hpp"

namespace maghead::estimation {

namespace {

using Mat2 = Eigen::Matrix2d;
using Vec2 = Eigen::Vector2d;
using Mat5 = Eigen::Matrix<double, 5, 5>;
using Vec5 = Eigen::Matrix<double, 5, 1>;

constexpr double kSectorWidth = 2.0 * std::numbers::pi / VehicleCalibrationParams::kSectors;

/// rad into [0, 2 pi).
double wrapTwoPi(double rad) {
    const double wrapped = std::fmod(rad, 2.0 * std::numbers::pi);
    return wrapped < 0.0 ? wrapped + 2.0 * std::numbers::pi : wrapped;
}

Mat2 symmetric(double xx, double xy, double yy) {
    Mat2 m;
    m << xx, xy, xy, yy;
    return m;
}

/// The 5 fit parameters: offset (x, y), then L's xx, xy, yy.
Mat2 levelSoftIron(const Vec5& p) {
    return symmetric(p[2], p[3], p[4]);
}

/// The residual |L (x - o)| - H and its gradient in the fit parameters.
double residual(const Vec5& p, const Vec2& x, double horizontal, Vec5* gradient) {
    const Vec2 d = x - p.head<2>();
    const Vec2 v = levelSoftIron(p) * d;
    const double norm = v.norm();
    if (gradient != nullptr) {
        const Vec2 u = norm > 0.0 ? Vec2(v / norm) : Vec2::UnitX();
        gradient->head<2>() = -(levelSoftIron(p).transpose() * u);
        (*gradient)[2] = u.x() * d.x();
        (*gradient)[3] = u.x() * d.y() + u.y() * d.x();
        (*gradient)[4] = u.y() * d.y();
    }
    return norm - horizontal;
}

}  // namespace

const char* toString(VehicleCalibrationStep step) {
    switch (step) {
        case VehicleCalibrationStep::kIdle:
            return "idle";
        case VehicleCalibrationStep::kCollecting:
            return "collecting";
        case VehicleCalibrationStep::kDone:
            return "done";
        case VehicleCalibrationStep::kFailed:
            return "failed";
    }
    return "unknown";
}

const char* toString(VehicleCalibrationFailure failure) {
    switch (failure) {
        case VehicleCalibrationFailure::kNone:
            return "none";
        case VehicleCalibrationFailure::kTooLittleCoverage:
            return "too_little_coverage";
        case VehicleCalibrationFailure::kTooMuchTilt:
            return "too_much_tilt";
        case VehicleCalibrationFailure::kDisturbance:
            return "disturbance";
        case VehicleCalibrationFailure::kFitOutOfBounds:
            return "fit_out_of_bounds";
    }
    return "unknown";
}

VehicleCalibration::VehicleCalibration(const VehicleCalibrationParams& params) : params_(params) {
    params_.samples_per_sector = std::max(params_.samples_per_sector, 4);
    const auto capacity =
        static_cast<std::size_t>(VehicleCalibrationParams::kSectors * params_.samples_per_sector);
    samples_.reserve(capacity);
    inlier_.reserve(capacity);
}

void VehicleCalibration::start(const Calibration& stage1, const Mat3& mounting,
                               const VehicleReference& reference) {
    stop();
    stage1_ = stage1;
    stage1_.vehicle = VehicleCorrection{};
    mounting_ = mounting;
    reference_ = reference;
    progress_.step = VehicleCalibrationStep::kCollecting;
    progress_.remaining_turn_rad =
        params_.store_step_rad * VehicleCalibrationParams::kSectors * params_.samples_per_sector;
}

void VehicleCalibration::stop() {
    progress_ = VehicleCalibrationProgress{};
    quality_ = VehicleFitQuality{};
    result_ = Calibration{};
    samples_.clear();
    inlier_.clear();
    for (auto& bin : bins_) bin = {0, 0};
    have_time_ = false;
    yaw_ = last_stored_yaw_ = 0.0;
    stored_any_ = false;
    mag_samples_ = tilted_samples_ = 0;
    failure_detail_ = "";
}

void VehicleCalibration::fail(VehicleCalibrationFailure failure, const char* detail) {
    progress_.step = VehicleCalibrationStep::kFailed;
    progress_.failure = failure;
    failure_detail_ = detail;
}

void VehicleCalibration::update(const ImuSample& sample) {
    if (progress_.step != VehicleCalibrationStep::kCollecting) return;
    double dt = 0.0;
    if (have_time_ && sample.time_gap_us == 0)
        dt = std::clamp(static_cast<double>(sample.device_time_us - last_time_us_) * 1e-6, 0.0, 0.1);
    last_time_us_ = sample.device_time_us;
    have_time_ = true;
    progress_.elapsed_s += dt;
    if (sample.has_gyr) yaw_ += (mounting_ * (sample.gyr - stage1_.gyr_bias)).z() * dt;

    if (sample.has_mag && sample.has_acc) {
        ++mag_samples_;
        const Vec3 f_b = mounting_ * (sample.acc - stage1_.acc_bias);
        const double tilt = std::acos(std::clamp(-f_b.z() / std::max(f_b.norm(), 1e-9), -1.0, 1.0));
        if (tilt > params_.max_tilt_rad) ++tilted_samples_;
        progress_.tilted_fraction = static_cast<double>(tilted_samples_) / mag_samples_;
        const double turned = yaw_ - last_stored_yaw_;
        if (tilt <= params_.max_tilt_rad && (!stored_any_ || std::abs(turned) >= params_.store_step_rad)) {
            const bool first = !stored_any_;
            stored_any_ = true;
            last_stored_yaw_ = yaw_;
            const int direction = turned > 0.0 ? 1 : 0;  // right (heading rising), left
            const int quota = direction == 0 ? params_.samples_per_sector / 2
                                             : params_.samples_per_sector - params_.samples_per_sector / 2;
            const int sector = std::clamp(static_cast<int>(std::floor(wrapTwoPi(yaw_) / kSectorWidth)), 0,
                                          VehicleCalibrationParams::kSectors - 1);
            if (!first && bins_[sector][direction] < quota) {
                ++bins_[sector][direction];
                samples_.push_back(mounting_ * (sample.mag - stage1_.hard_iron));
                progress_.samples = static_cast<int>(samples_.size());
                int covered = 0, missing = 0;
                for (int s = 0; s < VehicleCalibrationParams::kSectors; ++s) {
                    progress_.sector_samples[s] = bins_[s][0] + bins_[s][1];
                    missing += std::max(0, params_.samples_per_sector - progress_.sector_samples[s]);
                    if (progress_.sector_samples[s] >= params_.samples_per_sector) ++covered;
                }
                progress_.sectors_covered = covered;
                progress_.coverage = static_cast<double>(progress_.samples) /
                                     (VehicleCalibrationParams::kSectors * params_.samples_per_sector);
                progress_.remaining_turn_rad = missing * params_.store_step_rad;
                if (covered == VehicleCalibrationParams::kSectors) {
                    finish();
                    return;
                }
            }
        }
    }
    if (progress_.elapsed_s > params_.timeout_s) {
        if (progress_.tilted_fraction > params_.max_tilted_fraction)
            fail(VehicleCalibrationFailure::kTooMuchTilt, "the sensor was tilted for most of the drive");
        else
            fail(VehicleCalibrationFailure::kTooLittleCoverage,
                 "the drive did not turn through every sector in time");
    }
}

void VehicleCalibration::finish() {
    if (progress_.tilted_fraction > params_.max_tilted_fraction) {
        fail(VehicleCalibrationFailure::kTooMuchTilt, "too many samples tilted beyond max_tilt_rad");
        return;
    }
    if (solve()) progress_.step = VehicleCalibrationStep::kDone;
}

bool VehicleCalibration::solve() {
    const int n = static_cast<int>(samples_.size());
    // 1. Algebraic ellipse a u^2 + b uv + c v^2 + d u + e v = 1 on centred, scaled data (for the
    //    conditioning), as the start of the geometric fit.
    Vec2 mean = Vec2::Zero();
    for (const Vec3& m : samples_) mean += m.head<2>();
    mean /= n;
    double spread = 0.0;
    for (const Vec3& m : samples_) spread += (m.head<2>() - mean).squaredNorm();
    spread = std::sqrt(spread / n);
    if (!(spread > 0.0)) {
        fail(VehicleCalibrationFailure::kFitOutOfBounds, "the field did not turn: no ellipse");
        return false;
    }
    Mat5 normal = Mat5::Zero();
    Vec5 rhs = Vec5::Zero();
    for (const Vec3& m : samples_) {
        const Vec2 u = (m.head<2>() - mean) / spread;
        Vec5 row;
        row << u.x() * u.x(), u.x() * u.y(), u.y() * u.y(), u.x(), u.y();
        normal += row * row.transpose();
        rhs += row;
    }
    const Vec5 conic = normal.ldlt().solve(rhs);
    const Mat2 q = symmetric(conic[0], 0.5 * conic[1], conic[2]);
    if (!(q.determinant() > 0.0) || !(q(0, 0) > 0.0)) {
        fail(VehicleCalibrationFailure::kFitOutOfBounds, "the samples do not lie on an ellipse");
        return false;
    }
    const Vec2 centre_scaled = -0.5 * q.inverse() * conic.tail<2>();
    const double level = 1.0 + centre_scaled.dot(q * centre_scaled);
    const Mat2 shape = q / (level * spread * spread);  // (x - o)^T shape (x - o) = 1
    const Vec2 centre = mean + spread * centre_scaled;

    const bool reference_known = reference_.intensity > 0.0;
    const double horizontal = reference_known ? reference_.intensity * std::cos(reference_.inclination)
                                              : 1.0 / std::sqrt(std::sqrt(shape.determinant()));
    const Eigen::SelfAdjointEigenSolver<Mat2> shape_eigen(shape);
    const Mat2 sqrt_shape = shape_eigen.operatorSqrt();
    Vec5 p;
    p << centre, horizontal * sqrt_shape(0, 0), horizontal * sqrt_shape(0, 1), horizontal * sqrt_shape(1, 1);

    // 2. Geometric fit |L (x - o)| = H by Gauss-Newton; after the first round, samples farther
    //    than outlier_rel F from the ellipse are left out and the fit runs again on the rest.
    double vertical_mean = 0.0;
    for (const Vec3& m : samples_) vertical_mean += m.z();
    vertical_mean /= n;
    const double field = reference_known ? reference_.intensity : std::hypot(horizontal, vertical_mean);
    inlier_.assign(static_cast<std::size_t>(n), 1);
    Mat5 information = Mat5::Zero();
    int used = n;
    for (int round = 0; round < 2; ++round) {
        for (int iteration = 0; iteration < params_.iterations; ++iteration) {
            information.setZero();
            Vec5 gradient_sum = Vec5::Zero();
            for (int i = 0; i < n; ++i) {
                if (inlier_[static_cast<std::size_t>(i)] == 0) continue;
                Vec5 g;
                const double r = residual(p, samples_[static_cast<std::size_t>(i)].head<2>(), horizontal, &g);
                information += g * g.transpose();
                gradient_sum += g * r;
            }
            const Vec5 step = information.ldlt().solve(-gradient_sum);
            if (!step.allFinite()) break;
            p += step;
            if (step.head<2>().norm() < 1e-9 * field) break;
        }
        if (round == 1) break;
        used = 0;
        for (int i = 0; i < n; ++i) {
            const bool in = std::abs(residual(p, samples_[static_cast<std::size_t>(i)].head<2>(), horizontal,
                                              nullptr)) <= params_.outlier_rel * field;
            inlier_[static_cast<std::size_t>(i)] = in ? 1 : 0;
            used += in ? 1 : 0;
        }
    }
    quality_.outlier_fraction = 1.0 - static_cast<double>(used) / n;
    quality_.used_samples = used;
    quality_.horizontal_field = horizontal;
    double squares = 0.0;
    for (int i = 0; i < n; ++i)
        if (inlier_[static_cast<std::size_t>(i)] != 0)
            squares += std::pow(
                residual(p, samples_[static_cast<std::size_t>(i)].head<2>(), horizontal, nullptr), 2);
    const double sigma = std::sqrt(squares / std::max(1, used - 5));
    quality_.residual_rel = sigma / field;
    quality_.residual_nT =
        params_.nt_per_unit > 0.0 ? sigma * params_.nt_per_unit : std::numeric_limits<double>::quiet_NaN();
    if (quality_.outlier_fraction > params_.max_outlier_fraction) {
        fail(VehicleCalibrationFailure::kDisturbance,
             "too many samples off the ellipse: a field not fixed to the car");
        return false;
    }
    const Mat5 covariance = sigma * sigma * information.ldlt().solve(Mat5::Identity());

    // 3. The vertical axis: m_z = e^T v + k, v the corrected horizontal field.
    const Mat2 level_soft_iron = levelSoftIron(p);
    Eigen::Matrix3d vertical_normal = Eigen::Matrix3d::Zero();
    Vec3 vertical_rhs = Vec3::Zero();
    for (int i = 0; i < n; ++i) {
        if (inlier_[static_cast<std::size_t>(i)] == 0) continue;
        const Vec3& m = samples_[static_cast<std::size_t>(i)];
        const Vec2 v = level_soft_iron * (m.head<2>() - p.head<2>());
        const Vec3 row(v.x(), v.y(), 1.0);
        vertical_normal += row * row.transpose();
        vertical_rhs += row * m.z();
    }
    const Vec3 vertical = vertical_normal.ldlt().solve(vertical_rhs);
    double vertical_squares = 0.0;
    for (int i = 0; i < n; ++i) {
        if (inlier_[static_cast<std::size_t>(i)] == 0) continue;
        const Vec3& m = samples_[static_cast<std::size_t>(i)];
        const Vec2 v = level_soft_iron * (m.head<2>() - p.head<2>());
        vertical_squares += std::pow(m.z() - vertical.head<2>().dot(v) - vertical.z(), 2);
    }
    const double vertical_sigma = std::sqrt(vertical_squares / std::max(1, used - 3));
    const double vertical_offset_var =
        vertical_sigma * vertical_sigma * vertical_normal.ldlt().solve(Vec3::UnitZ()).z();

    result_ = stage1_;  // the sensor's calibration, its vehicle part cleared by start()
    result_.field_intensity = reference_known ? reference_.intensity : stage1_.field_intensity;
    result_.field_inclination = reference_known ? reference_.inclination : stage1_.field_inclination;
    VehicleCorrection& correction = result_.vehicle;
    correction.valid = true;
    correction.mounting = mounting_;
    correction.soft_iron_b.setIdentity();
    correction.soft_iron_b.topLeftCorner<2, 2>() = level_soft_iron;
    correction.soft_iron_b.block<1, 2>(2, 0) = -(vertical.head<2>().transpose() * level_soft_iron);
    correction.vertical_from_reference = reference_known;
    const double vertical_field =
        reference_known ? reference_.intensity * std::sin(reference_.inclination) : 0.0;
    correction.offset_b << p.head<2>(), reference_known ? vertical.z() - vertical_field : 0.0;
    correction.offset_std_b << std::sqrt(covariance(0, 0)), std::sqrt(covariance(1, 1)),
        std::sqrt(vertical_offset_var);
    correction.soft_iron_std << std::sqrt(covariance(2, 2)), std::sqrt(covariance(3, 3)),
        std::sqrt(covariance(4, 4));
    correction.residual_rel = quality_.residual_rel;

    // 4. The heading error the fit leaves: its covariance carried to the heading at 8 headings,
    //    plus the residual's own spread sigma / H (what the model leaves out is not averaged away).
    double heading_var = 0.0;
    const Mat2 unskew = level_soft_iron.inverse();
    for (int j = 0; j < VehicleCalibrationParams::kSectors; ++j) {
        const double psi = j * kSectorWidth;
        const Vec2 across(-std::sin(psi), std::cos(psi));
        const Vec2 d = unskew * (horizontal * Vec2(std::cos(psi), std::sin(psi)));
        Vec5 g;
        g.head<2>() = -(level_soft_iron.transpose() * across);
        g[2] = across.x() * d.x();
        g[3] = across.x() * d.y() + across.y() * d.x();
        g[4] = across.y() * d.y();
        g /= horizontal;
        heading_var += g.dot(covariance * g) / VehicleCalibrationParams::kSectors;
    }
    quality_.predicted_heading_std = std::sqrt(heading_var + std::pow(sigma / horizontal, 2));
    correction.predicted_heading_std = quality_.predicted_heading_std;

    // 5. Bounds: what no car's iron does.
    const Vec2 scales = Eigen::SelfAdjointEigenSolver<Mat2>(level_soft_iron).eigenvalues();
    const char* out_of_bounds = nullptr;
    if (quality_.residual_rel > params_.max_residual_rel)
        out_of_bounds = "residual above max_residual_rel";
    else if (correction.offset_b.norm() > params_.max_offset_rel * field)
        out_of_bounds = "offset above max_offset_rel";
    else if (scales.minCoeff() < params_.min_scale || scales.maxCoeff() > params_.max_scale)
        out_of_bounds = "scale outside min_scale..max_scale";
    else if (scales.maxCoeff() > params_.max_axis_ratio * scales.minCoeff())
        out_of_bounds = "ellipse flatter than max_axis_ratio";
    else if (vertical.head<2>().norm() > params_.max_vertical_leak)
        out_of_bounds = "vertical leak above max_vertical_leak";
    if (out_of_bounds != nullptr) {
        fail(VehicleCalibrationFailure::kFitOutOfBounds, out_of_bounds);
        return false;
    }
    return true;
}

}  // namespace maghead::estimation
