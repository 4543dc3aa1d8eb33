#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "common/imu_sample.hpp"
#include "estimation/calibration.hpp"
#include "estimation/rotation.hpp"

namespace maghead::estimation {

/// In-vehicle calibration (issue 14): the car's hard and soft iron, in the body frame b, from
/// circles (or any drive that turns through every heading) on a level road, on top of the
/// sensor's stage-1 calibration (or without one: then it takes all of the hard iron).
///
/// Model: with the stage-1 correction applied and rotated into b, m_b = S C_bn m_n + b. Level,
/// C_bn is a turn about the vertical by the heading psi, so the horizontal part is
///   m_xy = A R(-psi) h + o,   h = [H, 0] (H = F cos I),   o = b_xy + S_xz Z (Z = F sin I),
/// an ellipse: the fit finds o and the symmetric L (L = (A A^T)^-1/2 H / H') with
/// |L (m_xy - o)| = H. What a level road does NOT observe, and why:
///   - the rotation part of A: it turns every heading by the same angle, as a yaw misalignment
///     of the mounting does; only an outside heading (GNSS course) tells them apart;
///   - b_xy and S_xz Z apart: both are constant on a level road; their sum o is what matters
///     where the inclination is the same;
///   - the vertical scale S_zz and b_z apart: m_z = d^T R(-psi) h + S_zz Z + b_z, so circles see
///     the leak d of the horizontal field into z (fitted: m_z = e^T L (m_xy - o) + k) and the
///     constant k. With a reference field, S_zz = 1 is assumed and the vertical offset follows
///     from the reference's vertical component: o_z = k - Z. Without one, o_z = 0.
///
/// Progress: the heading, integrated from the gyro (not the distorted magnetometer), in 8
/// sectors of 45 deg; a magnetometer sample is kept each time the heading has turned by
/// store_step_rad since the last one kept, so the samples spread evenly over the headings
/// whatever the speed. Each sector takes half its samples from left turns and half from right
/// turns, no more: a car rolls out of a turn, which tilts the vertical field into the horizontal
/// one way in left turns and the other way in right turns, so balanced turns cancel it in the
/// fit. Done when every sector holds samples_per_sector, then solved at once.
///
/// Quality: the fit's residual RMS (fraction of F, and nT when the unit is known), the heading
/// error it predicts, uncertainties from the Gauss-Newton covariance scaled by the residual.
/// Named failures: too little coverage (timeout), too much tilt, a disturbance in the data, a
/// fit out of bounds (which bound is in failureDetail()).
///
/// No I/O, no clocks; the sample buffer is allocated once (constructor), update() allocates
/// nothing. The solve runs once, on the sample that completes the coverage.
struct VehicleCalibrationParams {
    static constexpr int kSectors = 8;
    /// Samples each sector needs, half from each turning direction (a pass through a sector
    /// gives 45 at 1 deg). Default 90: a full circle each way
    int samples_per_sector = 90;
    double store_step_rad = 0.0174533;  ///< rad of turning between kept samples. Default 1 deg
    double timeout_s = 600.0;           ///< s without full coverage: kTooLittleCoverage. Default 600
    /// rad, apparent tilt (specific force against the body's vertical) above which a sample is
    /// not used: a tilted sensor mixes the vertical field into the horizontal. Circles at 1.2
    /// m/s^2 of lateral acceleration read about 7 deg. Default 12 deg
    double max_tilt_rad = 0.20944;
    double max_tilted_fraction = 0.3;  ///< more tilted samples than this: kTooMuchTilt. Default 0.3
    /// A sample whose residual exceeds this fraction of F is an outlier (a field not fixed to the
    /// car: a parked car beside, steel in the road). Default 0.05
    double outlier_rel = 0.05;
    double max_outlier_fraction = 0.1;  ///< more outliers than this: kDisturbance. Default 0.1
    double max_residual_rel = 0.02;  ///< residual RMS of the inliers above this: out of bounds. Default 0.02
    double max_offset_rel = 2.0;     ///< |offset| above this fraction of F: out of bounds. Default 2
    double min_scale = 0.5;          ///< L's eigenvalues must lie in [min_scale, max_scale]. Default 0.5
    double max_scale = 2.0;          ///< Default 2
    double max_axis_ratio = 1.5;     ///< largest over smallest eigenvalue of L. Default 1.5
    double max_vertical_leak = 0.5;  ///< |e| (horizontal field into z). Default 0.5
    double nt_per_unit = 0.0;        ///< nT per mag unit, for the residual in nT; <= 0: unknown
    int iterations = 10;             ///< Gauss-Newton iterations. Default 10
};

enum class VehicleCalibrationStep : std::uint8_t { kIdle = 0, kCollecting = 1, kDone = 2, kFailed = 3 };
enum class VehicleCalibrationFailure : std::uint8_t {
    kNone = 0,
    kTooLittleCoverage = 1,
    kTooMuchTilt = 2,
    kDisturbance = 3,
    kFitOutOfBounds = 4,
};
const char* toString(VehicleCalibrationStep step);
const char* toString(VehicleCalibrationFailure failure);

/// The field the fit normalises to (mag units). intensity <= 0: unknown (the fit's own radius
/// is kept and the vertical offset is not estimated).
struct VehicleReference {
    double intensity = 0.0;
    double inclination = 0.0;  ///< rad, positive down
};

struct VehicleCalibrationProgress {
    VehicleCalibrationStep step = VehicleCalibrationStep::kIdle;
    VehicleCalibrationFailure failure = VehicleCalibrationFailure::kNone;
    std::array<int, VehicleCalibrationParams::kSectors> sector_samples{};
    int sectors_covered = 0;          ///< sectors holding samples_per_sector
    double coverage = 0.0;            ///< 0..1
    double remaining_turn_rad = 0.0;  ///< turning still needed at store_step_rad per sample
    double elapsed_s = 0.0;
    double tilted_fraction = 0.0;
    int samples = 0;  ///< kept so far
};

/// The fit's figures (valid once solved, also when the bounds failed).
struct VehicleFitQuality {
    double residual_rel = 0.0;  ///< residual RMS of the inliers, fraction of F
    double residual_nT = 0.0;   ///< the same in nT (NaN: unit unknown)
    double outlier_fraction = 0.0;
    double predicted_heading_std = 0.0;  ///< rad
    double horizontal_field = 0.0;       ///< H the fit normalised to, mag units
    int used_samples = 0;
};

class VehicleCalibration {
public:
    explicit VehicleCalibration(const VehicleCalibrationParams& params = {});

