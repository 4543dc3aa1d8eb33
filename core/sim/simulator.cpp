#include "sim/simulator.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "common/rotation.hpp"
#include "geomag/wmm.hpp"

namespace maghead::sim {

namespace {

// Random streams (the motion uses 1-3). Each IMU gets a block of its own.
constexpr std::uint64_t kGnssStream = 11;
constexpr std::uint64_t kCarIronStream = 12;
constexpr std::uint64_t kImuStreamBase = 100;
constexpr std::uint64_t kImuStreamsPerImu = 10;

// WGS84, for turning NED offsets into latitude and longitude.
constexpr double kEarthSemiMajor_m = 6378137.0;
constexpr double kEarthEccentricitySq = 6.69437999014e-3;

Eigen::Vector3d normal3(Rng& rng) {
    return {rng.normal(), rng.normal(), rng.normal()};
}

Eigen::Vector3d uniform3(Rng& rng, double max_abs) {
    return {rng.uniform(-max_abs, max_abs), rng.uniform(-max_abs, max_abs), rng.uniform(-max_abs, max_abs)};
}

/// One step of a first-order Gauss-Markov process with stationary std sigma.
void gaussMarkovStep(Eigen::Vector3d& state, double sigma, double correlation_s, double dt, Rng& rng) {
    if (sigma <= 0.0) {
        state.setZero();
        return;
    }
    const double decay = std::exp(-dt / correlation_s);
    state = decay * state + (sigma * std::sqrt(1.0 - decay * decay)) * normal3(rng);
}

Eigen::Vector3d randomDirection(Rng& rng) {
    const Eigen::Vector3d v = normal3(rng);
    return v.norm() > 0.0 ? Eigen::Vector3d(v.normalized()) : Eigen::Vector3d::UnitX();
}

/// The car's iron in device units (field_units: |m_n| in device units), drawn where not given.
CarIron drawCarIron(const CarIronParams& p, std::uint64_t seed, double field_units) {
    CarIron iron;
    if (!p.enabled) return iron;
    iron.enabled = true;
    Rng rng(seed, kCarIronStream);
    const Eigen::Vector3d hard_rel = p.hard_iron_rel.value_or(randomDirection(rng) * rng.uniform(0.05, 0.2));
    iron.hard_iron = hard_rel * field_units;
    if (p.soft_iron) {
        iron.soft_iron = *p.soft_iron;
    } else {
        Eigen::Matrix3d deviation;
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) deviation(r, c) = rng.uniform(-1.0, 1.0);
        deviation = 0.5 * (deviation + deviation.transpose()).eval();
        const double largest = deviation.cwiseAbs().maxCoeff();
        const double wanted = rng.uniform(0.0, 0.1);
        iron.soft_iron = Eigen::Matrix3d::Identity() + (largest > 0.0 ? wanted / largest : 0.0) * deviation;
    }
    iron.drive_field =
        p.drive_field_rel.value_or(randomDirection(rng) * p.drive_field_rel_norm) * field_units;
    return iron;
}

void validate(const SimParams& p) {
    auto fail = [](const std::string& why) { throw std::invalid_argument("simulator: " + why); };
    if (p.rate_hz <= 0 || p.rate_hz > 400 || kSampleTimeFineHz % p.rate_hz != 0)
        fail("rate_hz must be 1..400 and divide 10000 (got " + std::to_string(p.rate_hz) + ")");
    if (p.mag_rate_hz <= 0 || p.mag_rate_hz > 100 || p.mag_rate_hz > p.rate_hz ||
        p.rate_hz % p.mag_rate_hz != 0)
        fail("mag_rate_hz must be 1..100 and divide rate_hz (got " + std::to_string(p.mag_rate_hz) + ")");
    if (p.gnss_rate_hz <= 0 || p.gnss_rate_hz > p.rate_hz)
        fail("gnss_rate_hz must be 1..rate_hz (got " + std::to_string(p.gnss_rate_hz) + ")");
    if (p.calibration.follow && (p.scenario != Scenario::calibration || p.calibration.random_pose_count > 0))
        fail("calibration.follow is for the calibration scenario with its axis poses");
    if (!(p.mag_unit_nT > 0.0)) fail("mag_unit_nT must be > 0");
    if (!(p.gravity_mps2 > 0.0)) fail("gravity_mps2 must be > 0");
    if (std::abs(p.latitude_deg) > 89.0) fail("latitude_deg must be within +-89");
    if (p.first_sample_time_fine >= kSampleTimeFineWrap) fail("first_sample_time_fine must be < 864000000");
    for (int i = 0; i < p.imuCount(); ++i) {
        const ImuErrorParams& imu = p.imu[i];
        const Eigen::Matrix3d r = imu.R_bs;
        if (!(r * r.transpose()).isIdentity(1e-9) || std::abs(r.determinant() - 1.0) > 1e-9)
            fail("imu[" + std::to_string(i) + "].R_bs is not a rotation");
        if (imu.gyro_noise_density < 0.0 || imu.accel_noise_density < 0.0 || imu.mag_noise_nT < 0.0 ||
            imu.gyro_bias_instability < 0.0 || imu.accel_bias_instability < 0.0 ||
            imu.gyro_initial_bias_max < 0.0 || imu.accel_initial_bias_max < 0.0)
            fail("imu[" + std::to_string(i) + "] noise and bias figures must be >= 0");
        if (!(imu.gyro_bias_correlation_s > 0.0) || !(imu.accel_bias_correlation_s > 0.0))
            fail("imu[" + std::to_string(i) + "] bias correlation times must be > 0");
    }
    if (!(p.device_orientation.correlation_s > 0.0)) fail("device_orientation.correlation_s must be > 0");
    if (p.car_iron.drive_field_rel_norm < 0.0) fail("car_iron.drive_field_rel_norm must be >= 0");
    if (p.car_iron.soft_iron && !(p.car_iron.soft_iron->determinant() > 0.0))
        fail("car_iron.soft_iron must be invertible and keep the field's orientation (det > 0)");
}

}  // namespace

