// The calibration file: keyed by device id, written atomically, broken or foreign files refused.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "calibration_store.hpp"

using namespace maghead::settings;

namespace {
std::filesystem::path freshFolder(const std::string& name) {
    auto folder =
        std::filesystem::temp_directory_path() / ("maghead-test-" + name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(folder);
    std::filesystem::create_directories(folder);
    return folder;
}
CalibrationRecord sampleRecord(std::uint32_t device_id, double offset) {
    CalibrationRecord record;
    record.device_id = device_id;
    record.created_utc = "2026-12-13T14:00:00Z";
    record.hard_iron = {0.1 + offset, -0.2, 0.3};
    record.hard_iron_std = {0.001, 0.002, 0.003};
    record.accel_bias = {0.01, 0.02, -0.03};
    record.gyro_bias = {1e-3, -2e-3, 3e-3};
    record.field_intensity = 1.0123456789012345;
    record.field_inclination_deg = 63.58;
    return record;
}
void writeText(const std::filesystem::path& path, const std::string& text) {
    std::ofstream(path) << text;
}
}  // namespace

TEST_CASE("a saved calibration reads back exactly, per device", "[calibration-store]") {
    const auto folder = freshFolder("roundtrip");
    const std::string path = (folder / "sub" / "calibration.yaml").string();
    REQUIRE(saveCalibration(path, sampleRecord(0x03701234, 0.0)).empty());
    REQUIRE(saveCalibration(path, sampleRecord(0x0370ABCD, 0.5)).empty());
    REQUIRE(saveCalibration(path, sampleRecord(0x03701234, 1.0)).empty());  // replaces the first

    const auto first = findCalibration(path, 0x03701234);
    REQUIRE(first.record);
    CHECK(first.record->hard_iron.x() == 1.1);
    CHECK(first.record->gyro_bias.z() == 3e-3);
    CHECK(first.record->field_intensity == 1.0123456789012345);
    CHECK(first.record->field_inclination_deg == 63.58);
    CHECK(first.record->created_utc == "2026-12-13T14:00:00Z");
    const auto second = findCalibration(path, 0x0370ABCD);
    REQUIRE(second.record);
    CHECK(second.record->hard_iron.x() == 0.6);

    const auto other = findCalibration(path, 0x11111111);
    CHECK_FALSE(other.record);
    CHECK(other.reason == "no calibration for device 11111111 in " + path);
    // No temporary file is left behind.
    std::size_t files = 0;
    for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(folder / "sub")) ++files;
    CHECK(files == 1);
    std::filesystem::remove_all(folder);
}

TEST_CASE("one record as file text reads back to the same numbers (what APPLIED carries)",
          "[calibration-store]") {
    CalibrationRecord record = sampleRecord(0x03701234, 1.0 / 3.0);
    record.vehicle.valid = true;
    record.vehicle.mounting = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    record.vehicle.soft_iron_b << 1.01, 0.02 / 3.0, 0.0, 0.02 / 3.0, 0.97, 0.0, 0.0, 0.0, 1.0;
    record.vehicle.offset_b = {0.1 / 7.0, -0.2, 0.05};
    const CalibrationFile file = parseCalibrationFile(formatCalibrationFile(record), "APPLIED");
    REQUIRE(file.error.empty());
    REQUIRE(file.records.size() == 1);
    const CalibrationRecord& back = file.records.at(0x03701234);
    CHECK(back.hard_iron == record.hard_iron);
    CHECK(back.field_intensity == record.field_intensity);
    CHECK(back.vehicle.valid);
    CHECK(back.vehicle.soft_iron_b == record.vehicle.soft_iron_b);
    CHECK(back.vehicle.offset_b == record.vehicle.offset_b);
    CHECK(back.vehicle.mounting == record.vehicle.mounting);
}

TEST_CASE("a missing file means no calibration yet, not an error", "[calibration-store]") {
    const auto file = readCalibrationFile("/nonexistent/calibration.yaml");
    CHECK(file.error.empty());
    CHECK_FALSE(file.exists);
    CHECK(file.records.empty());
}

TEST_CASE("a foreign or broken file is reported and not used", "[calibration-store]") {
    const auto folder = freshFolder("broken");
    const auto path = folder / "calibration.yaml";

    writeText(path, "hard_iron: [1, 2, 3]\n");
    auto lookup = findCalibration(path.string(), 0x03701234);
    CHECK_FALSE(lookup.record);
    CHECK(lookup.reason.find("not a magheadd calibration file") != std::string::npos);

    writeText(path, "format: magheadd-calibration-1\ndevices:\n  03701234:\n    hard_iron: [1, 2]\n");
    lookup = findCalibration(path.string(), 0x03701234);
    CHECK_FALSE(lookup.record);
    CHECK(lookup.reason.find("device 03701234: hard_iron: expected 3 finite numbers") != std::string::npos);

    writeText(path, "format: magheadd-calibration-1\ndevices: {03701234: [unclosed\n");
    lookup = findCalibration(path.string(), 0x03701234);
    CHECK_FALSE(lookup.record);
    CHECK(lookup.reason.find("not a valid calibration file") != std::string::npos);
    std::filesystem::remove_all(folder);
}