    /// Starts collecting. stage1 (may be invalid) is applied to every sample; mounting is R_bs.
    void start(const Calibration& stage1, const Mat3& mounting, const VehicleReference& reference);
    void stop();  ///< back to kIdle, nothing kept

    /// One raw sample (sensor frame, as from the device).
    void update(const ImuSample& sample);

    const VehicleCalibrationParams& params() const { return params_; }
    const VehicleCalibrationProgress& progress() const { return progress_; }
    const VehicleFitQuality& quality() const { return quality_; }
    /// The result: stage1 with the vehicle correction (valid once step is kDone).
    const Calibration& result() const { return result_; }
    const char* failureDetail() const { return failure_detail_; }

private:
    void finish();
    void fail(VehicleCalibrationFailure failure, const char* detail);
    bool solve();

    VehicleCalibrationParams params_;
    VehicleCalibrationProgress progress_;
    VehicleFitQuality quality_;
    Calibration stage1_;
    Calibration result_;
    Mat3 mounting_ = Mat3::Identity();
    VehicleReference reference_;
    std::vector<Vec3> samples_;  // body frame, stage-1 corrected; reserved once
    std::array<std::array<int, 2>, VehicleCalibrationParams::kSectors> bins_{};  // [sector][left, right]
    std::vector<unsigned char> inlier_;
    std::int64_t last_time_us_ = 0;
    bool have_time_ = false;
    double yaw_ = 0.0;  // rad, integrated from the gyro
    double last_stored_yaw_ = 0.0;
    bool stored_any_ = false;
    int mag_samples_ = 0;
    int tilted_samples_ = 0;
    const char* failure_detail_ = "";
};

}  // namespace maghead::estimation
