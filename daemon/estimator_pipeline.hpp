#pragma once

// The estimator thread's work for one sample: the core's Estimator (detector, calibration
// procedure, heading filter) fed from the configuration, and its output written into the LCM
// messages the daemon publishes. The reference field follows the World Magnetic Model at the
// device's position when it reports one.

#include <cstdint>
#include <optional>
#include <string>

#include "calibration_store.hpp"
#include "config.hpp"
#include "estimation/estimator.hpp"
#include "queued_sample.hpp"

namespace maghead {
class heading_t;
class calibration_t;
}  // namespace maghead

namespace maghead::daemon {

using settings::CalibrationRecord;
using settings::Config;

/// The estimator parameters a configuration asks for.
estimation::EstimatorParams estimatorParams(const Config& config);

class EstimatorPipeline {
public:
    explicit EstimatorPipeline(const Config& config);

    struct Step {
        bool heading = false;                      ///< `heading` holds an estimate to publish
        bool calibration = false;                  ///< `calibration` holds a report to publish
        bool calibration_succeeded = false;        ///< the procedure finished well on this sample
        double calibration_heading_std_deg = 0.0;  ///< the calibration's part of the heading std
    };
    /// One sample. Writes only fixed-size fields of the messages (no allocation) except the
    /// calibration message's text, which changes only when the procedure's state does.
    Step process(const QueuedSample& sample, maghead::heading_t& heading,
                 maghead::calibration_t& calibration);

    void setDeviceId(std::uint64_t device_id) { device_id_ = device_id; }
    void applyCalibration(const CalibrationRecord& record);
    /// A calibration (stored or from a procedure of this run) is in use.
    bool calibrated() const { return estimator_.calibration().valid; }
    void startCalibration();
    /// False when no procedure was running.
    bool abortCalibration();
    void resetFilter();
    /// The last successful calibration of this run, as the file stores it.
    std::optional<CalibrationRecord> calibrationResult() const { return result_; }

private:
    void updateDeclination(const QueuedSample& sample);
    bool fillCalibration(const QueuedSample& sample, const estimation::EstimatorOutput& out,
                         maghead::calibration_t& calibration);

    Config config_;
    estimation::EstimatorParams params_;
    estimation::Estimator estimator_;
    std::uint64_t device_id_ = 0;
    double declination_rad_ = 0.0;
    bool have_position_ = false;
    double wmm_latitude_deg_ = 0.0;
    double wmm_longitude_deg_ = 0.0;

    // The procedure as the person sees it.
    int last_reported_state_ = -1;
    int last_reported_axis_ = -1;
    std::int64_t last_report_us_ = 0;
    // Field norm before and after, over the samples at rest during the procedure.
    double rest_samples_ = 0.0;
    Eigen::Vector3d rest_mag_sum_ = Eigen::Vector3d::Zero();
    double rest_mag_sq_sum_ = 0.0;
    std::optional<CalibrationRecord> result_;
};

}  // namespace maghead::daemon
