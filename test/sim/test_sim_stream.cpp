// Every scenario as the byte stream maghead-sim writes to a file, decoded by our Xbus decoder and
// compared with the simulator's truth; and the CSV outputs read back.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "common/rotation.hpp"
#include "sim/csv.hpp"
#include "sim/device.hpp"
#include "xbus/framer.hpp"
#include "xbus/imu_sample.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/sample_stream.hpp"
#include "xbus/sample_tracker.hpp"

using namespace maghead::sim;
using maghead::angleBetween;
namespace xbus = maghead::xbus;
using maghead::degToRad;
using maghead::radToDeg;

namespace {

SimParams shortScenario(Scenario scenario) {
    SimParams params;
    params.scenario = scenario;
    params.calibration.hold_s = 20.0;
    params.parked.hold_s = 20.0;
    params.vehicle.initial_stop_s = 5.0;
    params.vehicle.final_stop_s = 5.0;
    DriveSegment segment;
    segment.length_m = 200.0;
    segment.disturbed = true;
    params.vehicle.segments = {segment, segment, segment};
    return params;
}

struct Check {
    std::size_t packets = 0;
    double worst_gyro_error = 0.0;         // |decoded - bias - true rate|, rad/s
    double worst_acc_error = 0.0;          // |decoded - bias - true specific force|, m/s^2 (at rest)
    double worst_mag_error = 0.0;          // |decoded - model|, device units
    double worst_orientation_error = 0.0;  // device quaternion vs true q_ns, rad
    std::uint64_t checksum_errors = 0, malformed = 0;
};

/// Streams one IMU of a scenario through the emulated device (as to a file) and checks every
/// decoded message against the frame it came from.
Check streamAndCheck(const SimParams& params, int imu_index) {
    Simulator sim(params);
    DeviceParams device_params;
    device_params.power_up_in_measurement = true;
    EmulatedDevice device(params, device_params, imu_index);
    xbus::Framer framer;
    xbus::SampleTracker tracker;
    Check check;
    Frame frame;
    while (sim.next(frame)) {
        device.onSample(frame);
        const ImuOutput& imu = frame.imu[imu_index];
        framer.feed(device.output(), [&](const xbus::Frame& f) {
            REQUIRE(f.mid == xbus::mid::kMtData2);
            const xbus::MtData2 m = xbus::decodeMtData2(f.payload);
            check.malformed += m.malformed_packets + m.unknown_packets;
            ++check.packets;
            const xbus::TrackedSample tracked = tracker.update(m);
            REQUIRE(tracked.lost_before == 0);
            REQUIRE(tracked.device_time_us);
            const auto sample = xbus::toImuSample(m, *tracked.device_time_us);
            REQUIRE(sample);
            // The device time is the simulator's, the values the simulator's in float32.
            REQUIRE(*tracked.device_time_us == imu.sample.device_time_us);
            REQUIRE((sample->acc - imu.sample.acc).norm() < 1e-5);
            REQUIRE((sample->gyr - imu.sample.gyr).norm() < 1e-6);
            // Truth plus noise: the noise is a few sigma at most.
            const Eigen::Matrix3d r_sb =
                imu.q_ns.toRotationMatrix().transpose() * frame.truth.q_nb.toRotationMatrix();
            const Eigen::Vector3d true_rate = r_sb * frame.truth.omega_b;
            check.worst_gyro_error =
                std::max(check.worst_gyro_error, (sample->gyr - imu.gyro_bias - true_rate).norm());
            if (frame.truth.is_static) {
                const Eigen::Vector3d true_force = r_sb * frame.truth.specific_force_b;
                check.worst_acc_error =
                    std::max(check.worst_acc_error, (sample->acc - imu.accel_bias - true_force).norm());
            }
            if (sample->has_mag) {
                const Eigen::Vector3d field_n = frame.truth.earth_field_n + frame.truth.disturbance_n;
                const Eigen::Vector3d model =
                    imu.soft_iron * (imu.q_ns.conjugate() * field_n) + imu.hard_iron;
                check.worst_mag_error = std::max(check.worst_mag_error, (sample->mag - model).norm());
            }
            if (m.quaternion) {
                const auto& q = m.quaternion->values;
                REQUIRE(m.quaternion->frame == xbus::CoordinateFrame::Ned);
                check.worst_orientation_error =
                    std::max(check.worst_orientation_error,
                             angleBetween(Eigen::Quaterniond(q[0], q[1], q[2], q[3]), imu.q_ns));
            }
        });
        device.clearOutput();
    }
    check.checksum_errors = framer.stats().checksum_errors + framer.stats().bytes_discarded;
    return check;
}

}  // namespace

