// The daemon's estimator pipeline on its own (no LCM): the declination it publishes is the one
// the estimator applied, fixed or from the World Magnetic Model at the device's position, and
// the true heading and attitude agree with it.
#include <catch2/catch.hpp>

#include <cmath>

#include "common/angles.hpp"
#include "estimator_pipeline.hpp"
#include "geomag/wmm.hpp"
#include "sim/simulator.hpp"

namespace {

using maghead::degToRad;
using maghead::radToDeg;
using maghead::daemon::CalibrationReport;
using maghead::daemon::EstimatorPipeline;
using maghead::daemon::HeadingReport;
using maghead::daemon::QueuedSample;

double wrapDeg180(double deg) {
    return std::remainder(deg, 360.0);
}

double yawDeg(const Eigen::Quaterniond& q_nb) {
    const Eigen::Matrix3d c = q_nb.toRotationMatrix();
    return radToDeg(std::atan2(c(1, 0), c(0, 0)));
}

// The first 120 s of the simulated drive through `pipeline`; `position` (if set) is reported
// with every sample from `position_from_s` on, as an MTi-G710's LatLon would be.
struct Run {
    int headings = 0;
    int checked = 0;
    double max_true_minus_magnetic_error_deg = 0.0;  // against the declination published
    double max_yaw_error_deg = 0.0;                  // q_nb_true's yaw against heading_true_deg
    double last_declination_deg = 0.0;
    double last_magnetic_deg = 0.0;
};

Run drive(EstimatorPipeline& pipeline, const double* position, double position_from_s) {
    maghead::sim::Simulator sim{maghead::sim::SimParams{}};
    maghead::sim::Frame frame;
    HeadingReport heading;
    CalibrationReport calibration;
    Run run;
    while (sim.next(frame) && frame.truth.t_s < 120.0) {
        QueuedSample sample;
        sample.imu = frame.imu[0].sample;
        sample.host_utime = 1'765'000'000'000'000 + sample.imu.device_time_us;
        if (position && frame.truth.t_s >= position_from_s) {
            sample.has_position = true;
            sample.latitude_deg = position[0];
            sample.longitude_deg = position[1];
        }
        if (!pipeline.process(sample, heading, calibration).heading) continue;
        ++run.headings;
        const double expected = heading.heading_magnetic_deg + heading.declination_deg;
        run.max_true_minus_magnetic_error_deg = std::max(
            run.max_true_minus_magnetic_error_deg, std::abs(wrapDeg180(heading.heading_true_deg - expected)));
        run.max_yaw_error_deg =
            std::max(run.max_yaw_error_deg,
                     std::abs(wrapDeg180(yawDeg(heading.q_nb_true) - heading.heading_true_deg)));
        run.last_declination_deg = heading.declination_deg;
        run.last_magnetic_deg = heading.heading_magnetic_deg;
        ++run.checked;
    }
    return run;
}

}  // namespace

TEST_CASE("a fixed declination turns the published true heading and attitude by exactly that",
          "[daemon][pipeline][declination]") {
    maghead::settings::Config config;
    config.geomagnetic.source = maghead::settings::GeomagneticSource::kFixed;
    config.geomagnetic.declination_deg = 12.5;
    config.geomagnetic.inclination_deg = 63.59;
    EstimatorPipeline pipeline(config);
    const Run run = drive(pipeline, nullptr, 0.0);
    REQUIRE(run.headings > 5000);
    CHECK(run.last_declination_deg == 12.5);
    CHECK(run.max_true_minus_magnetic_error_deg < 1e-9);
    CHECK(run.max_yaw_error_deg < 1e-6);
}

TEST_CASE("the device's GNSS position moves the declination and leaves the magnetic heading alone",
          "[daemon][pipeline][declination]") {
    maghead::settings::Config config;  // wmm at the configured place (the simulator's, Harbin)
    config.geomagnetic.decimal_year = 2026.0;
    EstimatorPipeline at_configured_place(config);
    const Run still = drive(at_configured_place, nullptr, 0.0);

    // Reported from 60 s on: a place 10 deg of latitude south, with another declination.
    const double elsewhere[2] = {35.75, 126.63};
    const auto field =
        maghead::geomag::MagneticModel::wmm2025().field({elsewhere[0], elsewhere[1], 0.0}, 2026.0);
    REQUIRE(field);
    const auto here = maghead::geomag::MagneticModel::wmm2025().field({45.75, 126.63, 0.0}, 2026.0);
    REQUIRE(std::abs(field->declination_deg - here->declination_deg) > 2.0);
    EstimatorPipeline moved(config);
    const Run run = drive(moved, elsewhere, 60.0);

    CHECK(std::abs(still.last_declination_deg - here->declination_deg) < 1e-9);
    CHECK(std::abs(run.last_declination_deg - field->declination_deg) < 1e-9);
    CHECK(run.max_true_minus_magnetic_error_deg < 1e-9);
    CHECK(run.max_yaw_error_deg < 1e-6);
    // The filter runs against magnetic north: the position changed nothing in it.
    CHECK(run.headings == still.headings);
    CHECK(run.last_magnetic_deg == still.last_magnetic_deg);
}
