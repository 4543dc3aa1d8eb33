// maghead-offline: the estimation core run on a file, one estimate per input sample.
// Exit status: 0 done, 1 the run itself failed (calibration failed), 2 bad options or files.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iostream>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "command_line.hpp"
#include "common/angles.hpp"
#include "common/revision.hpp"
#include "config.hpp"
#include "estimation/estimator.hpp"
#include "estimation/vehicle_calibration.hpp"
#include "geomag/wmm.hpp"
#include "input.hpp"
#include "tool_options.hpp"

using namespace maghead;
using namespace maghead::offline;

namespace {

const char* kUsage = R"(Usage: maghead-offline (--csv IN | --xbus CAPTURE) --out OUT.csv [options]

input
  --csv IN                  interchange CSV (t_s,gyr_*,acc_*,mag_* by column name)
  --xbus CAPTURE            raw Xbus byte stream from an MTi
  --mag-unit uT|nT|au       the magnetometer's unit (default: au for --xbus, uT for --csv)
output
  --out OUT.csv             t_s,qw,qx,qy,qz,heading_deg,heading_std_deg,roll_deg,pitch_deg,
                            is_static,mag_status (heading: true, 0..360)
  --frame ned|enu           ned (default): q rotates body vectors into NED;
                            enu: q rotates sensor vectors into ENU
estimation
  --mode vehicle|free       vehicle (default): magnetometer only in motion, flat-road
                            pseudo-observation; free: accelerometer also in motion
  --calibrate               run the calibration procedure on the start of the file
  --calibrate-vehicle       the in-vehicle calibration (circles, or any drive through every
                            heading) on the start of the file, on top of --calibration's
                            sensor calibration if given; then stage 2 on the whole file with it
  --calibration FILE        use a stored calibration (magheadd's calibration file): the
                            sensor's and, made with the same mounting, the vehicle's
  --save-calibration FILE   add the calibration found by --calibrate or --calibrate-vehicle
                            to such a file; without either, the vehicle correction learnt
                            while driving (vehicle mode), when it came into use
  --device-id ID            its record for this device (hex; default: the capture's
                            DeviceId, else the file's only record)
  --config FILE             magheadd's YAML configuration (its estimation and
                            geomagnetic keys)
reference field (default: learnt from the data: calibration, else the first rest)
  --declination-deg D  --inclination-deg I  --field-intensity F (magnetometer units)
  --lat DEG --lon DEG [--date YYYY-MM-DD|decimal-year]   World Magnetic Model 2025
timing
  --timing-runs N           run the estimation N times on fresh estimators and report the
                            fastest run's cost per sample (default 1), as a benchmark takes
                            the best of several runs
  --version                 print the version and exit
  -h, --help                this text
)";

double decimalYearOf(const std::optional<std::string>& date) {
    if (!date) {  // today, from the system clock (the tool may read clocks; the core may not)
        const std::time_t now = std::time(nullptr);
        std::tm utc{};
        gmtime_r(&now, &utc);
        geomag::CalendarDate d;
        d.year = utc.tm_year + 1900;
        d.month = utc.tm_mon + 1;
        d.day = utc.tm_mday;
        return *geomag::decimalYear(d);
    }
    int y = 0, m = 0, d = 0;
    char tail = 0;
    if (std::sscanf(date->c_str(), "%d-%d-%d%c", &y, &m, &d, &tail) == 3) {
        geomag::CalendarDate cd;
        cd.year = y;
        cd.month = m;
        cd.day = d;
        const auto year = geomag::decimalYear(cd);
        if (!year) throw UsageError("--date: no such date " + *date);
        return *year;
    }
    char* end = nullptr;
    const double year = std::strtod(date->c_str(), &end);
    if (end == date->c_str() || *end != '\0') throw UsageError("--date must be YYYY-MM-DD or a decimal year");
    return year;
}

struct Options {
    std::string csv, xbus, out, calibration_in, calibration_out;
    std::optional<std::uint64_t> device_id;  ///< the record to use in a calibration file
    bool calibrate = false;
    bool calibrate_vehicle = false;
    bool enu = false;
    long timing_runs = 1;  ///< the estimation repeated on fresh estimators; the fastest is reported
};

/// The in-vehicle calibration on the start of the recording, reported on stderr. Its result
/// (vehicle.valid false when it failed).
estimation::Calibration calibrateVehicle(const InputRecording& rec, const estimation::Calibration& stage1,
                                         const estimation::EstimatorParams& params, MagUnit unit) {
    estimation::VehicleCalibrationParams vehicle_params = params.vehicle_calibration;
    vehicle_params.nt_per_unit = nanoTeslaPerUnit(unit).value_or(0.0);
    estimation::VehicleCalibration calibration(vehicle_params);
    calibration.start(stage1, params.heading.mounting,
                      estimation::vehicleCalibrationReference(params, stage1));
    for (const ImuSample& sample : rec.samples) {
        calibration.update(sample);
        if (calibration.progress().step != estimation::VehicleCalibrationStep::kCollecting) break;
    }
    const auto& progress = calibration.progress();
    const auto& quality = calibration.quality();
    std::fprintf(stderr, "vehicle calibration: %s", estimation::toString(progress.step));
    if (progress.step == estimation::VehicleCalibrationStep::kFailed)
        std::fprintf(stderr, " (%s: %s)", estimation::toString(progress.failure),
                     calibration.failureDetail());
    std::fprintf(stderr, " after %.1f s, %d of 8 sectors, %d samples (per sector:", progress.elapsed_s,
                 progress.sectors_covered, progress.samples);
    for (const int samples : progress.sector_samples) std::fprintf(stderr, " %d", samples);
    std::fprintf(stderr, "), %.0f %% tilted\n", 100.0 * progress.tilted_fraction);
    if (progress.step == estimation::VehicleCalibrationStep::kCollecting) {
        std::fprintf(stderr,
                     "maghead-offline: the recording ends before the vehicle calibration's coverage "
                     "(about %.0f deg more turning needed)\n",
                     radToDeg(progress.remaining_turn_rad));
        return {};
    }
    if (quality.used_samples > 0)
        std::fprintf(stderr,
                     "vehicle calibration: residual %.2f %% of the field (%.0f nT), %.1f %% outliers, "
                     "predicted heading error %.2f deg\n",
                     100.0 * quality.residual_rel, quality.residual_nT, 100.0 * quality.outlier_fraction,
                     radToDeg(quality.predicted_heading_std));
    if (progress.step != estimation::VehicleCalibrationStep::kDone) return {};
    const estimation::VehicleCorrection& v = calibration.result().vehicle;
    std::cerr << "vehicle calibration: offset (body) [" << v.offset_b.transpose() << "] std ["
              << v.offset_std_b.transpose() << "], level soft iron [" << v.soft_iron_b(0, 0) << " "
              << v.soft_iron_b(0, 1) << "; " << v.soft_iron_b(1, 0) << " " << v.soft_iron_b(1, 1)
              << "], vertical offset "
              << (v.vertical_from_reference ? "from the reference's vertical field"
                                            : "not observable (no reference)")
              << "\n";
    return calibration.result();
}

}  // namespace