TEST_CASE("every scenario streams cleanly and decodes to the truth plus noise", "[sim][stream]") {
    for (Scenario scenario :
         {Scenario::calibration, Scenario::vehicle, Scenario::parked, Scenario::two_imu}) {
        SimParams params = shortScenario(scenario);
        for (int imu = 0; imu < params.imuCount(); ++imu) {
            const Check c = streamAndCheck(params, imu);
            INFO(scenarioName(scenario)
                 << " imu " << imu + 1 << ": " << c.packets << " packets, worst gyro "
                 << radToDeg(c.worst_gyro_error) << " deg/s, accel at rest " << c.worst_acc_error
                 << " m/s^2, mag " << c.worst_mag_error << " units, device orientation "
                 << radToDeg(c.worst_orientation_error) << " deg");
            CHECK(c.packets == static_cast<std::size_t>(Simulator(params).sampleCount()));
            CHECK(c.checksum_errors == 0);
            CHECK(c.malformed == 0);
            // 100 Hz: gyro sigma 0.1 deg/s, accel 0.006 m/s^2, mag 50 nT = 0.001 units per axis.
            CHECK(radToDeg(c.worst_gyro_error) < 0.7);
            CHECK(c.worst_acc_error < 0.05);
            CHECK(c.worst_mag_error < 0.008);
            CHECK(c.worst_orientation_error < degToRad(4.0));
        }
    }
}

