// The daemon's estimator pipeline on its own (no LCM): the declination it publishes is the one
// the estimator applied, fixed or from the World Magnetic Model at the device's position, and
// the true heading and attitude agree with it.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "common/angles.hpp"
#include "estimation/calibration.hpp"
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

namespace {

// A car drive with its own iron and GNSS through `pipeline` (seed 34, the sensor's bench record
// applied): the predicted heading errors of the learnt records it asked to keep, in order.
std::vector<double> keptStds(EstimatorPipeline& pipeline, std::uint64_t device_id) {
    maghead::sim::SimParams params;
    params.seed = 34;
    params.car_iron.enabled = true;
    maghead::sim::Simulator sim(params);
    maghead::settings::CalibrationRecord bench;
    bench.device_id = device_id;
    maghead::sim::Frame frame;
    REQUIRE(sim.next(frame));
    bench.hard_iron = frame.imu[0].hard_iron;
    bench.field_intensity = sim.earthField_nT().intensity / params.mag_unit_nT;
    bench.field_inclination_deg = radToDeg(sim.earthField_nT().inclination_rad);
    pipeline.setDeviceId(device_id);
    pipeline.applyCalibration(bench);
    HeadingReport heading;
    CalibrationReport calibration;
    std::vector<double> kept;
    do {
        QueuedSample sample;
        sample.imu = frame.imu[0].sample;
        sample.imu.has_gnss_velocity = frame.gnss.valid;
        sample.imu.gnss_velocity_ne = frame.gnss.vel_ned_mps.head<2>();
        sample.host_utime = 1'765'000'000'000'000 + sample.imu.device_time_us;
        if (!pipeline.process(sample, heading, calibration).learnt_to_save) continue;
        REQUIRE(pipeline.learntRecord());
        CHECK(pipeline.learntRecord()->device_id == device_id);
        CHECK(pipeline.learntRecord()->vehicle.source ==
              maghead::estimation::VehicleCorrectionSource::kLearnt);
        CHECK(pipeline.learntRecord()->hard_iron == bench.hard_iron);  // the sensor's part as applied
        kept.push_back(pipeline.learntRecord()->vehicle.predicted_heading_std);
    } while (sim.next(frame));
    return kept;
}

}  // namespace

TEST_CASE(
    "a learnt correction is kept as it comes into use, each time its error halves, and at the end if better",
    "[daemon][pipeline][vehicle_learning]") {
    maghead::settings::Config config;
    EstimatorPipeline pipeline(config);
    const std::vector<double> kept = keptStds(pipeline, 0x037003F8);
    INFO("kept with predicted heading errors (deg):" << [&] {
        std::string text;
        for (const double s : kept) text += " " + std::to_string(radToDeg(s));
        return text;
    }());
    REQUIRE(kept.size() >= 2);
    CHECK(kept.size() <= 8);
    CHECK(kept.front() < degToRad(3.0));  // apply_heading_std: it is in use
    for (std::size_t i = 1; i < kept.size(); ++i) CHECK(kept[i] < 0.5 * kept[i - 1]);
    // At the end: kept again only when better than the last kept, and then never twice.
    const auto last = pipeline.finalLearntRecord(1'765'000'000'000'000);
    if (last) CHECK(last->vehicle.predicted_heading_std < kept.back());
    CHECK_FALSE(pipeline.finalLearntRecord(1'765'000'000'000'000));
    // A calibration applied starts it again, from the stored vehicle correction's error.
    maghead::settings::CalibrationRecord stored = *pipeline.learntRecord();
    pipeline.applyCalibration(stored);
    CHECK_FALSE(pipeline.finalLearntRecord(1'765'000'000'000'000));  // not yet in use again

    // Off, or a device without an id: nothing is kept.
    config.calibration.save_learnt = false;
    EstimatorPipeline off(config);
    CHECK(keptStds(off, 0x037003F8).empty());
    config.calibration.save_learnt = true;
    EstimatorPipeline unnamed(config);
    CHECK(keptStds(unnamed, 0).empty());
}
