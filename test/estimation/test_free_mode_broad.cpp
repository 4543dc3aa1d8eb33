// Free mode on BROAD 15 (fast back-and-forth translation: specific force up to 5.5 g, rates up
// to 7.6 rad/s, for 100 s), with the shipped defaults, as `maghead-offline --mode free` runs it.
// The metric is data/README.md's: e = q_est * inverse(q_ref); heading error = its rotation
// about the vertical, over the moving samples with a reference; inclination error = the angle
// between the estimated and the reference vertical (e's swing), here over every sample with a
// reference. Before the fix the tilt followed the motion (inclination error 17 deg, heading RMSE
// 14.5 deg, max 50 deg); VQF 2.1.2 gets 2.26 deg heading RMSE on it.
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "broad_recording.hpp"
#include "estimation/estimator.hpp"
#include "heading_error.hpp"

using namespace maghead;
using namespace maghead::estimation;
using maghead::test::BroadRow;
using maghead::test::readBroad;

namespace {

struct Scores {
    double heading_rmse_deg = 0.0;
    double heading_max_deg = 0.0;
    double inclination_max_deg = 0.0;  // over every sample with a reference
    double inclination_max_t = 0.0;    // s, where it is
    long scored = 0;
};

Scores runFree(const std::vector<BroadRow>& rows) {
    EstimatorParams params;
    params.heading.mode = MotionMode::kFree;
    Estimator estimator(params);
    Mat3 enu_from_ned;
    enu_from_ned << 0, 1, 0, 1, 0, 0, 0, 0, -1;
    const Quat q_enu_ned(enu_from_ned);
    Scores s;
    double sum_sq = 0.0;
    for (const BroadRow& r : rows) {
        const EstimatorOutput& out = estimator.update(r.sample);
        if (!out.valid || !r.ref_valid) continue;
        const Quat e = (q_enu_ned * out.q_ns_true).normalized() * r.q_ref.conjugate();
        const double inclination = 2.0 * std::atan2(std::hypot(e.x(), e.y()), std::hypot(e.w(), e.z()));
        const double inclination_deg = inclination * 180.0 / std::numbers::pi;
        if (inclination_deg > s.inclination_max_deg) {
            s.inclination_max_deg = inclination_deg;
            s.inclination_max_t = r.t;
        }
        if (!r.moving) continue;
        const double heading_deg =
            maghead::test::headingErrorDeg((q_enu_ned * out.q_ns_true).normalized(), r.q_ref);
        sum_sq += heading_deg * heading_deg;
        s.heading_max_deg = std::max(s.heading_max_deg, std::abs(heading_deg));
        ++s.scored;
    }
    s.heading_rmse_deg = s.scored > 0 ? std::sqrt(sum_sq / static_cast<double>(s.scored)) : 0.0;
    return s;
}

}  // namespace

TEST_CASE("free mode on BROAD 15: the tilt stays within 3 deg through 100 s of strong translation",
          "[estimation][stage2][broad]") {
    const std::vector<BroadRow> rows = readBroad("15_undisturbed_fast_translation_A");
    const Scores s = runFree(rows);
    INFO("heading RMSE " << s.heading_rmse_deg << " deg, max " << s.heading_max_deg << " deg over "
                         << s.scored << " samples; inclination max " << s.inclination_max_deg << " deg at "
                         << s.inclination_max_t << " s");
    REQUIRE(s.scored > 10000);
    CHECK(s.inclination_max_deg <= 3.0);
    // 1.5 x VQF's 2.26 deg (make eval), and no excursion a wrong tilt would drive.
    CHECK(s.heading_rmse_deg <= 1.5 * 2.26);
    CHECK(s.heading_max_deg <= 2.0 * 3.79);  // VQF's max on 15: 3.79 deg (make eval)
}
