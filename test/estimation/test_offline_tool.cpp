// maghead-offline, the real binary, on real recordings (BROAD, Xsens captures) and bad input.
#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "calibration_store.hpp"
#include "child_process.hpp"
#include "column_file.hpp"
#include "common/angles.hpp"
#include "heading_error.hpp"
#include "sim/csv.hpp"
#include "sim/simulator.hpp"
#include "truth_table.hpp"

namespace {

const std::string kTool = std::string(MAGHEAD_BIN_DIR) + "/maghead-offline";
const maghead::test::TestDirectory kTmpDirectory("offline");
const std::string kTmp = kTmpDirectory.path + "/";

// maghead-offline reads the CSV interchange format (what a user's recording is): the BROAD trial's
// column file (data/broad) written out as a CSV in the test's folder, once per trial.
std::string broadCsv(const std::string& trial) {
    const std::string path = kTmp + trial + ".csv";
    if (!std::ifstream(path).good())
        maghead::test::writeCsv(
            maghead::test::readColumnFile(std::string(MAGHEAD_DATA_DIR) + "/broad/" + trial + ".cols.xz"),
            path);
    return path;
}

std::string last_log;  // stdout and stderr of the last run()

// Runs maghead-offline with whitespace-separated `args` (no path here has a space).
int run(const std::string& args) {
    std::vector<std::string> argv{kTool};
    std::istringstream words(args);
    for (std::string word; words >> word;) argv.push_back(word);
    const auto result = maghead::test::runToEnd(argv, {}, std::chrono::minutes(5));
    last_log = result.out + result.err;
    return result.exit_code.value_or(-1);
}

const std::string& lastLog() {
    return last_log;
}

// The named numeric columns of a CSV (the interchange format or maghead-offline's output), read by
// the tools' own reader; a column the file lacks fails the test.
struct Columns {
    maghead::tools::CsvColumns table;
    const std::vector<double>& operator[](const std::string& name) const {
        const std::vector<double>* column = table.number(name);
        if (column == nullptr) FAIL("no column " << name);
        return *column;
    }
    std::size_t rows() const { return table.rows; }
};

Columns readColumns(const std::string& path, const std::vector<std::string>& names) {
    auto loaded = maghead::tools::loadCsvColumns(path, names);
    INFO(loaded.error);
    REQUIRE(loaded.table);
    return Columns{std::move(*loaded.table)};
}

const std::vector<std::string> kOutputColumns = {
    "t_s", "qw", "qx", "qy", "qz", "heading_deg", "heading_std_deg"};

struct HeadingError {
    double rmse = 0.0, max = 0.0;
    long samples = 0;
    double within_3_sigma = 0.0;  ///< share of the scored samples with |error| <= 3 heading_std_deg
    double median_sigma = 0.0;    ///< deg
};

// data/README.md: e = q_est * inverse(q_ref), heading error = its rotation about the
// vertical (ENU z), over samples with moving = 1 and a valid reference.
HeadingError broadError(const std::string& input, const std::string& output) {
    const Columns in = readColumns(input, {"ref_qw", "ref_qx", "ref_qy", "ref_qz", "moving"});
    const Columns out = readColumns(output, kOutputColumns);
    REQUIRE(in.rows() == out.rows());
    HeadingError e;
    double sum = 0.0;
    long covered = 0;
    std::vector<double> sigmas;
    for (std::size_t i = 0; i < in.rows(); ++i) {
        if (in["moving"][i] != 1.0 || !std::isfinite(in["ref_qw"][i]) || !std::isfinite(out["qw"][i]))
            continue;
        const double angle = maghead::test::headingErrorDeg(
            Eigen::Quaterniond(out["qw"][i], out["qx"][i], out["qy"][i], out["qz"][i]),
            Eigen::Quaterniond(in["ref_qw"][i], in["ref_qx"][i], in["ref_qy"][i], in["ref_qz"][i]));
        sum += angle * angle;
        e.max = std::max(e.max, std::abs(angle));
        ++e.samples;
        const double sigma = out["heading_std_deg"][i];
        if (std::abs(angle) <= 3.0 * sigma) ++covered;
        sigmas.push_back(sigma);
    }
    e.rmse = std::sqrt(sum / static_cast<double>(std::max(1L, e.samples)));
    e.within_3_sigma = static_cast<double>(covered) / static_cast<double>(std::max(1L, e.samples));
    if (!sigmas.empty()) {
        std::nth_element(sigmas.begin(), sigmas.begin() + static_cast<long>(sigmas.size() / 2), sigmas.end());
        e.median_sigma = sigmas[sigmas.size() / 2];
    }
    return e;
}

/// A simulated recording written as interchange CSV in device units: the true heading of each row
/// and whether `scored` says to score it.
struct SimRecording {
    std::vector<double> heading_deg;
    std::vector<char> scored;
};

SimRecording writeSimCsv(
    const maghead::sim::SimParams& params, const std::string& csv,
    const std::function<bool(const maghead::sim::Simulator&, const maghead::sim::Truth&)>& scored) {
    maghead::sim::Simulator simulator(params);
    SimRecording recording;
    std::ofstream out(csv);
    out << "# simulated MTi-G710, core/sim seed " << params.seed << ", mag in device units\n";
    out << "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z\n";
    maghead::sim::Frame frame;
    char line[400];
    while (simulator.next(frame)) {
        const auto& s = frame.imu[0].sample;
        std::snprintf(line, sizeof line, "%.6f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n",
                      static_cast<double>(s.device_time_us) * 1e-6, s.gyr.x(), s.gyr.y(), s.gyr.z(),
                      s.acc.x(), s.acc.y(), s.acc.z(), s.mag.x(), s.mag.y(), s.mag.z());
        out << line;
        recording.heading_deg.push_back(maghead::radToDeg(frame.truth.heading_rad));
        recording.scored.push_back(scored(simulator, frame.truth));
    }
    return recording;
}

}  // namespace

