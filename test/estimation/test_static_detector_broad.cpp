// The static detector on the BROAD recordings: a real IMU (myon aktos-t, 286 Hz) whose
// accelerometer noise, 0.05 m/s^2 per axis and sample, is what the defaults' s_a assumes for noise
// plus vibration; all five recordings start with more than 20 s at rest.
#include <catch2/catch.hpp>
#include <cmath>
#include <string>
#include <vector>

#include "broad_recording.hpp"
#include "estimation/static_detector.hpp"

using namespace maghead;
using namespace maghead::estimation;
using maghead::test::BroadRow;
using maghead::test::readBroad;

namespace {

const std::vector<std::string> kRecordings = {
    "05_undisturbed_slow_rotation_with_breaks_B", "07_undisturbed_fast_rotation_B",
    "14_undisturbed_slow_translation_with_breaks_B", "30_disturbed_stationary_magnet_C",
    "32_disturbed_attached_magnet_1cm"};

constexpr double kRestFrom = 12.0, kRestTo = 20.0;  // s, inside the first rest

struct Verdicts {
    double rest_static = 0.0;    // fraction called static in [kRestFrom, kRestTo)
    double moving_static = 0.0;  // fraction called static where |w| > 0.5 rad/s
    double floor = 0.0;          // the learnt noise at kRestTo
};

Verdicts run(const std::vector<BroadRow>& rows, const StaticDetectorParams& params) {
    StaticDetector detector(params);
    long rest = 0, rest_static = 0, moving = 0, moving_static = 0;
    Verdicts v;
    double last_t = rows.front().t;
    for (const BroadRow& r : rows) {
        if (!r.sample.acc.allFinite() || !r.sample.gyr.allFinite()) continue;
        const bool is_static = detector.update(r.sample.acc, r.sample.gyr, r.t - last_t);
        last_t = r.t;
        if (r.t >= kRestFrom && r.t < kRestTo) {
            ++rest;
            rest_static += is_static;
            v.floor = detector.accNoiseFloor();
        }
        if (r.sample.gyr.norm() > 0.5) {
            ++moving;
            moving_static += is_static;
        }
    }
    v.rest_static = static_cast<double>(rest_static) / static_cast<double>(rest);
    v.moving_static = static_cast<double>(moving_static) / static_cast<double>(moving);
    return v;
}

/// The accelerometer's noise per axis and sample over the rest span, about its mean.
double restNoise(const std::vector<BroadRow>& rows) {
    Vec3 sum = Vec3::Zero(), sq = Vec3::Zero();
    long n = 0;
    for (const BroadRow& r : rows) {
        if (r.t < kRestFrom || r.t >= kRestTo || !r.sample.acc.allFinite()) continue;
        sum += r.sample.acc;
        sq += r.sample.acc.cwiseProduct(r.sample.acc);
        ++n;
    }
    const Vec3 mean = sum / static_cast<double>(n);
    return std::sqrt((sq / static_cast<double>(n) - mean.cwiseProduct(mean)).sum() / 3.0);
}

}  // namespace

TEST_CASE("detector: with noise_adapt_max it finds BROAD's rests, and calls no rotation static",
          "[estimation][detector][broad]") {
    for (const std::string& name : kRecordings) {
        const auto rows = readBroad(name);
        StaticDetectorParams adaptive;
        adaptive.noise_adapt_max = 3.0;
        const Verdicts fixed = run(rows, StaticDetectorParams{});
        const Verdicts learnt = run(rows, adaptive);
        const double noise = restNoise(rows);
        INFO(name << ": at rest " << 100.0 * learnt.rest_static << " % static (fixed s_a: "
                  << 100.0 * fixed.rest_static << " %), rotating " << 100.0 * learnt.moving_static
                  << " % static; noise floor " << learnt.floor << " m/s^2, measured " << noise);
        CHECK(fixed.rest_static < 0.1);  // the defaults' s_a is this IMU's noise: never quiet
        CHECK(learnt.rest_static > 0.9);
        CHECK(learnt.moving_static == 0.0);
        CHECK(learnt.floor > 0.6 * noise);
        CHECK(learnt.floor < 1.1 * noise);
    }
}
