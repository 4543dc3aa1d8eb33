// maghead-calibrate as a real process against a scripted daemon: the test receives the tool's
// command_t messages and answers with calibration_t states over UDP multicast (inside
// test/netns-run's private namespace), then checks what the tool printed and its exit code.
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <csignal>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "lcm_collector.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/command_t.hpp"

namespace {

using namespace std::chrono_literals;
using maghead::calibration_t;
using maghead::command_t;
using maghead::test::ChildProcess;
using maghead::test::TestDirectory;

constexpr const char* kUrl = maghead::test::kLcmUrl;
const std::string kCalibrate = std::string(MAGHEAD_BIN_DIR) + "/maghead-calibrate";
constexpr std::int64_t kDeviceId = 0x0380ABCD;

/// The daemon's side of the conversation: receives commands, publishes calibration states.
class ScriptedDaemon {
public:
    explicit ScriptedDaemon(std::string prefix) : prefix_(std::move(prefix)) {
        lcm_.subscribe(prefix_ + "COMMAND", &ScriptedDaemon::onCommand, this);
    }
    bool good() { return lcm_.good(); }

    /// Waits (bounded) for a command of this kind; it stays in commands().
    const command_t* waitForCommand(std::int8_t kind, std::chrono::milliseconds timeout) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (true) {
            for (const command_t& c : commands_) {
                if (c.command == kind) return &c;
            }
            if (std::chrono::steady_clock::now() >= deadline) return nullptr;
            lcm_.handleTimeout(10);
        }
    }
    /// Receives for a while (to see that nothing more comes).
    void drain(std::chrono::milliseconds duration) {
        const auto deadline = std::chrono::steady_clock::now() + duration;
        while (std::chrono::steady_clock::now() < deadline) lcm_.handleTimeout(10);
    }
    int count(std::int8_t kind) const {
        int n = 0;
        for (const command_t& c : commands_) n += c.command == kind;
        return n;
    }

    void publish(std::int8_t state, std::int8_t axis, double progress_x, double progress_y, double progress_z,
                 const std::string& message, int poses_done = 0, double hold_elapsed_s = 0.0,
                 int interrupted_holds = 0) {
        calibration_t c{};
        c.poses_done = static_cast<std::int8_t>(poses_done);
        c.poses_required = 3;
        c.hold_elapsed_s = hold_elapsed_s;
        c.hold_required_s = 30.0;
        c.interrupted_holds = interrupted_holds;
        c.utime = 1'765'000'000'000'000;
        c.device_id = kDeviceId;
        c.state = state;
        c.axis_up = axis;
        c.axis_progress[0] = progress_x;
        c.axis_progress[1] = progress_y;
        c.axis_progress[2] = progress_z;
        c.hard_iron[0] = 12.5;
        c.hard_iron[1] = -3.25;
        c.hard_iron[2] = 40.0;
        c.hard_iron_std[0] = 0.1;
        c.hard_iron_std[1] = 0.2;
        c.hard_iron_std[2] = 0.3;
        c.gyro_bias[2] = 0.001;  // rad/s: 0.0573 deg/s
        c.field_norm_before = 1.42;
        c.field_norm_after = 1.01;
        c.field_norm_reference = 1.0;
        c.message = message;
        REQUIRE(lcm_.publish(prefix_ + "CALIBRATION", &c) == 0);
        // A pace a person's procedure never comes near; keeps the order obvious in the output.
        std::this_thread::sleep_for(5ms);
        lcm_.handleTimeout(0);
    }

private:
    void onCommand(const lcm::ReceiveBuffer*, const std::string&, const command_t* command) {
        commands_.push_back(*command);
    }

    std::string prefix_;
    lcm::LCM lcm_{kUrl};
    std::vector<command_t> commands_;
};

bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

}  // namespace

