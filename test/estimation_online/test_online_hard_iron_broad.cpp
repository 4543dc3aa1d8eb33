// The online hard-iron filter on real BROAD recordings (data/broad, mag in uT):
// 32 has a magnet fixed 1 cm from the IMU from about 37 s to about 94 s (a real hard iron that
// comes and goes), 30 a magnet fixed in the room, 05/07/14 nothing. The truth for 32 comes from
// the optical reference: a least-squares fit of m = R^T m_n + b over the magnet's span.
#include <Eigen/Dense>
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "broad_recording.hpp"
#include "estimation/estimator.hpp"
#include "estimation/online_hard_iron.hpp"
#include "estimation/static_detector.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

using Row = maghead::test::BroadRow;
using maghead::test::readBroad;

struct Trace {
    std::vector<Vec3> hard_iron;
    std::vector<bool> converged;
    int reacquisitions = 0;
    long updates = 0;  // samples on which a magnetometer update ran
};

Trace runFilter(const std::vector<Row>& rows, const OnlineHardIronParams& params = {}) {
    OnlineHardIron filter(params);
    StaticDetector detector;
    Trace trace;
    double last_t = rows.front().t;
    for (const Row& r : rows) {
        const bool rest = detector.update(r.sample.acc, r.sample.gyr, r.t - last_t);
        last_t = r.t;
        filter.update(r.sample, rest);
        trace.hard_iron.push_back(filter.hardIron());
        trace.converged.push_back(filter.converged());
        if (filter.updated()) ++trace.updates;
    }
    trace.reacquisitions = filter.reacquisitions();
    return trace;
}

// Least squares m_k = R_k^T m_n + b over [t0, t1) with the optical attitude: returns b.
Vec3 referenceHardIron(const std::vector<Row>& rows, double t0, double t1) {
    Eigen::Matrix<double, 6, 6> AtA = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> Atb = Eigen::Matrix<double, 6, 1>::Zero();
    for (const Row& r : rows) {
        if (r.t < t0 || r.t >= t1 || !r.ref_valid) continue;
        Eigen::Matrix<double, 3, 6> A;
        A.leftCols<3>() = r.q_ref.toRotationMatrix().transpose();
        A.rightCols<3>().setIdentity();
        AtA += A.transpose() * A;
        Atb += A.transpose() * r.sample.mag;
    }
    return AtA.ldlt().solve(Atb).tail<3>();
}

// The largest |b| over the samples where the filter says it has converged, and their count.
std::pair<double, long> largestWhileConverged(const Trace& trace) {
    double largest = 0.0;
    long converged = 0;
    for (std::size_t i = 0; i < trace.hard_iron.size(); ++i) {
        if (!trace.converged[i]) continue;
        largest = std::max(largest, trace.hard_iron[i].norm());
        ++converged;
    }
    return {largest, converged};
}

double stdOfNorm(const std::vector<Row>& rows, const std::vector<Vec3>& offsets, double t0, double t1) {
    double sum = 0.0, sum_sq = 0.0;
    long n = 0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
        if (rows[i].t < t0 || rows[i].t >= t1) continue;
        const double norm = (rows[i].sample.mag - offsets[i]).norm();
        sum += norm;
        sum_sq += norm * norm;
        ++n;
    }
    const double mean = sum / static_cast<double>(n);
    return std::sqrt(std::max(0.0, sum_sq / static_cast<double>(n) - mean * mean));
}

std::size_t indexAt(const std::vector<Row>& rows, double t) {
    std::size_t i = 0;
    while (i + 1 < rows.size() && rows[i].t < t) ++i;
    return i;
}

constexpr double kField = 44.0;  // uT, |m| at rest in these recordings (data README: 43.8)

}  // namespace