// Consistency (issue 13): the published heading_std_deg covers the error, its median said beside it.
TEST_CASE(
    "maghead-offline on every BROAD recording: heading RMSE at most 1.5 x VQF's and 99 % within 3 sigma",
    "[offline][broad]") {
    // VQF 2.1.2 with its default parameters on the same recordings, scored the same way
    // (data/README.md, "BROAD").
    const std::pair<const char*, double> trials[] = {
        {"03_undisturbed_slow_rotation_C", 1.88},
        {"05_undisturbed_slow_rotation_with_breaks_B", 0.92},
        {"07_undisturbed_fast_rotation_B", 1.43},
        {"10_undisturbed_slow_translation_A", 1.78},
        {"14_undisturbed_slow_translation_with_breaks_B", 0.61},
        {"15_undisturbed_fast_translation_A", 2.26},
        {"25_disturbed_tapping_B", 1.57},
        {"30_disturbed_stationary_magnet_C", 2.25},
        {"32_disturbed_attached_magnet_1cm", 7.65},
        {"35_disturbed_attached_magnet_4cm", 0.86},
    };
    for (const auto& [trial, vqf_rmse] : trials) {
        const std::string input = broadCsv(trial);
        const std::string output = kTmp + trial + ".out.csv";
        REQUIRE(run("--csv " + input + " --mag-unit uT --frame enu --mode free --out " + output) == 0);
        const HeadingError e = broadError(input, output);
        INFO(trial << ": heading RMSE " << e.rmse << " deg (VQF " << vqf_rmse << "), max " << e.max
                   << " deg over " << e.samples << " samples, " << 100.0 * e.within_3_sigma
                   << " % within 3 sigma, median sigma " << e.median_sigma << " deg");
        CHECK(e.samples > 20000);
        CHECK(e.rmse <= 1.5 * vqf_rmse);
        CHECK(e.within_3_sigma >= 0.99);
    }
}