Simulator::Simulator(const SimParams& params)
    : params_((validate(params), params)), motion_(params_), gnss_rng_(params.seed, kGnssStream) {
    countSamples();
    if (params_.earth_field_nT) {
        earth_field_nT_ = *params_.earth_field_nT;
    } else {
        const geomag::GeodeticPosition where{params_.latitude_deg, params_.longitude_deg,
                                             params_.altitude_m / 1000.0};
        const geomag::FieldResult field = geomag::MagneticModel::wmm2025().field(where, params_.decimal_year);
        if (!field)
            throw std::invalid_argument("simulator: no WMM2025 field at the configured place and date: " +
                                        std::string(geomag::describe(field.error)));
        earth_field_nT_.intensity = field->total_nt;
        earth_field_nT_.inclination_rad = degToRad(field->inclination_deg);
        earth_field_nT_.declination_rad = degToRad(field->declination_deg);
    }
    earth_field_n_ = earth_field_nT_.fieldNedTrue() / params_.mag_unit_nT;
    car_iron_ = drawCarIron(params_.car_iron, params_.seed, earth_field_n_.norm());

    const Kinematics start = motion_.evaluate(0.0);
    previous_q_nb_ = start.q_nb;
    previous_vel_ = start.vel_n;
    previous_acc_ = start.acc_n;

    imus_.reserve(2);
    for (int i = 0; i < params_.imuCount(); ++i) {
        const std::uint64_t base = kImuStreamBase + kImuStreamsPerImu * static_cast<std::uint64_t>(i);
        ImuState imu{params_.imu[i],
                     Eigen::Quaterniond(params_.imu[i].R_bs).normalized(),
                     {},
                     {},
                     {},
                     {},
                     {},
                     {},
                     Rng(params_.seed, base + 0),
                     Rng(params_.seed, base + 1),
                     Rng(params_.seed, base + 2),
                     {},
                     Rng(params_.seed, base + 4)};
        Rng bias_rng(params_.seed, base + 3);
        const ImuErrorParams& e = imu.params;
        imu.gyro_bias0 =
            e.gyro_initial_bias ? *e.gyro_initial_bias : uniform3(bias_rng, e.gyro_initial_bias_max);
        imu.accel_bias0 =
            e.accel_initial_bias ? *e.accel_initial_bias : uniform3(bias_rng, e.accel_initial_bias_max);
        // The in-run parts start in their stationary distribution.
        imu.gyro_bias_walk = e.gyro_bias_instability * normal3(bias_rng);
        imu.accel_bias_walk = e.accel_bias_instability * normal3(bias_rng);
        imu.hard_iron_units = e.hard_iron_nT / params_.mag_unit_nT;
        imu.previous_q_ns = (start.q_nb * imu.q_bs).normalized();
        const DeviceOrientationErrorParams& o = params_.device_orientation;
        imu.orientation_error = Eigen::Vector3d(o.roll_pitch_std_rad, o.roll_pitch_std_rad, o.yaw_std_rad)
                                    .cwiseProduct(normal3(imu.orientation_rng));
        imus_.push_back(imu);
    }
}