TEST_CASE("BROAD 32: the attached magnet is estimated online and |m - b| becomes near-constant",
          "[online_hard_iron][broad]") {
    const auto rows = readBroad("32_disturbed_attached_magnet_1cm");
    const Trace trace = runFilter(rows);
    const Vec3 magnet = referenceHardIron(rows, 42.0, 93.0);
    const Vec3 without = referenceHardIron(rows, 96.0, 124.0);

    // With the magnet: converged within 7 s of the first rotation (motion from about 41 s).
    // (5 s when every sample updated; paced at update_interval_s = 0.02 s the estimate is within
    // 0.03 F from 48 s, measured: 1.40 uT off at 46 s, 1.36 at 47 s.)
    const std::size_t i_with = indexAt(rows, 48.0), i_end_with = indexAt(rows, 93.0);
    for (std::size_t i = i_with; i < i_end_with; i += 285) {
        INFO("t " << rows[i].t << " s: expected (optical fit) " << magnet.transpose() << " uT, got "
                  << trace.hard_iron[i].transpose());
        REQUIRE(trace.converged[i]);
        REQUIRE((trace.hard_iron[i] - magnet).norm() < 0.03 * kField);
    }
    // After the magnet is taken off (about 94 s): back near zero within 6 s.
    const std::size_t i_without = indexAt(rows, 100.0);
    for (std::size_t i = i_without; i < rows.size(); i += 285) {
        INFO("t " << rows[i].t << " s: expected (optical fit) " << without.transpose() << " uT, got "
                  << trace.hard_iron[i].transpose());
        REQUIRE(trace.converged[i]);
        REQUIRE((trace.hard_iron[i] - without).norm() < 0.05 * kField);
    }

    // |m - b| over the magnet's span: raw (b = 0) against the online estimate of that moment.
    const std::vector<Vec3> zero(rows.size(), Vec3::Zero());
    const double before = stdOfNorm(rows, zero, 46.0, 93.0);
    const double after = stdOfNorm(rows, trace.hard_iron, 46.0, 93.0);
    INFO("std of |m - b| over 46-93 s: " << before << " uT with b = 0, " << after << " uT online");
    CHECK(before > 10.0);
    CHECK(after < 1.5);
    CHECK(trace.reacquisitions >= 2);  // the magnet came and went
}

TEST_CASE("BROAD 32: updates at most every update_interval_s estimate what updates on every sample do",
          "[online_hard_iron][broad]") {
    const auto rows = readBroad("32_disturbed_attached_magnet_1cm");
    OnlineHardIronParams every_sample;
    every_sample.update_interval_s = 0.0;
    const Trace full = runFilter(rows, every_sample);
    const Trace paced = runFilter(rows);  // the default interval
    const double interval = OnlineHardIronParams{}.update_interval_s;
    REQUIRE(interval > 0.0);
    const double duration = rows.back().t - rows.front().t;
    INFO("updates: " << full.updates << " every sample, " << paced.updates << " paced over " << duration
                     << " s (" << rows.size() << " samples)");
    CHECK(full.updates > static_cast<long>(rows.size()) * 9 / 10);
    CHECK(paced.updates < static_cast<long>(duration / interval) + 2);
    CHECK(paced.updates > static_cast<long>(duration / (1.5 * interval)));

    // Over the magnet's span (from 7 s after the first rotation) the paced estimate is near the
    // optical fit, and not farther from it than the every-sample one by more than 0.01 F.
    const Vec3 magnet = referenceHardIron(rows, 42.0, 93.0);
    const std::size_t i_with = indexAt(rows, 48.0), i_end_with = indexAt(rows, 93.0);
    for (std::size_t i = i_with; i < i_end_with; i += 285) {
        INFO("t " << rows[i].t << " s: every sample " << full.hard_iron[i].transpose() << " uT, paced "
                  << paced.hard_iron[i].transpose() << " uT, optical fit " << magnet.transpose());
        REQUIRE(paced.converged[i]);
        REQUIRE((paced.hard_iron[i] - magnet).norm() < 0.03 * kField);
        REQUIRE((paced.hard_iron[i] - magnet).norm() < (full.hard_iron[i] - magnet).norm() + 0.01 * kField);
    }
}