TEST_CASE("maghead-offline writes one row per Xbus message with inertial data", "[offline][xbus]") {
    const std::string output = kTmp + "einride-1.out.csv";
    REQUIRE(run("--xbus " + std::string(MAGHEAD_DATA_DIR) + "/xsens/einride-1/output.bin --out " + output) ==
            0);
    const auto loaded =
        maghead::tools::loadCsvColumns(output,
                                       {"t_s", "qw", "qx", "qy", "qz", "heading_deg", "heading_std_deg",
                                        "roll_deg", "pitch_deg", "is_static"},
                                       {"mag_status"});
    INFO(lastLog() << loaded.error);
    REQUIRE(loaded.table);
    // 100 frames: 96 carry inertial data (the others are GNSS-only messages); every column there.
    CHECK(loaded.table->rows == 96);
    CHECK(loaded.table->numeric_names.size() == 10);
    CHECK(loaded.table->word_names.size() == 1);
    const std::vector<double>& t = *loaded.table->number("t_s");
    CHECK(t.back() > t.front());
}

TEST_CASE("maghead-offline rejects bad options and files with status 2", "[offline][errors]") {
    const std::string broad = broadCsv("05_undisturbed_slow_rotation_with_breaks_B");
    CHECK(run("--bogus") == 2);
    CHECK(lastLog().find("unknown option '--bogus'") != std::string::npos);
    CHECK(run("--csv " + broad) == 2);  // no --out
    CHECK(lastLog().find("--out is required") != std::string::npos);
    CHECK(run("--csv /nonexistent.csv --out " + kTmp + "x.csv") == 2);
    CHECK(lastLog().find("cannot read the CSV file /nonexistent.csv: no such file") != std::string::npos);
    // A directory where a file belongs is named as such (it crashed the tool before).
    const std::string folder = kTmpDirectory.path;
    for (const std::string& option :
         {"--csv " + folder, "--xbus " + folder, "--csv " + broad + " --calibration " + folder}) {
        INFO(option);
        CHECK(run(option + " --out " + kTmp + "x.csv") == 2);
        CHECK(lastLog().find(folder + ": a directory, not a file") != std::string::npos);
    }
    CHECK(run("--csv " + broad + " --out " + kTmp + "x.csv --frame xyz") == 2);
    CHECK(run("--csv " + broad + " --out " + kTmp + "x.csv --mag-unit gauss") == 2);
    CHECK(run("--csv " + broad + " --out " + kTmp + "x.csv --lat 52") == 2);
    CHECK(run("--csv " + broad + " --out " + kTmp + "x.csv --calibration /nonexistent.yaml") == 2);

    {  // a CSV without the needed columns
        std::ofstream bad(kTmp + "bad.csv");
        bad << "t_s,acc_x,acc_y\n0,1,2\n";
    }
    CHECK(run("--csv " + kTmp + "bad.csv --out " + kTmp + "x.csv") == 2);
    CHECK(lastLog().find("lacks column(s) gyr_x") != std::string::npos);
    {  // a config with an unknown key
        std::ofstream bad(kTmp + "bad.yaml");
        bad << "heading:\n  gate_norm_rell: 0.1\n";
    }
    CHECK(run("--config " + kTmp + "bad.yaml --csv " + broad + " --out " + kTmp + "x.csv") == 2);
    CHECK(lastLog().find("bad.yaml:2: heading.gate_norm_rell: unknown key") != std::string::npos);
}

TEST_CASE("maghead-offline uses the declination: true heading = magnetic + D", "[offline][reference]") {
    const std::string input = broadCsv("05_undisturbed_slow_rotation_with_breaks_B");
    REQUIRE(run("--csv " + input + " --mode free --out " + kTmp + "d0.csv") == 0);
    REQUIRE(run("--csv " + input + " --mode free --declination-deg 10 --out " + kTmp + "d10.csv") == 0);
    const auto a = readColumns(kTmp + "d0.csv", kOutputColumns)["heading_deg"];
    const auto b = readColumns(kTmp + "d10.csv", kOutputColumns)["heading_deg"];
    REQUIRE(a.size() == b.size());
    long compared = 0;
    for (std::size_t i = 0; i < a.size(); i += 97) {
        if (!std::isfinite(a[i])) continue;
        const double difference = std::remainder(b[i] - a[i], 360.0);
        INFO("row " << i << ": " << a[i] << " vs " << b[i]);
        CHECK(std::abs(difference - 10.0) < 1e-3);
        ++compared;
    }
    CHECK(compared > 100);
}

std::string slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
}