TEST_CASE("calibrate starts the three-axis procedure, follows the poses, exits 0 on DONE and asks to save",
          "[tools][calibrate]") {
    TestDirectory directory("calibrate-done");
    ScriptedDaemon daemon("CAR1_");
    REQUIRE(daemon.good());
    // A relative --save path: the daemon has another working directory, so it must get an absolute one.
    ChildProcess::Options in_directory;
    in_directory.cwd = directory.path;
    ChildProcess tool({kCalibrate, "--lcm-url", kUrl, "--channel-prefix", "CAR1_", "--device-id", "0380abcd",
                       "--save", "calibrations/./imu1.yaml", "--timeout", "30"},
                      in_directory);
    const command_t* start = daemon.waitForCommand(command_t::CMD_START_CALIBRATION, 5s);
    INFO(tool.transcript());
    REQUIRE(start != nullptr);
    CHECK(start->argument == "three-axis");
    CHECK(start->device_id == kDeviceId);
    CHECK(start->utime > 1'600'000'000'000'000);

    using S = calibration_t;
    daemon.publish(S::STATE_WAIT_STATIC, S::AXIS_Z, 0, 0, 0, "hold Z up");
    daemon.publish(S::STATE_HOLDING, S::AXIS_Z, 0, 0, 0.5, "hold Z up");
    daemon.publish(S::STATE_HOLDING, S::AXIS_Z, 0, 0, 1.0, "hold Z up");
    daemon.publish(S::STATE_MOVE, S::AXIS_Y, 0, 0, 1.0, "turn Y up");
    daemon.publish(S::STATE_WAIT_STATIC, S::AXIS_Y, 0, 0, 1.0, "hold Y up");
    daemon.publish(S::STATE_HOLDING, S::AXIS_Y, 0, 0.4, 1.0, "hold Y up");
    daemon.publish(S::STATE_HOLDING, S::AXIS_Y, 0, 1.0, 1.0, "hold Y up");
    daemon.publish(S::STATE_MOVE, S::AXIS_X, 0, 1.0, 1.0, "turn X up");
    daemon.publish(S::STATE_WAIT_STATIC, S::AXIS_X, 0, 1.0, 1.0, "hold X up");
    daemon.publish(S::STATE_HOLDING, S::AXIS_X, 1.0, 1.0, 1.0, "hold X up");
    daemon.publish(S::STATE_DONE, S::AXIS_NONE, 1.0, 1.0, 1.0, "hard iron accepted");

    const command_t* save = daemon.waitForCommand(command_t::CMD_SAVE_CALIBRATION, 5s);
    INFO(tool.transcript());
    REQUIRE(save != nullptr);
    CHECK(save->argument == directory.path + "/calibrations/imu1.yaml");
    CHECK(save->device_id == kDeviceId);
    daemon.publish(S::STATE_DONE, S::AXIS_NONE, 1.0, 1.0, 1.0, "saved to " + save->argument);

    const auto exit_code = tool.waitExit(5s);
    INFO(tool.transcript());
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 0);
    const std::string& out = tool.out();
    // The instructions, in order, in plain words.
    const std::vector<std::string> steps = {
        ">> hold the device with its Z axis pointing up and keep still",
        ">> keep still: measuring with the Z axis pointing up",
        ">> this pose is done: turn the device so that its Y axis points up",
        ">> hold the device with its Y axis pointing up and keep still",
        ">> this pose is done: turn the device so that its X axis points up",
        ">> hold the device with its X axis pointing up and keep still",
        ">> calibration done",
        "result for device 0380ABCD:",
        "asked magheadd to save the calibration to " + directory.path + "/calibrations/imu1.yaml",
    };
    std::size_t position = 0;
    for (const std::string& step : steps) {
        const std::size_t found = out.find(step, position);
        INFO("expected, after offset " << position << ": " << step);
        CHECK(found != std::string::npos);
        if (found != std::string::npos) position = found;
    }
    CHECK(contains(out,
                   "  progress  X [--------------------]   0%  Y [--------------------]   0%  Z "
                   "[##########----------]  50%"));
    CHECK(contains(
        out, "X [####################] 100%  Y [####################] 100%  Z [####################] 100%"));
    CHECK(contains(out, "  hard iron x 12.5000 +- 0.1000   y -3.2500 +- 0.2000   z 40.0000 +- 0.3000 a.u."));
    CHECK(contains(
        out, "  field |m| before 1.4200, after 1.0100, reference 1.0000 a.u. (after/reference 1.0100)"));
    CHECK(contains(out, "  gyro bias   x 0.0000   y 0.0000   z 0.0573 deg/s"));
    CHECK(contains(out, "   magheadd: hard iron accepted"));
    CHECK(daemon.count(command_t::CMD_START_CALIBRATION) == 1);
    CHECK(daemon.count(command_t::CMD_ABORT_CALIBRATION) == 0);
}