TEST_CASE("saving over a broken file keeps the broken one aside", "[calibration-store]") {
    const auto folder = freshFolder("aside");
    const auto path = folder / "calibration.yaml";
    writeText(path, "garbage: [\n");
    REQUIRE(saveCalibration(path.string(), sampleRecord(0x03701234, 0.0)).empty());
    CHECK(std::filesystem::exists(folder / "calibration.yaml.corrupt"));
    CHECK(findCalibration(path.string(), 0x03701234).record.has_value());
    std::filesystem::remove_all(folder);
}

TEST_CASE("a device id is read back as formatDeviceId writes it, and nothing else is one",
          "[calibration-store]") {
    for (const std::uint64_t id : {0x037003F8ull, 0x1ull, 0x0123456789ABCDEFull, 0xFFFFFFFFFFFFFFFFull})
        CHECK(parseDeviceId(formatDeviceId(id)) == id);
    CHECK(parseDeviceId("0x037003f8") == 0x037003F8ull);
    for (const char* bad : {"", "0x", "-1", "+1", " 12", "12 ", "0x-1", "xyz", "12345678901234567", "1.5"})
        CHECK_FALSE(parseDeviceId(bad).has_value());
}

namespace {
maghead::estimation::VehicleCorrection sampleVehicle() {
    maghead::estimation::VehicleCorrection v;
    v.valid = true;
    v.mounting = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    v.soft_iron_b << 0.93, 0.021, 0.0, 0.021, 0.95, 0.0, 0.008, 0.014, 1.0;
    v.offset_b = {0.0037, 0.0508, 0.0957};
    v.offset_std_b = {4e-4, 3.9e-4, 1.4e-4};
    v.soft_iron_std = {8.6e-4, 7.1e-4, 8.7e-4};
    v.residual_rel = 0.0063;
    v.predicted_heading_std = 0.0143;
    v.vertical_from_reference = true;
    return v;
}
std::string vehicleFile(const std::string& vehicle_lines) {
    return "format: magheadd-calibration-1\ndevices:\n  03701234:\n    hard_iron: [0, 0, 0]\n"
           "    hard_iron_std: [0, 0, 0]\n    accel_bias: [0, 0, 0]\n    gyro_bias: [0, 0, 0]\n"
           "    vehicle:\n" +
           vehicle_lines;
}
}  // namespace

TEST_CASE("a vehicle calibration reads back exactly with its mounting", "[calibration-store]") {
    const auto folder = freshFolder("vehicle");
    const std::string path = (folder / "calibration.yaml").string();
    CalibrationRecord record = sampleRecord(0x03701234, 0.0);
    record.vehicle = sampleVehicle();
    CalibrationRecord vehicle_only = sampleRecord(0x0370ABCD, 0.0);
    vehicle_only.sensor_calibrated = false;
    vehicle_only.vehicle = sampleVehicle();
    REQUIRE(saveCalibration(path, record).empty());
    REQUIRE(saveCalibration(path, vehicle_only).empty());
    const auto back = findCalibration(path, 0x03701234);
    REQUIRE(back.record);
    REQUIRE(back.record->vehicle.valid);
    CHECK(back.record->sensor_calibrated);
    CHECK(back.record->vehicle.soft_iron_b == record.vehicle.soft_iron_b);
    CHECK(back.record->vehicle.offset_b == record.vehicle.offset_b);
    CHECK(back.record->vehicle.mounting == record.vehicle.mounting);
    CHECK(back.record->vehicle.predicted_heading_std == Approx(0.0143).epsilon(1e-12));
    CHECK(back.record->vehicle.vertical_from_reference);
    // Without a sensor calibration the estimator is given the vehicle's alone.
    const auto only = findCalibration(path, 0x0370ABCD);
    REQUIRE(only.record);
    CHECK_FALSE(only.record->sensor_calibrated);
    const auto calibration = toEstimatorCalibration(*only.record);
    CHECK_FALSE(calibration.valid);
    CHECK(calibration.vehicle.valid);
    // The mounting it was made with, and another one.
    CHECK(checkVehicleMounting(*back.record, record.vehicle.mounting).empty());
    const std::string changed = checkVehicleMounting(*back.record, Eigen::Matrix3d::Identity());
    CHECK(changed.find("device 03701234") != std::string::npos);
    CHECK(changed.find("the configuration's is [1, 0, 0, 0, 1, 0, 0, 0, 1]") != std::string::npos);
    std::filesystem::remove_all(folder);
}

