#pragma once

// The configuration: what config/magheadd.yaml can say, with its defaults. magheadd reads it,
// and so does maghead-offline (its estimation keys), so that a recording replays offline with
// the daemon's own parameters. Every key is validated before anything is opened (see loadConfig).
// Config mirrors the file: each section is the member of its name and each key the member of
// that (`calibration.procedure.hold_s` is Config::calibration.procedure.hold_s; a key ending in
// _deg fills an angle in radians). estimatorParams() composes the estimator's parameters.

#include <Eigen/Core>
#include <cstdint>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "estimation/estimator.hpp"
#include "xbus/protocol.hpp"

namespace maghead::settings {

/// Which clock utime is on.
enum class UtimeSource : std::uint8_t {
    kHost = 0,     ///< "host": the host's clock (the clock model)
    kGnssUtc = 1,  ///< "gnss_utc": the device's UTC while it has a GNSS fix (the host's until the first)
};

struct DeviceConfig {
    /// Serial path, tty:PATH (termios), tcp://HOST:PORT, file:CAPTURE, or lcm:CHANNEL.
    std::string path = "/dev/ttyUSB0";
    int baud = 115200;             ///< line rate, bit/s (8N1, no flow control)
    bool read_only = false;        ///< never write to the device (a receive-only link): no setup, just listen
    bool configure_output = true;  ///< write the output configuration below at start
    int sample_rate_hz = 100;      ///< inertial outputs and time, Hz
    int mag_rate_hz = 100;         ///< magnetic field, Hz (the MTi-G710 gives at most 100)
    xbus::Precision precision = xbus::Precision::Float32;  ///< float32 | fp1220 | fp1632 | float64
    /// also ask for LatLon, VelocityXYZ and UtcTime (4 Hz): the MTi-G710's GNSS position (for the
    /// WMM), velocity (for learning while driving) and time
    bool gnss_outputs = true;
    double silence_timeout_s = 1.0;  ///< no frame for this long: the device is gone, reopen
    double reconnect_min_s = 0.25;   ///< first backoff after a failure, s
    double reconnect_max_s = 8.0;    ///< backoff cap, s
    double setup_timeout_s = 0.5;    ///< wait for each reply during setup, s
    int setup_retries = 4;           ///< tries per setup command
    /// From the physical sample to the first byte of its frame on the wire, us: subtracted from
    /// the clock model's host time (config/magheadd.yaml says what Xsens documents per model).
    int output_delay_us = 0;
    UtimeSource utime_source = UtimeSource::kHost;
};

/// Where the reference field comes from.
enum class GeomagneticSource : std::uint8_t {
    kWmm = 0,    ///< "wmm": the World Magnetic Model at the configured (or the device's GNSS) position
    kFixed = 1,  ///< "fixed": the declination, inclination and intensity configured
};

/// How the IMU sits in the vehicle.
struct MountingConfig {
    /// R_bs: rotates sensor-frame vectors into the body frame (x forward, y right, z down).
    Eigen::Matrix3d rotation_body_from_sensor = estimation::HeadingFilterParams{}.mounting;
};

struct GeomagneticConfig {
    GeomagneticSource source = GeomagneticSource::kWmm;
    double declination_deg = 0.0;     ///< fixed: east positive, deg
    double inclination_deg = 60.0;    ///< fixed: positive down, deg
    double latitude_deg = 45.75;      ///< wmm: geodetic latitude, deg (default: the paper's site)
    double longitude_deg = 126.63;    ///< wmm: longitude, deg east
    double height_m = 0.0;            ///< wmm: height above the WGS84 ellipsoid, m
    double decimal_year = 0.0;        ///< wmm: date as a decimal year; 0 = today
    bool use_device_position = true;  ///< wmm: follow the MTi-G710's LatLon when it reports one
    /// Magnetometer units: the reference intensity in device units. 0 = learn it from the data at
    /// the first rest (the Xsens unit is normalised to the field where it was last calibrated).
    double intensity_units = 0.0;
    double learn_rest_s =
        estimation::ReferenceParams{}.learn_rest_s;  ///< s of rest averaged to learn the field
};

struct EstimatorConfig {
    estimation::MotionMode mode = estimation::HeadingFilterParams{}.mode;
    int heading_decimation = 1;  ///< publish every Nth heading estimate
    /// No magnetometer reading used this long (s): the heading is labelled gyro-only.
    double gyro_only_after_s = estimation::MagHealthParams{}.gyro_only_after_s;
};

struct CalibrationConfig {
    std::string file = "/var/lib/magheadd/calibration.yaml";  ///< results, keyed by device id
    bool load_at_start = true;    ///< apply the file's calibration for this device at start
    bool save_on_success = true;  ///< write a successful calibration to the file
    /// Vehicle mode: keep the vehicle correction learnt while driving in the file (when it comes
    /// into use, each time its predicted heading error halves, and at the end of the run).
    bool save_learnt = true;
    estimation::CalibrationProcedureParams procedure;   ///< the hard-iron procedure's poses and bounds
    estimation::HardIronFilterParams hard_iron_filter;  ///< its filter, stage 1
};

/// Whose commands magheadd takes on <prefix>COMMAND.
enum class CommandSenders : std::uint8_t {
    kThisHost = 0,  ///< only datagrams whose source is one of this host's addresses
    kAny = 1,       ///< any host on the network (with ttl=1 and a route: the whole vehicle network)
};

/// magheadd's LCM provider by default: multicast that stays on this host (ttl=0).
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";
inline constexpr const char* kDefaultChannelPrefix = "MAGHEAD_";

struct LcmConfig {
    std::string url = kDefaultLcmUrl;  ///< LCM provider URL
    std::string channel_prefix =
        kDefaultChannelPrefix;  ///< channels are <prefix>IMU, HEADING, CALIBRATION, STATUS, COMMAND
    bool publish_imu = true;    ///< publish every decoded sample on <prefix>IMU
    /// Publish the device's bytes as read on <prefix>RAW (raw_t); CMD_PUBLISH_RAW switches it.
    bool publish_raw = false;
    CommandSenders commands_from = CommandSenders::kThisHost;
    /// A file holding the key (hex) that every command must be signed with; empty: none. Needed
    /// for commands_from: any.
    std::string command_key_file;
    double command_max_age_s = 30.0;  ///< a signed command's utime at most this far from our clock
};

struct RealtimeConfig {
    int priority = 0;          ///< SCHED_FIFO priority of the I/O and estimator threads, 0 = off
    bool lock_memory = false;  ///< mlockall() so that paging never stalls a sample
};

struct LogConfig {
    std::string level = "info";  ///< trace | debug | info | warn | error
};

/// The whole configuration, one member per section of the file.
struct Config {
    DeviceConfig device;
    MountingConfig mounting;
    GeomagneticConfig geomagnetic;
    EstimatorConfig estimator;
    estimation::StaticDetectorParams detector;
    CalibrationConfig calibration;
    /// The heading filter, stage 2. Its mode, mounting and gravity are not keys of `heading`:
    /// estimatorParams() takes them from estimator.mode, mounting and detector.gravity.
    estimation::HeadingFilterParams heading;
    estimation::VehicleCalibrationParams vehicle_calibration;
    estimation::VehicleLearningParams vehicle_learning;
    estimation::OnlineHardIronWiring online_hard_iron;
    LcmConfig lcm;
    RealtimeConfig realtime;
    LogConfig log;
};

/// The estimation chain's parameters (core/estimation) from the sections that set them. The
/// reference field's intensity, inclination and declination are left to the caller: they
/// depend on the place and on the source of the data.
estimation::EstimatorParams estimatorParams(const Config& config);

/// The words of estimator.mode (and of maghead-offline's --mode).
const std::vector<std::pair<std::string, estimation::MotionMode>>& motionModeNames();

/// One problem with a configuration, as a person reads it: "FILE:LINE: KEY: PROBLEM".
struct ConfigProblem {
    std::string file;
    int line = 0;  ///< 1-based; 0 when the problem has no line (a missing file)
    std::string key;
    std::string problem;
    std::string toString() const;
};

struct [[nodiscard]] ConfigResult {
    Config config;
    std::vector<ConfigProblem> problems;  ///< empty: the configuration is valid
    std::set<std::string> given;          ///< the keys the file set ("device.baud"), the rest are defaults
    bool ok() const { return problems.empty(); }
};

/// Reads and validates a YAML file. Keys left out keep their defaults; unknown keys, wrong types
/// and values out of range are problems, each naming its key and line.
ConfigResult loadConfig(const std::string& path);

/// Every key the configuration knows ("device.baud", ...), in the schema's order.
std::vector<std::string> configKeys();

/// The same from YAML text (`name` stands for the file in messages).
ConfigResult parseConfig(const std::string& yaml_text, const std::string& name);

}  // namespace maghead::settings