TEST_CASE("maghead-offline --timing-runs: each run on a fresh estimator, the rows of one run",
          "[offline][timing]") {
    // An estimator carried from one run into the next would start the next already calibrated
    // (the online hard iron, the gyro bias) and write other rows.
    const std::string input = broadCsv("05_undisturbed_slow_rotation_with_breaks_B");
    REQUIRE(run("--csv " + input + " --mode free --out " + kTmp + "once.csv") == 0);
    REQUIRE(run("--csv " + input + " --mode free --timing-runs 3 --out " + kTmp + "thrice.csv") == 0);
    CHECK(lastLog().find(" ns/sample") != std::string::npos);
    const std::string once = slurp(kTmp + "once.csv");
    CHECK(once.size() > 100000);
    CHECK(slurp(kTmp + "thrice.csv") == once);
    CHECK(run("--csv " + input + " --timing-runs 0 --out " + kTmp + "x.csv") == 2);
    CHECK(lastLog().find("--timing-runs") != std::string::npos);
}

TEST_CASE("maghead-offline takes magheadd's configuration: the same run as the same options",
          "[offline][config]") {
    const std::string input = broadCsv("05_undisturbed_slow_rotation_with_breaks_B");
    REQUIRE(run("--csv " + input + " --mode free --declination-deg 10 --out " + kTmp + "options.csv") == 0);
    std::ofstream(kTmp + "magheadd.yaml") << "estimator:\n  mode: free\n"
                                          << "geomagnetic:\n  source: fixed\n  declination_deg: 10\n";
    REQUIRE(run("--csv " + input + " --config " + kTmp + "magheadd.yaml --out " + kTmp + "config.csv") == 0);
    const std::string by_options = slurp(kTmp + "options.csv");
    CHECK(by_options.size() > 100000);
    CHECK(slurp(kTmp + "config.csv") == by_options);
    // A tuning key changes the run: the file's keys really are applied.
    std::ofstream(kTmp + "tuned.yaml") << "estimator:\n  mode: free\n"
                                       << "geomagnetic:\n  source: fixed\n  declination_deg: 10\n"
                                       << "heading:\n  mag_noise_rel: 0.2\n";
    REQUIRE(run("--csv " + input + " --config " + kTmp + "tuned.yaml --out " + kTmp + "tuned.csv") == 0);
    CHECK(slurp(kTmp + "tuned.csv") != by_options);
    // Its problems are reported as magheadd reports them.
    std::ofstream(kTmp + "wrong.yaml") << "heading:\n  mag_noise_rel: -1\n";
    CHECK(run("--csv " + input + " --config " + kTmp + "wrong.yaml --out " + kTmp + "x.csv") == 2);
    CHECK(lastLog().find("wrong.yaml:2: heading.mag_noise_rel: must be between") != std::string::npos);
}