TEST_CASE("a learnt vehicle correction reads back as learnt with its misalignment", "[calibration-store]") {
    const auto folder = freshFolder("vehicle-learnt");
    const std::string path = (folder / "calibration.yaml").string();
    CalibrationRecord record = sampleRecord(0x03701234, 0.0);
    record.vehicle = sampleVehicle();
    record.vehicle.source = maghead::estimation::VehicleCorrectionSource::kLearnt;
    record.vehicle.misalignment = -0.0612;
    record.vehicle.misalignment_std = 0.0031;
    CalibrationRecord fitted = sampleRecord(0x0370ABCD, 0.0);
    fitted.vehicle = sampleVehicle();
    REQUIRE(saveCalibration(path, record).empty());
    REQUIRE(saveCalibration(path, fitted).empty());
    const auto back = findCalibration(path, 0x03701234);
    REQUIRE(back.record);
    CHECK(back.record->vehicle.source == maghead::estimation::VehicleCorrectionSource::kLearnt);
    CHECK(back.record->vehicle.misalignment == Approx(-0.0612).epsilon(1e-12));
    CHECK(back.record->vehicle.misalignment_std == Approx(0.0031).epsilon(1e-12));
    // A fit of circles has no misalignment, and says where it came from.
    const auto other = findCalibration(path, 0x0370ABCD);
    REQUIRE(other.record);
    CHECK(other.record->vehicle.source == maghead::estimation::VehicleCorrectionSource::kCalibration);
    CHECK(other.record->vehicle.misalignment_std == 0.0);
    const std::string text = formatCalibrationFile(*other.record);
    CHECK(text.find("source: calibration") != std::string::npos);
    CHECK(text.find("misalignment") == std::string::npos);
    std::filesystem::remove_all(folder);
}

TEST_CASE("an implausible vehicle calibration is named and not used", "[calibration-store]") {
    const auto folder = freshFolder("vehicle-bad");
    const auto path = folder / "calibration.yaml";
    const std::string good_rest =
        "      offset: [0, 0, 0]\n      offset_std: [0, 0, 0]\n      soft_iron_std: [0, 0, 0]\n"
        "      residual_rel: 0.01\n      predicted_heading_std_deg: 0.5\n";
    struct Case {
        std::string lines, problem;
    };
    for (const Case& c : {
             Case{"      mounting: [1, 0, 0, 0, 1, 0, 0, 0, 2]\n      soft_iron: [1, 0, 0, 0, 1, 0, 0, 0, "
                  "1]\n" +
                      good_rest,
                  "vehicle.mounting: not a rotation"},
             Case{"      mounting: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n      soft_iron: [9, 0, 0, 0, 1, 0, 0, 0, "
                  "1]\n" +
                      good_rest,
                  "vehicle.soft_iron: not plausible"},
             Case{"      mounting: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n      soft_iron: [1, 0, 0]\n" + good_rest,
                  "vehicle.soft_iron: expected 9 finite numbers"},
             Case{
                 "      mounting: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n      soft_iron: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
                 "      offset: [0, 40, 0]\n      offset_std: [0, 0, 0]\n      soft_iron_std: [0, 0, 0]\n"
                 "      residual_rel: 0.01\n      predicted_heading_std_deg: 0.5\n",
                 "vehicle.offset: not plausible"},
             Case{"      mounting: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n      soft_iron: [1, 0, 0, 0, 1, 0, 0, 0, "
                  "1]\n" +
                      good_rest + "      source: guessed\n",
                  "vehicle.source: expected calibration or learnt"},
             Case{"      mounting: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n      soft_iron: [1, 0, 0, 0, 1, 0, 0, 0, "
                  "1]\n" +
                      good_rest + "      source: learnt\n      misalignment_deg: 400\n",
                  "vehicle.misalignment_deg: expected a number within -180 to 180"},
             Case{"      mounting: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n      soft_iron: [1, 0, 0, 0, 1, 0, 0, 0, "
                  "1]\n" +
                      good_rest + "      source: learnt\n      misalignment_std_deg: -1\n",
                  "vehicle.misalignment_std_deg: a standard deviation is not negative"},
         }) {
        writeText(path, vehicleFile(c.lines));
        const auto lookup = findCalibration(path.string(), 0x03701234);
        CHECK_FALSE(lookup.record);
        CHECK(lookup.reason.find("device 03701234: " + c.problem) != std::string::npos);
    }
    writeText(path,
              "format: magheadd-calibration-1\ndevices:\n  03701234:\n    hard_iron: [0, 0, 0]\n"
              "    hard_iron_std: [0, 0, 0]\n    accel_bias: [0, 0, 0]\n    gyro_bias: [0, 0, 0]\n"
              "    sensor_calibrated: false\n");
    const auto empty = findCalibration(path.string(), 0x03701234);
    CHECK_FALSE(empty.record);
    CHECK(empty.reason.find("no vehicle calibration either") != std::string::npos);
    std::filesystem::remove_all(folder);
}