void Simulator::countSamples() {
    sample_count_ = static_cast<std::int64_t>(std::floor(motion_.duration_s() * params_.rate_hz + 1e-9)) + 1;
}

double Simulator::takePose(const Eigen::Vector3d& up_axis) {
    const double hold_start = motion_.takePose(static_cast<double>(index_) * samplePeriod(), up_axis);
    countSamples();
    return hold_start;
}

void Simulator::endFollow() {
    motion_.end(static_cast<double>(index_) * samplePeriod());
    countSamples();
}

bool Simulator::next(Frame& frame) {
    if (index_ >= sample_count_) return false;
    const double dt = samplePeriod();
    const double t = static_cast<double>(index_) * dt;
    const Kinematics k = motion_.evaluate(t);

    // Position from the analytic velocity and acceleration (cubic Hermite: 4th order).
    if (index_ > 0)
        pos_ned_ += 0.5 * dt * (previous_vel_ + k.vel_n) + (dt * dt / 12.0) * (previous_acc_ - k.acc_n);
    previous_vel_ = k.vel_n;
    previous_acc_ = k.acc_n;

    Truth& truth = frame.truth;
    truth.index = index_;
    truth.t_s = t;
    truth.q_nb = k.q_nb;
    truth.heading_rad = headingOf(k.q_nb);
    truth.roll_rad = rollOf(k.q_nb);
    truth.pitch_rad = pitchOf(k.q_nb);
    truth.is_static = k.is_static;
    truth.disturbed = k.disturbance_envelope > 0.0;
    truth.in_vehicle = k.in_vehicle;
    truth.phase = k.phase;
    truth.omega_b = rotationVectorOf(previous_q_nb_.conjugate() * k.q_nb) / dt;
    if (index_ == 0) truth.omega_b.setZero();
    previous_q_nb_ = k.q_nb;
    const Eigen::Vector3d gravity_n(0.0, 0.0, params_.gravity_mps2);
    const Eigen::Matrix3d c_bn = k.q_nb.toRotationMatrix().transpose();
    truth.specific_force_b = c_bn * (k.acc_n - gravity_n) + k.extra_acc_b;
    truth.pos_ned_m = pos_ned_;
    truth.vel_ned_mps = k.vel_n;
    {
        const double lat0 = degToRad(params_.latitude_deg);
        const double s = std::sin(lat0);
        const double w = std::sqrt(1.0 - kEarthEccentricitySq * s * s);
        const double r_meridian = kEarthSemiMajor_m * (1.0 - kEarthEccentricitySq) / (w * w * w);
        const double r_normal = kEarthSemiMajor_m / w;
        truth.latitude_deg =
            params_.latitude_deg + radToDeg(pos_ned_.x() / (r_meridian + params_.altitude_m));
        truth.longitude_deg = params_.longitude_deg +
                              radToDeg(pos_ned_.y() / ((r_normal + params_.altitude_m) * std::cos(lat0)));
        truth.altitude_m = params_.altitude_m - pos_ned_.z();
    }
    truth.earth_field_n = earth_field_n_;
    truth.disturbance_n = motion_.disturbanceNed(t, k.disturbance_envelope, earth_field_n_.norm());
    const Eigen::Vector3d field_n = earth_field_n_ + truth.disturbance_n;
    // The field at the device in the body frame: the car's iron acts only while it is in the car.
    const bool car_iron_acts = car_iron_.enabled && k.in_vehicle;
    Eigen::Vector3d field_b = c_bn * field_n;
    if (car_iron_acts)
        field_b =
            car_iron_.soft_iron * field_b + car_iron_.hard_iron + k.drive_current * car_iron_.drive_field;

    const DeviceOrientationErrorParams& o = params_.device_orientation;
    const Eigen::Vector3d orientation_sigma(o.roll_pitch_std_rad, o.roll_pitch_std_rad, o.yaw_std_rad);
    const bool has_mag = (index_ % (params_.rate_hz / params_.mag_rate_hz)) == 0;
    const double sqrt_rate = std::sqrt(static_cast<double>(params_.rate_hz));
    const std::int64_t ticks_per_sample = kSampleTimeFineHz / params_.rate_hz;

    frame.imu_count = static_cast<int>(imus_.size());
    for (std::size_t i = 0; i < imus_.size(); ++i) {
        ImuState& imu = imus_[i];
        const ImuErrorParams& e = imu.params;
        ImuOutput& out = frame.imu[i];
        const Eigen::Quaterniond q_ns = (k.q_nb * imu.q_bs).normalized();
        const Eigen::Matrix3d r_sb = e.R_bs.transpose();
        const Eigen::Matrix3d c_sn = q_ns.toRotationMatrix().transpose();

        if (index_ > 0) {
            gaussMarkovStep(imu.gyro_bias_walk, e.gyro_bias_instability, e.gyro_bias_correlation_s, dt,
                            imu.gyro_rng);
            gaussMarkovStep(imu.accel_bias_walk, e.accel_bias_instability, e.accel_bias_correlation_s, dt,
                            imu.accel_rng);
        }
        out.gyro_bias = imu.gyro_bias0 + imu.gyro_bias_walk;
        out.accel_bias = imu.accel_bias0 + imu.accel_bias_walk;
        out.hard_iron = imu.hard_iron_units;
        out.soft_iron = e.soft_iron;
        out.q_ns = q_ns;

        const Eigen::Vector3d true_rate_s =
            index_ == 0 ? Eigen::Vector3d::Zero()
                        : Eigen::Vector3d(rotationVectorOf(imu.previous_q_ns.conjugate() * q_ns) / dt);
        imu.previous_q_ns = q_ns;
        // White noise of density N (per sqrt(Hz)) sampled at f has std N sqrt(f).
        ImuSample& sample = out.sample;
        sample.device_time_us = static_cast<std::int64_t>(params_.first_sample_time_fine) * 100 +
                                index_ * (1000000 / params_.rate_hz);
        sample.gyr = true_rate_s + out.gyro_bias + (e.gyro_noise_density * sqrt_rate) * normal3(imu.gyro_rng);
        sample.acc = r_sb * truth.specific_force_b + out.accel_bias +
                     (e.accel_noise_density * sqrt_rate) * normal3(imu.accel_rng);
        sample.has_gyr = true;
        sample.has_acc = true;
        sample.has_mag = has_mag;
        if (has_mag) {
            // Without the car's iron, exactly as before it existed (recorded expectations hold).
            const Eigen::Vector3d field_s =
                car_iron_acts ? Eigen::Vector3d(r_sb * field_b) : Eigen::Vector3d(c_sn * field_n);
            sample.mag = e.soft_iron * field_s + imu.hard_iron_units +
                         (e.mag_noise_nT / params_.mag_unit_nT) * normal3(imu.mag_rng);
        } else {
            sample.mag.setZero();
        }
        // The onboard filter's error: a slowly drifting roll/pitch/yaw error, applied in NED.
        if (index_ > 0) {
            const double decay = std::exp(-dt / o.correlation_s);
            imu.orientation_error =
                decay * imu.orientation_error +
                std::sqrt(1.0 - decay * decay) * orientation_sigma.cwiseProduct(normal3(imu.orientation_rng));
        }
        const Eigen::Vector3d& err = imu.orientation_error;
        out.device_q_ns = (quatFromEuler(err.z(), err.y(), err.x()) * q_ns).normalized();
        out.packet_counter = static_cast<std::uint16_t>((params_.first_packet_counter + index_) & 0xFFFF);
        out.sample_time_fine = static_cast<std::uint32_t>(
            (static_cast<std::int64_t>(params_.first_sample_time_fine) + index_ * ticks_per_sample) %
            static_cast<std::int64_t>(kSampleTimeFineWrap));
    }

    GnssOutput& gnss = frame.gnss;
    gnss.valid =
        motion_.isDrive() && (index_ * params_.gnss_rate_hz) % params_.rate_hz < params_.gnss_rate_hz;
    if (gnss.valid) {
        const double noise_deg = radToDeg(params_.gnss_position_noise_m / kEarthSemiMajor_m);
        gnss.latitude_deg = truth.latitude_deg + noise_deg * gnss_rng_.normal();
        gnss.longitude_deg =
            truth.longitude_deg + noise_deg / std::cos(degToRad(truth.latitude_deg)) * gnss_rng_.normal();
        gnss.altitude_m = truth.altitude_m + 2.0 * params_.gnss_position_noise_m * gnss_rng_.normal();
        gnss.vel_ned_mps = truth.vel_ned_mps + params_.gnss_velocity_noise_mps * normal3(gnss_rng_);
    }
    ++index_;
    return true;
}

}  // namespace maghead::sim
