// Files a user names are read only when they are regular files within a size limit: a directory,
// a FIFO or a device gives an error that says what it is (a FIFO never blocks the reader), and so
// does a calibration file that is too large or holds values no sensor has.
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "calibration_store.hpp"
#include "command_key.hpp"
#include "config.hpp"
#include "user_file.hpp"

using namespace maghead::settings;

namespace {
std::filesystem::path freshFolder(const std::string& name) {
    auto folder = std::filesystem::temp_directory_path() /
                  ("maghead-userfile-" + name + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(folder);
    std::filesystem::create_directories(folder);
    return folder;
}
bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

std::string recordWithHardIronX(const std::string& x) {
    return "format: magheadd-calibration-1\n"
           "devices:\n"
           "  03701234:\n"
           "    hard_iron: [" +
           x +
           ", -0.2, 0.3]\n"
           "    hard_iron_std: [0.001, 0.001, 0.001]\n"
           "    accel_bias: [0, 0, 0]\n"
           "    gyro_bias: [0, 0, 0]\n"
           "    field_intensity: 1.0\n"
           "    field_inclination_deg: 63.5\n";
}
}  // namespace

TEST_CASE("readUserFile reads a regular file and names what else is at the path", "[user-file]") {
    const auto folder = freshFolder("kinds");
    const std::string regular = (folder / "regular.txt").string();
    std::ofstream(regular) << "hello\n";
    UserFile read = readUserFile(regular, 100);
    CHECK(read.error.empty());
    CHECK(read.text == "hello\n");

    read = readUserFile(folder.string(), 100);
    CHECK(read.error == folder.string() + ": a directory, not a file");
    CHECK(read.text.empty());

    const std::string fifo = (folder / "fifo").string();
    REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
    read = readUserFile(fifo, 100);  // returns at once: nobody writes to it
    CHECK(read.problem == "a FIFO, not a file");

    CHECK(readUserFile("/dev/null", 100).problem == "a device, not a file");

    read = readUserFile((folder / "missing").string(), 100);
    CHECK(read.missing);
    CHECK(read.problem == "no such file");

    read = readUserFile(regular, 5);
    CHECK(contains(read.problem, "more than the"));
    CHECK(read.text.empty());
    CHECK(checkUserFile(regular).empty());
    CHECK(checkUserFile(folder.string()) == folder.string() + ": a directory, not a file");
}

TEST_CASE("a calibration path that is a directory, a FIFO or too large is an error, never a crash",
          "[user-file][calibration-store]") {
    const auto folder = freshFolder("calibration");
    const std::string directory = (folder / "calibration.yaml").string();
    std::filesystem::create_directories(directory);
    CalibrationFile file = readCalibrationFile(directory);
    CHECK(file.exists);
    CHECK(contains(file.error, "a directory, not a file"));
    CHECK(file.records.empty());
    // Saving there is refused, and the directory is neither moved nor replaced.
    CalibrationRecord record;
    record.device_id = 0x03701234;
    CHECK(contains(saveCalibration(directory, record), "a directory, not a file"));
    CHECK(std::filesystem::is_directory(directory));
    CHECK_FALSE(std::filesystem::exists(directory + ".corrupt"));

    const std::string fifo = (folder / "fifo.yaml").string();
    REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
    CHECK(contains(readCalibrationFile(fifo).error, "a FIFO, not a file"));
    CHECK(contains(saveCalibration(fifo, record), "a FIFO, not a file"));

    // 46 MB stopped the heading for 15 s before: now refused from its size alone.
    const std::string large = (folder / "large.yaml").string();
    {
        std::ofstream out(large);
        out << recordWithHardIronX("0.1");
        out << std::string(kMaxCalibrationFileBytes, '#');
    }
    CHECK(contains(readCalibrationFile(large).error, "more than the 1.0 MB"));
}

TEST_CASE("a calibration record with values no sensor has is refused on load",
          "[user-file][calibration-store]") {
    const auto folder = freshFolder("implausible");
    const std::string path = (folder / "calibration.yaml").string();
    std::ofstream(path) << recordWithHardIronX("0.1");
    CalibrationFile file = readCalibrationFile(path);
    REQUIRE(file.error.empty());
    CHECK(file.records.size() == 1);

    for (const char* forged : {"1e300", "-17", "16.5"}) {
        INFO(forged);
        std::ofstream(path) << recordWithHardIronX(forged);
        file = readCalibrationFile(path);
        CHECK(contains(file.error, "hard_iron"));
        CHECK(contains(file.error, "not plausible"));
        CHECK(file.records.empty());
    }
    std::ofstream(path) << recordWithHardIronX("0.1") << "    extra_nesting: " << std::string(5000, '[')
                        << "\n";
    CHECK_FALSE(readCalibrationFile(path).error.empty());  // yaml-cpp's depth limit, not a stack overflow
}

TEST_CASE("a save removes the temporaries that killed saves left behind, and only those",
          "[user-file][calibration-store]") {
    const auto folder = freshFolder("stale");
    const std::string path = (folder / "calibration.yaml").string();
    // A pid that existed and is gone: a child that has exited and been reaped.
    const pid_t child = ::fork();
    if (child == 0) ::_exit(0);
    REQUIRE(child > 0);
    int status = 0;
    REQUIRE(::waitpid(child, &status, 0) == child);
    const std::string stale = path + ".tmp." + std::to_string(child);
    const std::string live = path + ".tmp." + std::to_string(::getppid());  // our parent is alive
    std::ofstream(stale) << "half a file";
    std::ofstream(live) << "another saver at work";
    CalibrationRecord record;
    record.device_id = 0x03701234;
    REQUIRE(saveCalibration(path, record).empty());
    CHECK_FALSE(std::filesystem::exists(stale));
    CHECK(std::filesystem::exists(live));
    CHECK(readCalibrationFile(path).records.count(0x03701234) == 1);
}

TEST_CASE("a configuration path that is a directory is an error, not the defaults", "[user-file][config]") {
    const auto folder = freshFolder("config");
    const ConfigResult result = loadConfig(folder.string());
    REQUIRE(result.problems.size() == 1);
    CHECK(result.problems[0].toString() == folder.string() + ": a directory, not a file");
    CHECK(loadConfig((folder / "missing.yaml").string()).problems.at(0).toString() ==
          (folder / "missing.yaml").string() + ": no such file");
}

TEST_CASE("a record without a vector it needs is a problem, not an exception (found by fuzz_settings)",
          "[user-file][calibration-store]") {
    const CalibrationFile file = parseCalibrationFile(
        "format: magheadd-calibration-1\ndevices:\n  037003F8:\n    created_utc: x\n    accel_bias: [0, 0, "
        "0]\n",
        "fuzzed.yaml");
    CHECK(file.error == "fuzzed.yaml: device 037003F8: hard_iron: expected 3 finite numbers");
    CHECK(file.records.empty());
}

TEST_CASE("a command key file is a private file of at least 16 bytes in hex", "[user-file][command-key]") {
    const std::filesystem::path folder = std::filesystem::temp_directory_path() / "maghead-command-key";
    std::filesystem::remove_all(folder);
    std::filesystem::create_directories(folder);
    const std::string path = (folder / "command.key").string();
    std::ofstream(path) << "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff\n";
    namespace fs = std::filesystem;
    fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
    const maghead::settings::CommandKeyFile good = maghead::settings::loadCommandKey(path);
    CHECK(good.error.empty());
    CHECK(good.key.size() == 32);
    fs::permissions(path, fs::perms::others_read, fs::perm_options::add);
    CHECK_THAT(maghead::settings::loadCommandKey(path).error, Catch::Contains("readable by every user"));
    fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write);
    std::ofstream(path) << "secret\n";
    CHECK_THAT(maghead::settings::loadCommandKey(path).error, Catch::Contains("not a key"));
    CHECK_THAT(maghead::settings::loadCommandKey(folder.string()).error,
               Catch::Contains("a directory, not a file"));
    std::filesystem::remove_all(folder);
}