TEST_CASE("the truth CSV row carries the frame's truth", "[sim][csv]") {
    SimParams params = shortScenario(Scenario::two_imu);
    Simulator sim(params);
    Frame frame;
    for (int i = 0; i < 3000; ++i) REQUIRE(sim.next(frame));
    char buffer[1024];
    const std::size_t length = formatTruthCsvRow(frame, 1'765'000'012'345'678, buffer);
    REQUIRE(length > 0);
    std::vector<std::string> header, row;
    {
        std::stringstream h(truthCsvHeader(2)), r(std::string(buffer, length));
        for (std::string cell; std::getline(h, cell, ',');) header.push_back(cell);
        for (std::string cell; std::getline(r, cell, ',');) row.push_back(cell);
    }
    REQUIRE(header.size() == row.size());
    auto column = [&](const std::string& name) {
        for (std::size_t i = 0; i < header.size(); ++i)
            if (header[i] == name) return std::strtod(row[i].c_str(), nullptr);
        FAIL("no column " << name);
        return 0.0;
    };
    CHECK(column("t_s") == Approx(frame.truth.t_s));
    CHECK(row[2] == "1765000012345678");  // host_time_us, beside device_time_us
    CHECK(header[2] == "host_time_us");
    CHECK(column("heading_deg") == Approx(radToDeg(frame.truth.heading_rad)).margin(1e-8));
    CHECK(column("qz") == Approx(frame.truth.q_nb.z()).margin(1e-11));
    CHECK(column("static") == (frame.truth.is_static ? 1.0 : 0.0));
    CHECK(column("hard_iron_x") == Approx(frame.imu[0].hard_iron.x()));
    CHECK(column("hard_iron_x_2") == Approx(frame.imu[1].hard_iron.x()));
    CHECK(column("gyro_bias_z_2") == Approx(frame.imu[1].gyro_bias.z()).epsilon(1e-8));
    CHECK(column("packet_counter") == frame.imu[0].packet_counter);
    CHECK(formatTruthCsvRow(frame, 0, std::span<char>(buffer, 40)) == 0);  // too small: nothing half-written
}

TEST_CASE("the interchange CSV reads as the BROAD recordings do", "[sim][csv]") {
    SimParams params = shortScenario(Scenario::parked);
    params.imu[0] = ImuErrorParams::ideal();
    Simulator sim(params);
    Frame frame;
    REQUIRE(sim.next(frame));
    char buffer[512];
    const std::size_t length =
        formatInterchangeCsvRow(frame, 0, params.mag_unit_nT, sim.earthField_nT().declination_rad, buffer);
    REQUIRE(length > 0);
    std::vector<double> v;
    {
        std::stringstream r(std::string(buffer, length));
        for (std::string cell; std::getline(r, cell, ',');) v.push_back(std::strtod(cell.c_str(), nullptr));
    }
    REQUIRE(v.size() == 17);
    // The GNSS velocity where a fix came (parked: about zero), nan between fixes.
    REQUIRE(frame.gnss.valid);
    CHECK(v[15] == Approx(frame.gnss.vel_ned_mps.x()).margin(1e-4));
    CHECK(v[16] == Approx(frame.gnss.vel_ned_mps.y()).margin(1e-4));
    REQUIRE(sim.next(frame));
    REQUIRE_FALSE(frame.gnss.valid);
    const std::size_t between =
        formatInterchangeCsvRow(frame, 0, params.mag_unit_nT, sim.earthField_nT().declination_rad, buffer);
    CHECK(std::string(buffer, between).ends_with(",nan,nan"));
    // The mag in uT, rotated by ref_q into ENU against magnetic north: (0, H, -Z) with no hard iron.
    const Eigen::Quaterniond q_ref(v[10], v[11], v[12], v[13]);
    const Eigen::Vector3d mag_enu = q_ref * Eigen::Vector3d(v[7], v[8], v[9]);
    const double f_uT = sim.earthField_nT().intensity / 1000.0;
    const double dip = sim.earthField_nT().inclination_rad;
    CHECK(mag_enu.x() == Approx(0.0).margin(1e-4));
    CHECK(mag_enu.y() == Approx(f_uT * std::cos(dip)).epsilon(1e-6));
    CHECK(mag_enu.z() == Approx(-f_uT * std::sin(dip)).epsilon(1e-6));
    // The accelerometer at rest, in ENU, points up.
    const Eigen::Vector3d acc_enu = q_ref * Eigen::Vector3d(v[4], v[5], v[6]);
    CHECK(acc_enu.z() == Approx(kStandardGravity).epsilon(1e-9));
    CHECK(v[14] == 0.0);  // parked: not moving
    CHECK(
        interchangeCsvHeader() ==
        "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz,moving,vel_n,"
        "vel_e");
}

TEST_CASE("the emulated GNSS velocity reaches the samples as north and east at the GNSS rate",
          "[sim][stream]") {
    SimParams params = shortScenario(Scenario::vehicle);
    Simulator sim(params);
    DeviceParams device_params;
    device_params.power_up_in_measurement = true;
    EmulatedDevice device(params, device_params, 0);
    xbus::Framer framer;
    xbus::SampleStream stream;
    Frame frame;
    GnssOutput last_fix;
    int with_velocity = 0, fixes = 0;
    double worst_error = 0.0, worst_noise = 0.0;
    while (sim.next(frame)) {
        if (frame.gnss.valid) {
            last_fix = frame.gnss;
            ++fixes;
            worst_noise = std::max(worst_noise, (frame.gnss.vel_ned_mps - frame.truth.vel_ned_mps).norm());
        }
        device.onSample(frame);
        framer.feed(device.output(), [&](const xbus::Frame& f) {
            const xbus::StreamSample* sample = stream.onMtData2(f.payload, std::nullopt);
            REQUIRE(sample != nullptr);
            if (!sample->imu.has_gnss_velocity) return;
            ++with_velocity;
            worst_error =
                std::max(worst_error, (sample->imu.gnss_velocity_ne - last_fix.vel_ned_mps.head<2>()).norm());
        });
        device.clearOutput();
    }
    INFO(with_velocity << " samples with a velocity, " << fixes << " fixes, worst decode error "
                       << worst_error << " m/s, worst noise " << worst_noise << " m/s");
    CHECK(fixes > 100);
    CHECK(std::abs(with_velocity - fixes) <= 1);  // one per fix (the first may come before the stream)
    CHECK(worst_error < 1e-5);                    // float32 on the wire
    CHECK(worst_noise > 0.0);
    CHECK(worst_noise < 6.0 * params.gnss_velocity_noise_mps);
}
