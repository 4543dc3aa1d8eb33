#include "sim/csv.hpp"

#include <cstdarg>
#include <cstdio>

#include "common/rotation.hpp"

namespace maghead::sim {

namespace {

/// Appends printf-style text at out[used]; false once it no longer fits.
class Appender {
public:
    explicit Appender(std::span<char> out) : out_(out) {}
    __attribute__((format(printf, 2, 3))) void add(const char* format, ...) {
        if (failed_) return;
        std::va_list args;
        va_start(args, format);
        const int written = std::vsnprintf(out_.data() + used_, out_.size() - used_, format, args);
        va_end(args);
        if (written < 0 || static_cast<std::size_t>(written) >= out_.size() - used_) {
            failed_ = true;
            return;
        }
        used_ += static_cast<std::size_t>(written);
    }
    std::size_t result() const { return failed_ ? 0 : used_; }

private:
    std::span<char> out_;
    std::size_t used_ = 0;
    bool failed_ = false;
};

}  // namespace

std::string truthCsvHeader(int imu_count) {
    std::string header =
        "t_s,device_time_us,host_time_us,phase,heading_deg,qw,qx,qy,qz,roll_deg,pitch_deg,static,disturbed,"
        "lat_deg,lon_"
        "deg,"
        "vel_n,vel_e,vel_d";
    for (int i = 0; i < imu_count; ++i) {
        const std::string suffix = i == 0 ? "" : "_" + std::to_string(i + 1);
        for (const char* column :
             {"packet_counter", "hard_iron_x", "hard_iron_y", "hard_iron_z", "gyro_bias_x", "gyro_bias_y",
              "gyro_bias_z", "accel_bias_x", "accel_bias_y", "accel_bias_z"})
            header += std::string(",") + column + suffix;
    }
    return header;
}

std::size_t formatTruthCsvRow(const Frame& frame, std::int64_t host_time_us, std::span<char> out) {
    const Truth& t = frame.truth;
    Appender row(out);
    row.add("%.6f,%lld,%lld,%d,%.9f,%.12f,%.12f,%.12f,%.12f,%.9f,%.9f,%d,%d,%.9f,%.9f,%.6f,%.6f,%.6f", t.t_s,
            static_cast<long long>(frame.imu[0].sample.device_time_us), static_cast<long long>(host_time_us),
            t.phase, radToDeg(t.heading_rad), t.q_nb.w(), t.q_nb.x(), t.q_nb.y(), t.q_nb.z(),
            radToDeg(t.roll_rad), radToDeg(t.pitch_rad), t.is_static ? 1 : 0, t.disturbed ? 1 : 0,
            t.latitude_deg, t.longitude_deg, t.vel_ned_mps.x(), t.vel_ned_mps.y(), t.vel_ned_mps.z());
    for (int i = 0; i < frame.imu_count; ++i) {
        const ImuOutput& imu = frame.imu[i];
        row.add(",%u,%.9f,%.9f,%.9f,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e", static_cast<unsigned>(imu.packet_counter),
                imu.hard_iron.x(), imu.hard_iron.y(), imu.hard_iron.z(), imu.gyro_bias.x(), imu.gyro_bias.y(),
                imu.gyro_bias.z(), imu.accel_bias.x(), imu.accel_bias.y(), imu.accel_bias.z());
    }
    return row.result();
}

std::string interchangeCsvHeader() {
    return "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz,moving,vel_"
           "n,vel_e";
}

std::size_t formatInterchangeCsvRow(const Frame& frame, int imu_index, double mag_unit_nT,
                                    double declination_rad, std::span<char> out) {
    const ImuOutput& imu = frame.imu[imu_index];
    const ImuSample& s = imu.sample;
    // Sensor -> NED (true) -> NED (magnetic north: rotated by -D about down) -> ENU.
    Eigen::Matrix3d ned_to_enu;
    ned_to_enu << 0, 1, 0, 1, 0, 0, 0, 0, -1;
    const Eigen::Quaterniond q_ref =
        (Eigen::Quaterniond(ned_to_enu) *
         Eigen::Quaterniond(Eigen::AngleAxisd(-declination_rad, Eigen::Vector3d::UnitZ())) * imu.q_ns)
            .normalized();
    const double sign = q_ref.w() < 0.0 ? -1.0 : 1.0;  // the same rotation, written with w >= 0
    Appender row(out);
    row.add("%.6f,%.9e,%.9e,%.9e,%.9e,%.9e,%.9e", frame.truth.t_s, s.gyr.x(), s.gyr.y(), s.gyr.z(), s.acc.x(),
            s.acc.y(), s.acc.z());
    if (s.has_mag) {
        const Eigen::Vector3d mag_uT = s.mag * (mag_unit_nT / 1000.0);
        row.add(",%.6f,%.6f,%.6f", mag_uT.x(), mag_uT.y(), mag_uT.z());
    } else {
        row.add(",nan,nan,nan");
    }
    row.add(",%.12f,%.12f,%.12f,%.12f,%d", sign * q_ref.w(), sign * q_ref.x(), sign * q_ref.y(),
            sign * q_ref.z(), frame.truth.is_static ? 0 : 1);
    if (frame.gnss.valid)
        row.add(",%.4f,%.4f", frame.gnss.vel_ned_mps.x(), frame.gnss.vel_ned_mps.y());
    else
        row.add(",nan,nan");
    return row.result();
}

}  // namespace maghead::sim