TEST_CASE("BROAD 05, 07, 14 (undisturbed): the estimate stays near zero", "[online_hard_iron][broad]") {
    for (const char* name : {"05_undisturbed_slow_rotation_with_breaks_B", "07_undisturbed_fast_rotation_B",
                             "14_undisturbed_slow_translation_with_breaks_B"}) {
        const auto rows = readBroad(name);
        const Trace trace = runFilter(rows);
        const auto [worst, converged] = largestWhileConverged(trace);
        INFO(name << ": largest |b| while converged " << worst << " uT over " << converged << " samples, "
                  << trace.reacquisitions << " re-acquisitions");
        CHECK(converged > static_cast<long>(rows.size()) / 2);
        CHECK(worst < 0.06 * kField);  // the heading filter's norm gate: 6 % of F
    }
}

TEST_CASE("BROAD 30: a magnet in the room does not drag the estimate", "[online_hard_iron][broad]") {
    const auto rows = readBroad("30_disturbed_stationary_magnet_C");
    const Trace trace = runFilter(rows);
    const auto [worst, converged] = largestWhileConverged(trace);
    // The passes near the magnet (up to 60 % of F, 0.1 s each, at 45.6, 84.4 and 126.4 s).
    const Vec3 before = trace.hard_iron[indexAt(rows, 125.0)], after = trace.hard_iron[indexAt(rows, 128.0)];
    INFO("largest |b| while converged " << worst << " uT; across the 126 s pass " << before.transpose()
                                        << " -> " << after.transpose() << "; " << trace.reacquisitions
                                        << " re-acquisitions");
    CHECK(converged > static_cast<long>(rows.size()) / 2);
    // 8 % of F: the largest value (3.2 uT, measured) comes at about 35 s, in the first seconds of
    // 8 rad/s turns and before any pass near the magnet (gyro timing and scale errors, as on 07);
    // the Estimator ignores estimates within 10 % of F of its calibration. What the magnet itself
    // does is checked next: the estimate across the strongest pass, and no re-acquisition.
    CHECK(worst < 0.08 * kField);
    CHECK((after - before).norm() < 0.02 * kField);
    CHECK(trace.reacquisitions == 0);
}

TEST_CASE("BROAD 32 through the Estimator in free mode: the magnet's hard iron reaches the heading filter",
          "[online_hard_iron][broad][estimator]") {
    const auto rows = readBroad("32_disturbed_attached_magnet_1cm");
    const Vec3 magnet = referenceHardIron(rows, 42.0, 93.0);
    EstimatorParams params;
    params.heading.mode = MotionMode::kFree;
    Estimator estimator(params);
    EstimatorParams vehicle_params;  // vehicle mode: the online filter does not run by default
    Estimator vehicle(vehicle_params);
    Vec3 during = Vec3::Zero();
    OnlineHardIronQuality vehicle_quality = OnlineHardIronQuality::kConverged;
    for (const Row& r : rows) {
        const EstimatorOutput& out = estimator.update(r.sample);
        vehicle_quality = vehicle.update(r.sample).online_hard_iron;
        if (r.t < 90.0) during = estimator.calibration().hard_iron;
        (void)out;
    }
    const Vec3 after = estimator.calibration().hard_iron;
    INFO("heading filter's hard iron at 90 s "
         << during.transpose() << " uT (optical fit " << magnet.transpose() << "), at the end "
         << after.transpose() << " (expected zero: "
         << "the magnet is off), applied " << estimator.onlineHardIronApplied() << " times");
    CHECK((during - magnet).norm() < 0.05 * kField);
    CHECK(after.norm() == 0.0);  // the base (no calibration) restored exactly
    CHECK(estimator.onlineHardIronApplied() >= 2);
    CHECK(vehicle_quality == OnlineHardIronQuality::kNotInitialized);
    CHECK(vehicle.calibration().hard_iron.norm() == 0.0);
}