int main(int argc, char** argv) {
    Options opt;
    ToolConfig config;
    try {
        std::string config_path, frame = "ned";
        std::optional<estimation::MotionMode> mode;
        bool version = false, help = false;
        settings::CommandLine command_line;
        command_line.text("--csv", &opt.csv);
        command_line.text("--xbus", &opt.xbus);
        command_line.text("--out", &opt.out);
        command_line.choice("--mag-unit", &config.mag_unit, magUnitNames());
        command_line.choice("--frame", &frame, {"ned", "enu"});
        command_line.choice("--mode", &mode, settings::motionModeNames());
        command_line.flag("--calibrate", &opt.calibrate);
        command_line.flag("--calibrate-vehicle", &opt.calibrate_vehicle);
        command_line.text("--calibration", &opt.calibration_in);
        command_line.text("--save-calibration", &opt.calibration_out);
        command_line.hex("--device-id", &opt.device_id);
        command_line.text("--config", &config_path);
        ReferenceOverrides given;
        command_line.number("--declination-deg", &given.declination_deg, -180.0, 180.0);
        command_line.number("--inclination-deg", &given.inclination_deg, -90.0, 90.0);
        command_line.number("--field-intensity", &given.field_intensity, 0.0, 1e12);
        command_line.number("--lat", &given.latitude_deg, -90.0, 90.0);
        command_line.number("--lon", &given.longitude_deg, -180.0, 180.0);
        command_line.text("--date", &given.date);
        command_line.integer("--timing-runs", &opt.timing_runs, 1, 100);
        command_line.versionAndHelp(&version, &help);
        if (!command_line.parse(argc, argv)) throw UsageError(command_line.error());
        if (help) {
            std::cout << kUsage;
            return 0;
        }
        if (version) {
            std::cout << versionLine("maghead-offline") << "\n";
            return 0;
        }
        // The configuration file first, so that what the command line gives overrides it.
        if (!config_path.empty()) loadConfigFile(config_path, config);
        if (mode) config.estimator.heading.mode = *mode;
        opt.enu = frame == "enu";
        ReferenceOverrides& reference = config.reference;
        using Override = std::pair<const std::optional<double>*, std::optional<double>*>;
        for (const auto& [from, to] : {Override{&given.declination_deg, &reference.declination_deg},
                                       Override{&given.inclination_deg, &reference.inclination_deg},
                                       Override{&given.field_intensity, &reference.field_intensity},
                                       Override{&given.latitude_deg, &reference.latitude_deg},
                                       Override{&given.longitude_deg, &reference.longitude_deg}}) {
            if (*from) *to = *from;
        }
        if (given.date) reference.date = given.date;
        if (opt.csv.empty() == opt.xbus.empty()) throw UsageError("give exactly one of --csv and --xbus");
        if (opt.out.empty()) throw UsageError("--out is required");
        if (opt.calibrate && opt.calibrate_vehicle)
            throw UsageError(
                "--calibrate and --calibrate-vehicle exclude each other (calibrate the sensor first)");
        if (opt.calibrate && !opt.calibration_in.empty())
            throw UsageError("--calibrate and --calibration exclude each other");
        if (config.reference.latitude_deg.has_value() != config.reference.longitude_deg.has_value())
            throw UsageError("--lat and --lon go together");
        if (config.reference.field_intensity && !(*config.reference.field_intensity > 0.0))
            throw UsageError("--field-intensity must be > 0");
    } catch (const UsageError& error) {
        std::cerr << "maghead-offline: " << error.what() << "\n" << kUsage;
        return 2;
    }

    try {
        const InputRecording rec = opt.csv.empty() ? readXbus(opt.xbus) : readCsv(opt.csv);
        const MagUnit unit =
            config.mag_unit.value_or(opt.csv.empty() ? MagUnit::kDevice : MagUnit::kMicroTesla);
        auto& ref = config.reference;
        estimation::EstimatorParams params = config.estimator;
        params.calibrate_first = opt.calibrate;

        // The World Magnetic Model where asked (--lat/--lon) or where the capture's GNSS says.
        std::optional<double> lat = ref.latitude_deg, lon = ref.longitude_deg;
        if (!lat && rec.latitude_deg) {
            lat = rec.latitude_deg;
            lon = rec.longitude_deg;
        }
        if (lat) {
            geomag::GeodeticPosition where;
            where.latitude_deg = *lat;
            where.longitude_deg = *lon;
            const auto field = geomag::MagneticModel::wmm2025().field(where, decimalYearOf(ref.date));
            if (!field)
                throw UsageError(std::string("World Magnetic Model: ") +
                                 std::string(geomag::describe(field.error)));
            if (!ref.declination_deg) ref.declination_deg = field->declination_deg;
            // Intensity and dip from the model only where the unit is known and the data give
            // none (a calibration measures them where the vehicle is).
            const auto nt = nanoTeslaPerUnit(unit);
            if (nt && !opt.calibrate && opt.calibration_in.empty()) {
                if (!ref.field_intensity) ref.field_intensity = field->total_nt / *nt;
                if (!ref.inclination_deg) ref.inclination_deg = field->inclination_deg;
            }
        }
        params.reference.declination = degToRad(ref.declination_deg.value_or(0.0));
        if (ref.field_intensity) params.reference.intensity = *ref.field_intensity;
        if (ref.inclination_deg) params.reference.inclination = degToRad(*ref.inclination_deg);

        const std::optional<std::uint64_t> device_id = opt.device_id ? opt.device_id : rec.device_id;
        std::optional<estimation::Calibration> start_calibration;
        estimation::Calibration loaded;
        if (!opt.calibration_in.empty()) {
            std::string warning;
            loaded =
                loadCalibrationFile(opt.calibration_in, device_id, params.heading.mounting, unit, warning);
            if (!warning.empty()) std::cerr << "maghead-offline: " << warning << "\n";
            start_calibration = loaded;
        }
        if (opt.calibrate_vehicle) {
            const estimation::Calibration found = calibrateVehicle(rec, loaded, params, unit);
            if (!found.vehicle.valid) return 1;
            start_calibration = found;
            if (!opt.calibration_out.empty())
                saveCalibrationFile(opt.calibration_out, found, device_id, unit);
        }

        // Each timing run starts a fresh estimator; the last run's rows are written. A row keeps
        // only what the file takes, so the timing is the estimator's, not the copying of its
        // whole output (the learning's state and the calibration's progress) into memory.
        struct Row {
            estimation::Quat q;  ///< as written: q_nb_true, or sensor to ENU
            double heading_true, heading_std, roll, pitch;
            const char* status;
            bool valid, is_static;
        };
        estimation::Mat3 enu_from_ned;
        enu_from_ned << 0, 1, 0, 1, 0, 0, 0, 0, -1;
        const estimation::Quat q_enu_ned(enu_from_ned);
        std::optional<estimation::Estimator> estimator;
        std::vector<Row> rows(rec.samples.size());
        double ns = std::numeric_limits<double>::infinity();
        for (long run = 0; run < opt.timing_runs; ++run) {
            estimator.emplace(params);
            if (start_calibration) estimator->setCalibration(*start_calibration);
            const auto start = std::chrono::steady_clock::now();
            for (std::size_t i = 0; i < rec.samples.size(); ++i) {
                const estimation::EstimatorOutput& o = estimator->update(rec.samples[i]);
                rows[i] =
                    Row{opt.enu ? q_enu_ned * o.q_ns_true : o.q_nb_true,
                        o.heading_true,
                        o.heading_std,
                        o.roll,
                        o.pitch,
                        o.phase == estimation::EstimatorPhase::kHeading ? estimation::toString(o.mag_status)
                                                                        : estimation::toString(o.phase),
                        o.valid,
                        o.is_static};
            }
            const auto stop = std::chrono::steady_clock::now();
            const double run_ns = std::chrono::duration<double, std::nano>(stop - start).count() /
                                  static_cast<double>(rec.samples.size());
            ns = std::min(ns, run_ns);
        }

        std::ofstream out(opt.out);
        if (!out) throw UsageError("cannot write " + opt.out);
        out << "t_s,qw,qx,qy,qz,heading_deg,heading_std_deg,roll_deg,pitch_deg,is_static,mag_status\n";
        char line[512];
        for (std::size_t i = 0; i < rows.size(); ++i) {
            const Row& o = rows[i];
            if (!o.valid) {
                std::snprintf(line, sizeof line, "%.6f,nan,nan,nan,nan,nan,nan,nan,nan,%d,%s\n", rec.t_s[i],
                              o.is_static ? 1 : 0, o.status);
            } else {
                const estimation::Quat q = opt.enu ? o.q.normalized() : o.q;
                std::snprintf(line, sizeof line, "%.6f,%.9f,%.9f,%.9f,%.9f,%.4f,%.4f,%.4f,%.4f,%d,%s\n",
                              rec.t_s[i], q.w(), q.x(), q.y(), q.z(), wrapDeg360(radToDeg(o.heading_true)),
                              radToDeg(o.heading_std), radToDeg(o.roll), radToDeg(o.pitch),
                              o.is_static ? 1 : 0, o.status);
            }
            out << line;
        }
        out.close();
        if (!out) throw UsageError("error writing " + opt.out);

        std::cerr << "maghead-offline: " << rec.description << "; " << ns << " ns/sample\n";
        if (const estimation::VehicleLearningEstimate& learnt = estimator->output().learning;
            learnt.running) {
            std::fprintf(
                stderr,
                "vehicle learning: %lld course observations, %lld circle; offset (body) [%.4f %.4f %.4f] "
                "std [%.4f %.4f %.4f]; soft iron [%.4f %.4f %.4f]; predicted heading std %.2f deg; "
                "%s; misalignment %.2f deg std %.2f deg (%s)\n",
                static_cast<long long>(learnt.course_updates), static_cast<long long>(learnt.circle_updates),
                learnt.offset_b.x(), learnt.offset_b.y(), learnt.offset_b.z(), learnt.offset_std_b.x(),
                learnt.offset_std_b.y(), learnt.offset_std_b.z(), learnt.soft_iron.x(), learnt.soft_iron.y(),
                learnt.soft_iron.z(), radToDeg(learnt.predicted_heading_std),
                estimator->output().learning_applied ? "applied" : "not applied",
                radToDeg(learnt.misalignment), radToDeg(learnt.misalignment_std),
                estimator->output().misalignment_applied ? "applied to the heading" : "not applied");
        }
        if (!opt.calibration_out.empty() && !opt.calibrate && !opt.calibrate_vehicle) {
            const std::optional<estimation::Calibration> learnt = estimator->learntCalibration();
            if (!learnt) {
                std::cerr << "maghead-offline: --save-calibration: nothing to save: no procedure ran and no "
                             "vehicle correction learnt while driving came into use\n";
                return 1;
            }
            saveCalibrationFile(opt.calibration_out, *learnt, device_id, unit);
            std::fprintf(
                stderr,
                "vehicle learning: the learnt correction (predicted heading std %.2f deg) kept in %s\n",
                radToDeg(learnt->vehicle.predicted_heading_std), opt.calibration_out.c_str());
        }
        if (opt.calibrate) {
            const estimation::CalibrationProgress& progress = estimator->output().calibration;
            const auto c = estimator->calibrationResult();
            std::cerr << "calibration: " << estimation::toString(progress.step);
            if (progress.step == estimation::CalibrationStep::kFailed)
                std::cerr << " (" << estimation::toString(progress.failure) << ")";
            std::cerr << " after " << progress.elapsed_s << " s, " << progress.poses_counted
                      << " poses; hard iron [" << c.hard_iron.transpose() << "] std ["
                      << c.hard_iron_std.transpose() << "], field " << c.field_intensity << " dip "
                      << radToDeg(c.field_inclination) << " deg\n";
            if (progress.step != estimation::CalibrationStep::kDone) {
                std::cerr << "maghead-offline: calibration did not finish: "
                          << estimator->calibrationInstruction() << "\n";
                return 1;
            }
            if (!opt.calibration_out.empty()) saveCalibrationFile(opt.calibration_out, c, device_id, unit);
        }
    } catch (const UsageError& error) {
        std::cerr << "maghead-offline: " << error.what() << "\n";
        return 2;
    }
    return 0;
}