TEST_CASE("maghead-offline --calibrate on a simulated session and drive, then --calibration",
          "[offline][calibration]") {
    // The simulator's drive with the calibration holds first, written as interchange CSV.
    maghead::sim::SimParams params;
    params.scenario = maghead::sim::Scenario::vehicle;
    params.vehicle.with_calibration = true;
    maghead::sim::Simulator simulator(params);
    const std::string csv = kTmp + "sim_drive.csv";
    // The drive (stops included), not the calibration holds, and not where power lines pass.
    const SimRecording recording =
        writeSimCsv(params, csv, [](const maghead::sim::Simulator& sim, const maghead::sim::Truth& truth) {
            const auto kind = sim.phases()[static_cast<std::size_t>(truth.phase)].kind;
            return (kind == maghead::sim::PhaseKind::drive || kind == maghead::sim::PhaseKind::stop) &&
                   !truth.disturbed;
        });
    const std::vector<double>& truth_heading_deg = recording.heading_deg;
    const std::vector<char>& scored = recording.scored;
    const std::string declination =
        " --declination-deg " + std::to_string(maghead::radToDeg(simulator.earthField_nT().declination_rad));
    const std::string calibration = kTmp + "sim_calibration.yaml";
    REQUIRE(run("--csv " + csv + " --mag-unit au --calibrate --save-calibration " + calibration +
                declination + " --out " + kTmp + "sim_calibrated.csv") == 0);
    INFO(lastLog());
    CHECK(lastLog().find("calibration: done") != std::string::npos);

    auto rmse = [&](const std::string& path) {
        const auto heading = readColumns(path, kOutputColumns)["heading_deg"];
        REQUIRE(heading.size() == truth_heading_deg.size());
        double sum = 0.0;
        long n = 0;
        for (std::size_t i = 0; i < heading.size(); ++i) {
            if (!scored[i] || !std::isfinite(heading[i])) continue;
            const double e = std::remainder(heading[i] - truth_heading_deg[i], 360.0);
            sum += e * e;
            ++n;
        }
        REQUIRE(n > 30000);
        return std::sqrt(sum / static_cast<double>(n));
    };
    const double calibrated = rmse(kTmp + "sim_calibrated.csv");
    INFO("heading RMSE with --calibrate: " << calibrated << " deg");
    CHECK(calibrated <= 0.5);

    // The stored calibration gives the same drive without running the procedure again.
    REQUIRE(run("--csv " + csv + " --mag-unit au --calibration " + calibration + declination + " --out " +
                kTmp + "sim_stored.csv") == 0);
    const double stored = rmse(kTmp + "sim_stored.csv");
    INFO("heading RMSE with --calibration: " << stored << " deg");
    CHECK(stored <= 1.0);

    // The file is magheadd's calibration file: the CSV names no device, so the record is device 0.
    const auto file = maghead::settings::readCalibrationFile(calibration);
    REQUIRE(file.error.empty());
    REQUIRE(file.records.size() == 1);
    REQUIRE(file.records.count(0) == 1);
    // With a second device in the file the choice must be made.
    maghead::settings::CalibrationRecord other = file.records.at(0);
    other.device_id = 0x03801234;
    REQUIRE(maghead::settings::saveCalibration(calibration, other).empty());
    CHECK(run("--csv " + csv + " --mag-unit au --calibration " + calibration + " --out " + kTmp + "x.csv") ==
          2);
    CHECK(lastLog().find("give --device-id") != std::string::npos);
    REQUIRE(run("--csv " + csv + " --mag-unit au --calibration " + calibration + " --device-id 0" +
                declination + " --out " + kTmp + "sim_chosen.csv") == 0);
    CHECK(slurp(kTmp + "sim_chosen.csv") == slurp(kTmp + "sim_stored.csv"));
}

namespace {

struct CarScore {
    double rmse = 0.0, max = 0.0, mag_used = 0.0;
};

CarScore scoreAfterCircles(const std::string& path, const SimRecording& truth) {
    std::ifstream file(path);
    std::string line;
    std::getline(file, line);  // header
    CarScore score;
    double sum = 0.0;
    long n = 0, mag = 0, used = 0;
    for (std::size_t i = 0; std::getline(file, line); ++i) {
        REQUIRE(i < truth.heading_deg.size());
        if (!truth.scored[i]) continue;
        const std::string status = line.substr(line.rfind(',') + 1);
        if (status != "no_sample") {
            ++mag;
            used += status == "used";
        }
        std::vector<std::string> fields;
        std::stringstream split(line);
        for (std::string field; std::getline(split, field, ',');) fields.push_back(field);
        const double h = std::strtod(fields[5].c_str(), nullptr);
        if (!std::isfinite(h)) continue;
        const double e = std::remainder(h - truth.heading_deg[i], 360.0);
        sum += e * e;
        score.max = std::max(score.max, std::abs(e));
        ++n;
    }
    REQUIRE(n > 30000);
    score.rmse = std::sqrt(sum / static_cast<double>(n));
    score.mag_used = static_cast<double>(used) / static_cast<double>(std::max(1L, mag));
    return score;
}

/// Issue 14's goal after the circles.
void checkCarGoal(const char* what, const CarScore& score) {
    INFO(what << ": RMSE " << score.rmse << " max " << score.max << " used " << score.mag_used);
    CHECK(score.rmse <= 1.0);
    CHECK(score.max <= 3.0);
    CHECK(score.mag_used >= 0.9);
}

}  // namespace