TEST_CASE("calibrate exits 1 on FAILED with the daemon's reason and does not ask to save",
          "[tools][calibrate]") {
    TestDirectory directory("calibrate-failed");
    ScriptedDaemon daemon("MAGHEAD_");
    ChildProcess tool({kCalibrate, "--lcm-url", kUrl, "--save", directory.path + "/c.yaml"});
    const command_t* start = daemon.waitForCommand(command_t::CMD_START_CALIBRATION, 5s);
    INFO(tool.transcript());
    REQUIRE(start != nullptr);
    CHECK(start->argument == "three-axis");
    CHECK(start->device_id == 0);
    using S = calibration_t;
    daemon.publish(S::STATE_WAIT_STATIC, S::AXIS_NONE, 0, 0, 0, "pose 1 of 6");
    daemon.publish(S::STATE_FAILED, S::AXIS_NONE, 0.2, 0.1, 0.9,
                   "the X axis was never observed: too few poses");
    const auto exit_code = tool.waitExit(5s);
    INFO(tool.transcript());
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 1);
    CHECK(contains(tool.out(), ">> hold the device still in the next pose"));
    CHECK(contains(tool.out(), "calibration failed: the X axis was never observed: too few poses"));
    // The reason once, not "calibration failed: calibration failed: ..." nor again as magheadd's line.
    CHECK_FALSE(contains(tool.out(), "magheadd: the X axis was never observed"));
    CHECK_FALSE(contains(tool.out(), ">> calibration failed"));
    daemon.drain(200ms);
    CHECK(daemon.count(command_t::CMD_SAVE_CALIBRATION) == 0);
}

TEST_CASE("calibrate exits 3 when the daemon reports ABORTED", "[tools][calibrate]") {
    ScriptedDaemon daemon("MAGHEAD_");
    ChildProcess tool({kCalibrate, "--lcm-url", kUrl});
    REQUIRE(daemon.waitForCommand(command_t::CMD_START_CALIBRATION, 5s) != nullptr);
    daemon.publish(calibration_t::STATE_HOLDING, calibration_t::AXIS_Z, 0, 0, 0.3, "");
    daemon.publish(calibration_t::STATE_ABORTED, calibration_t::AXIS_NONE, 0, 0, 0.3, "aborted by command");
    const auto exit_code = tool.waitExit(5s);
    INFO(tool.transcript());
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 3);
    CHECK(contains(tool.out(), "calibration aborted: aborted by command"));
}

TEST_CASE("calibrate sends ABORT on Ctrl-C and exits 130", "[tools][calibrate]") {
    ScriptedDaemon daemon("MAGHEAD_");
    ChildProcess tool({kCalibrate, "--lcm-url", kUrl, "--device-id", "0x0380ABCD"});
    REQUIRE(daemon.waitForCommand(command_t::CMD_START_CALIBRATION, 5s) != nullptr);
    daemon.publish(calibration_t::STATE_HOLDING, calibration_t::AXIS_Z, 0, 0, 0.3, "");
    INFO(tool.transcript());
    REQUIRE(tool.waitForOutput("keep still: measuring with the Z axis pointing up", 5s));
    tool.sendSignal(SIGINT);
    const command_t* abort = daemon.waitForCommand(command_t::CMD_ABORT_CALIBRATION, 5s);
    REQUIRE(abort != nullptr);
    CHECK(abort->device_id == kDeviceId);
    const auto exit_code = tool.waitExit(5s);
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 130);
    CHECK(contains(tool.out(), "interrupted: sent abort to magheadd"));
}

