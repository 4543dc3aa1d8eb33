// An unplug in a capture, end to end: the emulated MTi's bytes as a file records them (nothing for
// 5 s, then the device streams again from its power-up: PacketCounter and SampleTimeFine from 0),
// through the framer and SampleStream (no host clock, no UtcTime: the gap's length is unknown) to
// the Estimator, against the simulator's truth. Seeds other than the regression case's (61).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include "common/angles.hpp"
#include "estimation/estimator.hpp"
#include "sim/device.hpp"
#include "sim/simulator.hpp"
#include "xbus/framer.hpp"
#include "xbus/protocol.hpp"
#include "xbus/sample_stream.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

struct UnplugScore {
    std::uint64_t lost = 0, discontinuities = 0, unknown_gaps = 0;
    double max_after_deg = 0.0;   ///< from settle_s after the restart to the end, outside disturbances
    double within_3_sigma = 0.0;  ///< of those samples
    long samples_after = 0;
};

/// The device is unplugged from 1 s before the second turn of the drive for 5 s: the vehicle turns
/// while nothing is recorded, so the attitude from before the gap is wrong after it.
UnplugScore driveWithUnplug(std::uint64_t seed, double settle_s) {
    sim::SimParams params;
    params.scenario = sim::Scenario::vehicle;
    params.seed = seed;
    params.imu[0].hard_iron_nT.setZero();  // the stored (default) calibration is then right
    sim::Simulator simulator(params);
    constexpr double unplug_s = 5.0;
    double unplug_at_s = -1.0;
    int turns = 0;
    for (const auto& phase : simulator.phases())
        if (phase.name.ends_with("turn") && ++turns == 2) unplug_at_s = phase.start_s - 1.0;
    REQUIRE(unplug_at_s > 0.0);
    sim::DeviceParams device_params;
    device_params.power_up_in_measurement = true;  // a capture of a configured device
    sim::EmulatedDevice device(params, device_params);
    EstimatorParams estimator_params;
    estimator_params.reference.declination = simulator.earthField_nT().declination_rad;
    Estimator estimator(estimator_params);
    xbus::Framer framer;
    xbus::SampleStream stream;  // a file: no clock
    UnplugScore score;
    long covered = 0;
    bool unplugged = false, replugged = false;
    sim::Frame frame;
    while (simulator.next(frame)) {
        const double t = frame.truth.t_s;
        if (!unplugged && t >= unplug_at_s) unplugged = true;
        if (unplugged && !replugged && t >= unplug_at_s + unplug_s) {
            replugged = true;
            device.powerUp(t);
        }
        device.onSample(frame);
        if (unplugged && !replugged) {
            device.clearOutput();  // the line is down: the file records nothing
            continue;
        }
        framer.feed(device.output(), [&](const xbus::Frame& f) {
            if (f.mid != xbus::mid::kMtData2) return;
            const xbus::StreamSample* sample = stream.onMtData2(f.payload, std::nullopt);
            if (sample == nullptr) return;
            const EstimatorOutput& out = estimator.update(sample->imu);
            if (!replugged) return;
            if (t < unplug_at_s + unplug_s + settle_s || !out.valid || frame.truth.disturbed) return;
            const double error = std::abs(radToDeg(wrapRadPi(out.heading_true - frame.truth.heading_rad)));
            score.max_after_deg = std::max(score.max_after_deg, error);
            covered += error <= 3.0 * radToDeg(out.heading_std);
            ++score.samples_after;
        });
        device.clearOutput();
    }
    score.lost = stream.counters().lost;
    score.discontinuities = stream.counters().discontinuities;
    score.unknown_gaps = stream.counters().unknown_gaps;
    score.within_3_sigma =
        static_cast<double>(covered) / static_cast<double>(std::max(1L, score.samples_after));
    return score;
}

}  // namespace

TEST_CASE("after an unplug in a capture the attitude starts again and the heading re-converges",
          "[estimation][gap][sim]") {
    for (const std::uint64_t seed : {3u, 62u}) {
        const UnplugScore score = driveWithUnplug(seed, 10.0);
        INFO("seed " << seed << ": lost " << score.lost << ", max error from 10 s after the restart "
                     << score.max_after_deg << " deg over " << score.samples_after << " samples, "
                     << score.within_3_sigma << " within 3 sigma");
        CHECK(score.lost == 0);  // a restarted counter is no loss
        CHECK(score.discontinuities == 1);
        CHECK(score.unknown_gaps == 1);  // nothing in a file says how long
        REQUIRE(score.samples_after > 20000);
        CHECK(score.max_after_deg < 2.0);
        CHECK(score.within_3_sigma >= 0.99);
    }
}
