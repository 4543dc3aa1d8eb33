// A device held by hand for a calibration pose (maghead-sim's tremor: 4-12 Hz sines, 0.05 deg and
// 0.05 mm): the static detector, made for a fixture or a vehicle at rest, never calls it static;
// the hold detector tells it from motion, and the procedure says why no hold starts.
#include <catch2/catch.hpp>

#include <cstdint>
#include <string>

#include "estimation/calibration_procedure.hpp"
#include "estimation/hold_detector.hpp"
#include "estimation/static_detector.hpp"
#include "sim/simulator.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

struct Shares {
    double held_in_holds = 0.0;    ///< of the hold samples 2 s or more into a hold
    double static_in_holds = 0.0;  ///< the static detector's verdict on the same
    double held_in_moves = 0.0;    ///< of the samples in the middle half of a move
    bool procedure_said_trembling = false;
    std::string instruction;  ///< the procedure's last
};

Shares run(std::uint64_t seed, bool tremor) {
    sim::SimParams params;
    params.scenario = sim::Scenario::calibration;
    params.seed = seed;
    params.calibration.hold_s = 20.0;
    if (tremor) params.calibration.withTremor();
    sim::Simulator simulator(params);
    StaticDetector detector;
    HoldDetector hand;
    CalibrationProcedure procedure;
    long holds = 0, held = 0, still = 0, moves = 0, held_moving = 0;
    double last_t = -1.0;
    Shares shares;
    sim::Frame frame;
    while (simulator.next(frame)) {
        const ImuSample& sample = frame.imu[0].sample;
        const double dt = last_t < 0.0 ? 0.01 : frame.truth.t_s - last_t;
        last_t = frame.truth.t_s;
        const bool at_rest = detector.update(sample.acc, sample.gyr, dt);
        const bool holding = hand.update(sample.acc, sample.gyr, dt);
        procedure.update(sample, at_rest);
        shares.procedure_said_trembling = shares.procedure_said_trembling || procedure.trembling();
        const sim::Phase& phase = simulator.phases()[static_cast<std::size_t>(frame.truth.phase)];
        const double into = frame.truth.t_s - phase.start_s, length = phase.end_s - phase.start_s;
        if (phase.kind == sim::PhaseKind::hold && into >= 2.0) {
            ++holds;
            held += holding;
            still += at_rest;
        } else if (phase.kind == sim::PhaseKind::hand_move && into >= 0.25 * length &&
                   into <= 0.75 * length) {
            ++moves;
            held_moving += holding;
        }
    }
    shares.held_in_holds = static_cast<double>(held) / static_cast<double>(holds);
    shares.static_in_holds = static_cast<double>(still) / static_cast<double>(holds);
    shares.held_in_moves = static_cast<double>(held_moving) / static_cast<double>(moves);
    shares.instruction = procedure.instruction();
    return shares;
}

}  // namespace

TEST_CASE("a hand's tremor is still to the hold detector and never static to the static detector",
          "[hold_detector][sim]") {
    for (const std::uint64_t seed : {5u, 7u}) {
        const Shares s = run(seed, true);
        INFO("seed " << seed << ": held " << s.held_in_holds << ", static " << s.static_in_holds
                     << ", held while turning " << s.held_in_moves << "; " << s.instruction);
        CHECK(s.static_in_holds < 0.01);
        CHECK(s.held_in_holds > 0.95);
        CHECK(s.held_in_moves == 0.0);
        // No hold ever starts, and the person is told why.
        CHECK(s.procedure_said_trembling);
        CHECK(s.instruction.find("trembles") != std::string::npos);
    }
}

TEST_CASE("on a still fixture the hold detector holds where the static detector rests, and nothing trembles",
          "[hold_detector][sim]") {
    const Shares s = run(5, false);
    INFO("held " << s.held_in_holds << ", static " << s.static_in_holds << ", held while turning "
                 << s.held_in_moves << "; " << s.instruction);
    CHECK(s.static_in_holds > 0.95);
    CHECK(s.held_in_holds > 0.95);
    CHECK(s.held_in_moves == 0.0);
    CHECK_FALSE(s.procedure_said_trembling);
}

TEST_CASE("the hold detector lets no slow creep by", "[hold_detector]") {
    // Below max_rate on average, but the up direction drifts 0.01 rad/s: no stretch of holding
    // lasts past max_tilt of drift plus the time to qualify.
    HoldDetector hand;
    const double dt = 0.01, rate = 0.01;
    double longest = 0.0, run_s = 0.0;
    for (int i = 0; i < 3000; ++i) {
        const double angle = rate * i * dt;
        const Vec3 acc(9.80665 * std::sin(angle), 0.0, 9.80665 * std::cos(angle));
        run_s = hand.update(acc, Vec3(0.0, rate, 0.0), dt) ? run_s + dt : 0.0;
        longest = std::max(longest, run_s);
    }
    const HoldDetectorParams p;
    CHECK(longest > 0.0);  // the rate alone passes
    CHECK(longest <= p.max_tilt / rate + 0.05);
}