TEST_CASE("maghead-offline --calibrate-vehicle on a simulated car-park drive with the car's iron",
          "[offline][vehicle_calibration]") {
    // Parameters were chosen on seeds 1 and 2; this is another car (its iron is drawn from the seed).
    maghead::sim::SimParams bench;
    bench.seed = 3;
    bench.scenario = maghead::sim::Scenario::calibration;  // on the bench: off the car
    writeSimCsv(bench, kTmp + "car_bench.csv", [](const auto&, const auto&) { return false; });
    maghead::sim::SimParams car = bench;
    car.scenario = maghead::sim::Scenario::car_park;
    car.car_iron.enabled = true;
    // Scored: the route after the circles and the stop that follows them, away from power lines.
    const SimRecording truth = writeSimCsv(
        car, kTmp + "car_drive.csv", [](const maghead::sim::Simulator& sim, const maghead::sim::Truth& t) {
            double route_from_s = 0.0;
            for (const auto& phase : sim.phases())
                if (phase.name == "stop after circles") route_from_s = phase.end_s;
            return t.t_s >= route_from_s && !t.disturbed;
        });
    const std::string declination =
        " --mag-unit au --declination-deg " +
        std::to_string(maghead::radToDeg(maghead::sim::Simulator(car).earthField_nT().declination_rad));
    const std::string sensor = kTmp + "car_sensor.yaml", both = kTmp + "car_both.yaml";
    REQUIRE(run("--csv " + kTmp + "car_bench.csv --calibrate --save-calibration " + sensor + declination +
                " --out " + kTmp + "x.csv") == 0);

    // The sensor's calibration alone, nothing learnt from the drive: the car's iron puts the field
    // outside the norm gate.
    {
        std::ofstream config(kTmp + "no_learning.yaml");
        config << "vehicle_learning:\n  enabled: false\n";
    }
    REQUIRE(run("--csv " + kTmp + "car_drive.csv --calibration " + sensor + declination + " --config " +
                kTmp + "no_learning.yaml --out " + kTmp + "car_sensor_only.csv") == 0);
    const CarScore sensor_only = scoreAfterCircles(kTmp + "car_sensor_only.csv", truth);
    INFO("sensor calibration only: RMSE " << sensor_only.rmse << " max " << sensor_only.max << " used "
                                          << sensor_only.mag_used);
    CHECK(sensor_only.mag_used < 0.9);
    CHECK(sensor_only.rmse > 1.0);

    // With the defaults, without a procedure and without GNSS: the drive's circles are fitted as
    // they come (vehicle_learning.calibrate_from_turns), and the fit is in use after them.
    const std::string turns_file = kTmp + "car_turns.yaml";
    std::filesystem::remove(turns_file);
    REQUIRE(run("--csv " + kTmp + "car_drive.csv --calibration " + sensor + declination +
                " --save-calibration " + turns_file + " --out " + kTmp + "car_from_turns.csv") == 0);
    checkCarGoal("calibrated from the drive's turns", scoreAfterCircles(kTmp + "car_from_turns.csv", truth));
    // Kept as a learnt correction, for the next start.
    const auto turns = maghead::settings::readCalibrationFile(turns_file);
    REQUIRE(turns.error.empty());
    REQUIRE(turns.records.count(0) == 1);
    CHECK(turns.records.at(0).vehicle.valid);
    CHECK(turns.records.at(0).vehicle.source == maghead::estimation::VehicleCorrectionSource::kLearnt);

    REQUIRE(run("--csv " + kTmp + "car_drive.csv --calibration " + sensor + " --calibrate-vehicle" +
                declination + " --save-calibration " + both + " --out " + kTmp + "car_vehicle.csv") == 0);
    INFO(lastLog());
    CHECK(lastLog().find("vehicle calibration: done") != std::string::npos);
    const CarScore vehicle = scoreAfterCircles(kTmp + "car_vehicle.csv", truth);
    checkCarGoal("after the vehicle calibration", vehicle);

    // Stored with the sensor's calibration: loading both gives the same run.
    const auto file = maghead::settings::readCalibrationFile(both);
    REQUIRE(file.error.empty());
    REQUIRE(file.records.count(0) == 1);
    CHECK(file.records.at(0).vehicle.valid);
    CHECK(file.records.at(0).sensor_calibrated);
    REQUIRE(run("--csv " + kTmp + "car_drive.csv --calibration " + both + declination + " --out " + kTmp +
                "car_stored.csv") == 0);
    CHECK(slurp(kTmp + "car_stored.csv") == slurp(kTmp + "car_vehicle.csv"));

    // Another mounting (the IMU turned over in the car): the vehicle part no longer applies, says so.
    std::ofstream(kTmp + "turned.yaml")
        << "mounting:\n  rotation_body_from_sensor: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n";
    REQUIRE(run("--csv " + kTmp + "car_drive.csv --config " + kTmp + "turned.yaml --calibration " + both +
                declination + " --out " + kTmp + "x.csv") == 0);
    CHECK(lastLog().find("was made with mounting [1, 0, 0, 0, -1, 0, 0, 0, -1]") != std::string::npos);
    CHECK(lastLog().find("no longer applies") != std::string::npos);
}