TEST_CASE("a record that could not be read back is not saved", "[calibration-store]") {
    const auto folder = freshFolder("unreadable");
    const std::string path = (folder / "calibration.yaml").string();
    CalibrationRecord record = sampleRecord(0x03701234, 0.0);
    record.field_intensity = 55.6;  // uT, where the file holds a.u.
    const std::string error = saveCalibration(path, record);
    CHECK(error.find("not saved: " + path + ": device 03701234: field_intensity: not plausible") == 0);
    CHECK_FALSE(std::filesystem::exists(path));
    std::filesystem::remove_all(folder);
}

TEST_CASE("a record keeps its magnetometer's unit: bounds in that unit, uT and nT convert, au do not",
          "[calibration-store]") {
    const auto folder = freshFolder("units");
    const std::string path = (folder / "calibration.yaml").string();
    // Another IMU's recording in uT: a hard iron of 40 uT is plausible there, 40 a.u. (2000 uT) not.
    CalibrationRecord record = sampleRecord(0x03701234, 0.0);
    record.mag_unit = MagUnit::kMicroTesla;
    record.hard_iron = {40.0, -12.0, 3.0};
    record.hard_iron_std = {0.2, 0.2, 0.3};
    record.field_intensity = 51.3;
    record.vehicle = sampleVehicle();
    record.vehicle.offset_b = {20.0, -5.0, 0.0};
    REQUIRE(saveCalibration(path, record).empty());
    const auto file = readCalibrationFile(path);
    REQUIRE(file.error.empty());
    const CalibrationRecord& back = file.records.at(0x03701234);
    CHECK(back.mag_unit == MagUnit::kMicroTesla);
    CHECK(back.hard_iron == record.hard_iron);
    CHECK(formatCalibrationFile(back).find("mag_unit: uT") != std::string::npos);

    const auto in_nt = inUnit(back, MagUnit::kNanoTesla);
    REQUIRE(in_nt);
    CHECK(in_nt->mag_unit == MagUnit::kNanoTesla);
    CHECK(in_nt->hard_iron.isApprox(1000.0 * record.hard_iron));
    CHECK(in_nt->hard_iron_std.isApprox(1000.0 * record.hard_iron_std));
    CHECK(in_nt->field_intensity == Approx(51300.0));
    CHECK(in_nt->vehicle.offset_b.isApprox(1000.0 * record.vehicle.offset_b));
    CHECK(in_nt->vehicle.soft_iron_b == record.vehicle.soft_iron_b);  // dimensionless
    CHECK(in_nt->gyro_bias == record.gyro_bias);
    CHECK_FALSE(inUnit(back, MagUnit::kDevice));
    CHECK_FALSE(inUnit(sampleRecord(1, 0.0), MagUnit::kMicroTesla));
    // An MTi reads in a.u.: magheadd's lookup names the unit instead of applying it.
    const auto lookup = findCalibration(path, 0x03701234);
    CHECK_FALSE(lookup.record);
    CHECK(lookup.reason.find("is in uT") != std::string::npos);

    // The bounds follow the unit; an unknown unit is named.
    CalibrationRecord in_au = record;
    in_au.mag_unit = MagUnit::kDevice;
    CHECK(saveCalibration(path, in_au).find("hard_iron: 40 is not plausible (at most 16 au)") !=
          std::string::npos);
    writeText(folder / "bad.yaml",
              "format: magheadd-calibration-1\ndevices:\n  03701234:\n    mag_unit: gauss\n"
              "    hard_iron: [0, 0, 0]\n    hard_iron_std: [0, 0, 0]\n"
              "    accel_bias: [0, 0, 0]\n    gyro_bias: [0, 0, 0]\n");
    const auto bad = findCalibration((folder / "bad.yaml").string(), 0x03701234);
    CHECK(bad.reason.find("mag_unit: expected au, uT or nT") != std::string::npos);
    std::filesystem::remove_all(folder);
}