TEST_CASE("calibrate without an answering daemon resends START, then aborts at the timeout with exit 4",
          "[tools][calibrate]") {
    ScriptedDaemon daemon("MAGHEAD_");
    ChildProcess tool({kCalibrate, "--lcm-url", kUrl, "--timeout", "1.5"});
    const command_t* abort = daemon.waitForCommand(command_t::CMD_ABORT_CALIBRATION, 5s);
    INFO(tool.transcript());
    REQUIRE(abort != nullptr);
    const auto exit_code = tool.waitExit(5s);
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 4);
    CHECK(daemon.count(command_t::CMD_START_CALIBRATION) == 2);  // at 0 s and 1 s
    CHECK(contains(tool.err(), "waiting for magheadd on MAGHEAD_CALIBRATION"));
    CHECK(contains(tool.out(), "no result within 1.5"));
}

TEST_CASE("calibrate refuses a bad command line with exit 2", "[tools][calibrate]") {
    const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
        {{"--procedure", "figure-eight"},
         "--procedure: 'figure-eight': magheadd has 'three-axis' and 'vehicle'"},
        {{"--procedure", "poses"}, "--procedure: 'poses': magheadd has 'three-axis' and 'vehicle'"},
        {{"--device-id", "xyz"}, "--device-id: 'xyz' is not a device id (hex, e.g. 037003F8)"},
        {{"--device-id", "0"}, "--device-id: 0 is not a device id (hex, e.g. 037003F8)"},
        {{"--timeout"}, "--timeout needs a value"},
        {{"--save", "a.yaml", "--save-default"}, "--save and --save-default exclude each other"},
    };
    for (const auto& [args, expected] : cases) {
        std::vector<std::string> argv = {kCalibrate};
        argv.insert(argv.end(), args.begin(), args.end());
        ChildProcess tool(argv);
        const auto exit_code = tool.waitExit(5s);
        INFO("expected: " << expected << "\n" << tool.transcript());
        REQUIRE(exit_code.has_value());
        CHECK(*exit_code == 2);
        CHECK(contains(tool.err(), expected));
    }
}

TEST_CASE("calibrate gives up at once when no magheadd answers, and says what to check",
          "[tools][calibrate]") {
    ScriptedDaemon daemon("MAGHEAD_");  // receives, never answers
    ChildProcess tool({kCalibrate, "--lcm-url", kUrl, "--timeout", "600", "--answer-timeout", "1"});
    const auto exit_code = tool.waitExit(10s);
    INFO(tool.transcript());
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 4);
    CHECK(contains(tool.out(),
                   "no answer from magheadd on MAGHEAD_CALIBRATION within 1 s: is it running, with the "
                   "same --lcm-url and --channel-prefix?"));
}

TEST_CASE("calibrate counts the hold down, names a pose pointing down, and says when a hold started over",
          "[tools][calibrate]") {
    ScriptedDaemon daemon("MAGHEAD_");
    ChildProcess tool({kCalibrate, "--lcm-url", kUrl, "--timeout", "30"});
    REQUIRE(daemon.waitForCommand(command_t::CMD_START_CALIBRATION, 5s) != nullptr);
    using S = calibration_t;
    daemon.publish(S::STATE_HOLDING, S::AXIS_Z, 0, 0, 0, "", 0, 1.2);
    daemon.publish(S::STATE_HOLDING, S::AXIS_Z, 0, 0, 0, "", 0, 12.7);
    daemon.publish(S::STATE_WAIT_STATIC, S::AXIS_Z, 0, 0, 0, "", 0, 0.0, 1);
    daemon.publish(S::STATE_MOVE, S::AXIS_Y_DOWN, 0, 0, 0, "", 3, 0.0, 1);
    daemon.publish(S::STATE_ABORTED, S::AXIS_NONE, 0, 0, 0, "aborted by command", 3);
    const auto exit_code = tool.waitExit(5s);
    INFO(tool.transcript());
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 3);
    CHECK(contains(tool.out(), "  pose 1 of 3: held 1 of 30 s ["));
    CHECK(contains(tool.out(), "  pose 1 of 3: held 12 of 30 s ["));
    CHECK(contains(tool.out(), "(1 hold(s) started over: the device moved)"));
    CHECK(contains(tool.out(), ">> this pose is done: turn the device so that its Y axis points down"));
}