TEST_CASE("maghead-offline --save-calibration keeps the vehicle correction learnt on a drive for the next",
          "[offline][vehicle_learning]") {
    // A car drive with GNSS (the interchange CSV's vel_n, vel_e), the car's iron and no calibration:
    // the learning finds the iron; what it kept starts the same car's next drive.
    // mag in uT (mag_scale 1000: in nT).
    auto write = [](std::uint64_t seed, const std::optional<maghead::sim::CarIron>& iron,
                    const std::string& csv, double mag_scale = 1.0) {
        maghead::sim::SimParams params;
        params.seed = seed;
        params.car_iron.enabled = true;
        maghead::sim::Simulator probe(params);
        const double field_units = probe.earthField_nT().intensity / params.mag_unit_nT;
        if (iron) {
            params.car_iron.hard_iron_rel = iron->hard_iron / field_units;
            params.car_iron.soft_iron = iron->soft_iron;
            params.car_iron.drive_field_rel = iron->drive_field / field_units;
        }
        maghead::sim::Simulator simulator(params);
        SimRecording recording;
        std::ofstream out(csv);
        out << maghead::sim::interchangeCsvHeader() << "\n";
        maghead::sim::Frame frame;
        char line[512];
        while (simulator.next(frame)) {
            const std::size_t n = maghead::sim::formatInterchangeCsvRow(
                frame, 0, mag_scale * params.mag_unit_nT, simulator.earthField_nT().declination_rad, line);
            out.write(line, static_cast<std::streamsize>(n)) << "\n";
            recording.heading_deg.push_back(maghead::radToDeg(frame.truth.heading_rad));
            const auto kind = simulator.phases()[static_cast<std::size_t>(frame.truth.phase)].kind;
            recording.scored.push_back(kind == maghead::sim::PhaseKind::drive && !frame.truth.disturbed);
        }
        return std::pair{recording, simulator.carIron()};
    };
    // The first 150 s of driving: where a drive that starts knowing nothing of the car is wrong.
    auto early_rmse = [](const std::string& output, const SimRecording& truth) {
        const auto heading = readColumns(output, kOutputColumns)["heading_deg"];
        REQUIRE(heading.size() == truth.heading_deg.size());
        double sum = 0.0;
        long count = 0;
        for (std::size_t i = 0; i < heading.size() && count < 15000; ++i) {
            if (!truth.scored[i] || !std::isfinite(heading[i])) continue;
            const double e = std::remainder(heading[i] - truth.heading_deg[i], 360.0);
            sum += e * e;
            ++count;
        }
        REQUIRE(count == 15000);
        return std::sqrt(sum / static_cast<double>(count));
    };
    const auto [first_truth, iron] = write(34, std::nullopt, kTmp + "learn_first.csv");
    // The World Magnetic Model's field where the simulator drives, in uT as the recording.
    const auto field = maghead::sim::Simulator(maghead::sim::SimParams{}).earthField_nT();
    const std::string place =
        " --device-id 037003F8 --field-intensity " + std::to_string(field.intensity / 1000.0) +
        " --inclination-deg " + std::to_string(maghead::radToDeg(field.inclination_rad)) +
        " --declination-deg " + std::to_string(maghead::radToDeg(field.declination_rad));
    const std::string kept = kTmp + "learnt.yaml";
    const int learnt = run("--csv " + kTmp + "learn_first.csv" + place + " --save-calibration " + kept +
                           " --out " + kTmp + "learn_first_out.csv");
    INFO(lastLog());
    REQUIRE(learnt == 0);
    CHECK(lastLog().find("the learnt correction (predicted heading std ") != std::string::npos);
    const auto file = maghead::settings::readCalibrationFile(kept);
    REQUIRE(file.error.empty());
    REQUIRE(file.records.count(0x037003F8) == 1);
    const maghead::settings::CalibrationRecord& record = file.records.at(0x037003F8);
    CHECK(record.vehicle.source == maghead::estimation::VehicleCorrectionSource::kLearnt);
    CHECK_FALSE(record.sensor_calibrated);  // no stage 1: the vehicle's offset holds all of it
    CHECK(record.mag_unit == maghead::settings::MagUnit::kMicroTesla);  // the recording's unit
    // The car's iron is larger than 16 uT here: in uT, not the device's a.u., it is plausible.
    CHECK(record.vehicle.offset_b.head<2>().norm() > 16.0);
    // An MTi's daemon does not take it: its magnetometer reads in a.u.
    CHECK_THAT(maghead::settings::findCalibration(kept, 0x037003F8).reason,
               Catch::Contains("is in uT (maghead-offline's, of a recording in that unit)"));

    const auto [next_truth, same_iron] = write(36, iron, kTmp + "learn_next.csv");
    CHECK(same_iron.hard_iron.isApprox(iron.hard_iron));
    REQUIRE(run("--csv " + kTmp + "learn_next.csv" + place + " --out " + kTmp + "learn_scratch.csv") == 0);
    REQUIRE(run("--csv " + kTmp + "learn_next.csv" + place + " --calibration " + kept + " --out " + kTmp +
                "learn_resumed.csv") == 0);
    const double scratch = early_rmse(kTmp + "learn_scratch.csv", next_truth);
    const double resumed = early_rmse(kTmp + "learn_resumed.csv", next_truth);
    INFO("the next drive's first 150 s of driving: RMSE " << scratch << " deg from scratch, " << resumed
                                                          << " deg from the kept correction");
    CHECK(resumed < 1.0);
    CHECK(resumed < 0.5 * scratch);
    // The same file read by a run in nT converts; one in the device's a.u. cannot.
    const std::string in_nt =
        " --device-id 037003F8 --mag-unit nT --field-intensity " + std::to_string(field.intensity) +
        " --inclination-deg " + std::to_string(maghead::radToDeg(field.inclination_rad)) +
        " --declination-deg " + std::to_string(maghead::radToDeg(field.declination_rad));
    write(36, iron, kTmp + "learn_next_nt.csv", 1000.0);
    REQUIRE(run("--csv " + kTmp + "learn_next_nt.csv" + in_nt + " --calibration " + kept + " --out " + kTmp +
                "learn_resumed_nt.csv") == 0);
    CHECK(early_rmse(kTmp + "learn_resumed_nt.csv", next_truth) < 1.0);
    CHECK(run("--csv " + kTmp + "learn_next.csv" + place + " --mag-unit au --calibration " + kept +
              " --out " + kTmp + "x.csv") == 2);
    CHECK(lastLog().find("the calibration of device 037003F8 is in uT, the input in au (--mag-unit)") !=
          std::string::npos);

    // Nothing learnt (learning off, no procedure): nothing saved, and said.
    std::ofstream(kTmp + "no_learning.yaml") << "vehicle_learning:\n  enabled: false\n";
    CHECK(run("--csv " + kTmp + "learn_next.csv" + place + " --config " + kTmp + "no_learning.yaml" +
              " --save-calibration " + kTmp + "nothing.yaml --out " + kTmp + "x.csv") == 1);
    CHECK(lastLog().find("--save-calibration: nothing to save") != std::string::npos);
    CHECK_FALSE(std::ifstream(kTmp + "nothing.yaml").good());
}
