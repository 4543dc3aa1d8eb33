// SampleTimeFine unwrapping, lost-sample counting and the ImuSample hand-off.
#include <catch2/catch.hpp>

#include <cstdint>
#include <string>

#include "einride_golden.hpp"
#include "stream_helpers.hpp"
#include "xbus/imu_sample.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/mtdata2_builder.hpp"
#include "xbus/sample_tracker.hpp"

using namespace maghead::xbus;

TEST_CASE("SampleTimeFine becomes microseconds", "[xbus][tracker]") {
    SampleTracker tracker;
    auto first = tracker.update(std::uint16_t{1}, std::uint32_t{51703123});
    REQUIRE(first.device_time_us);
    CHECK(*first.device_time_us == 5'170'312'300);
    auto second = tracker.update(std::uint16_t{2}, std::uint32_t{51703223});
    CHECK(*second.device_time_us == 5'170'322'300);
    CHECK(second.lost_before == 0);
    CHECK_FALSE(second.discontinuity);
    CHECK_FALSE(second.out_of_order);
}

TEST_CASE("the one-day wrap of the 100-series is unwrapped", "[xbus][tracker]") {
    SampleTracker tracker;
    std::uint32_t ticks = 863'999'000;
    std::int64_t previous = *tracker.update(std::nullopt, ticks).device_time_us;
    for (int i = 0; i < 40; ++i) {
        ticks = static_cast<std::uint32_t>((ticks + 100) % 864'000'000);
        const auto t = tracker.update(std::nullopt, ticks);
        REQUIRE(t.device_time_us);
        INFO("step " << i << " raw " << ticks);
        CHECK(*t.device_time_us - previous == 10'000);
        CHECK_FALSE(t.discontinuity);
        previous = *t.device_time_us;
    }
    CHECK(ticks < 10'000);  // it did wrap
}

TEST_CASE("a GNSS sample from before midnight is out of order, not a restart", "[xbus][tracker]") {
    SampleTracker tracker;
    tracker.update(std::nullopt, 863'999'950u);
    const auto after_wrap = tracker.update(std::nullopt, 50u);  // 100 ticks later, across midnight
    REQUIRE_FALSE(after_wrap.discontinuity);
    const auto gnss = tracker.update(std::nullopt, 863'999'000u);
    CHECK(gnss.out_of_order);
    CHECK_FALSE(gnss.discontinuity);
    CHECK(*after_wrap.device_time_us - *gnss.device_time_us == 1'050 * kUsPerTick);
    const auto next = tracker.update(std::nullopt, 150u);
    CHECK(*next.device_time_us - *after_wrap.device_time_us == 10'000);
}

TEST_CASE("the u32 wrap is unwrapped", "[xbus][tracker]") {
    SampleTracker tracker;
    std::uint32_t ticks = 4'294'967'000u;
    std::int64_t previous = *tracker.update(std::nullopt, ticks).device_time_us;
    for (int i = 0; i < 10; ++i) {
        ticks += 100;  // wraps modulo 2^32
        const auto t = tracker.update(std::nullopt, ticks);
        CHECK(*t.device_time_us - previous == 10'000);
        CHECK_FALSE(t.discontinuity);
        previous = *t.device_time_us;
    }
    CHECK(ticks < 1'000u);
}

TEST_CASE("packet counter gaps count lost samples, across the u16 wrap", "[xbus][tracker]") {
    SampleTracker tracker;
    CHECK(tracker.update(std::uint16_t{65530}, std::nullopt).lost_before == 0);
    CHECK(tracker.update(std::uint16_t{65531}, std::nullopt).lost_before == 0);
    CHECK(tracker.update(std::uint16_t{65534}, std::nullopt).lost_before == 2);
    CHECK(tracker.update(std::uint16_t{1}, std::nullopt).lost_before == 2);  // 65535 and 0 lost
    const auto duplicate = tracker.update(std::uint16_t{1}, std::nullopt);
    CHECK(duplicate.duplicate);
    CHECK(duplicate.lost_before == 0);
    CHECK(tracker.update(std::uint16_t{2}, std::nullopt).lost_before == 0);
    CHECK(tracker.lostTotal() == 4);
}

TEST_CASE("a restart is a discontinuity and time stays monotonic", "[xbus][tracker]") {
    SampleTracker tracker;
    tracker.update(std::nullopt, 1'000'000'000u);  // above one day: a u32 device
    const auto later = tracker.update(std::nullopt, 1'000'000'100u);
    const auto restarted = tracker.update(std::nullopt, 50u);
    CHECK(restarted.discontinuity);
    CHECK(*restarted.device_time_us > *later.device_time_us);
    const auto next = tracker.update(std::nullopt, 150u);
    CHECK_FALSE(next.discontinuity);
    CHECK(*next.device_time_us - *restarted.device_time_us == 10'000);
    const auto jump = tracker.update(std::nullopt, 150u + 3'600u * 10'000u);  // one hour later
    CHECK(jump.discontinuity);
    CHECK(tracker.discontinuities() == 2);
}

TEST_CASE("real capture: GNSS messages are out of order, nothing is lost", "[xbus][tracker][real]") {
    const std::string dir = std::string(MAGHEAD_DATA_DIR) + "/xsens/einride-1";
    const auto frames =
        maghead::xbus::test::frameAll(maghead::xbus::test::readBinary(dir + "/output.bin"), 0);
    REQUIRE(frames.size() == 100);
    SampleTracker tracker;
    std::int64_t newest = 0;
    int gnss = 0;
    int inertial = 0;
    for (const auto& frame : frames) {
        const MtData2 m = decodeMtData2(frame.payload);
        const TrackedSample t = tracker.update(m);
        REQUIRE(t.device_time_us);
        CHECK(t.lost_before == 0);
        CHECK_FALSE(t.discontinuity);
        if (m.gnss_pvt) {
            // The GNSS message carries the older time of its fix.
            ++gnss;
            CHECK(t.out_of_order);
            CHECK(*t.device_time_us < newest);
            CHECK_FALSE(toImuSample(m, *t.device_time_us));
        } else {
            CHECK_FALSE(t.out_of_order);
            if (inertial > 0) CHECK(*t.device_time_us - newest == 10'000);  // 100 Hz
            newest = *t.device_time_us;
            ++inertial;
        }
    }
    CHECK(gnss == 4);
    CHECK(inertial == 96);
    CHECK(tracker.lostTotal() == 0);
}

TEST_CASE("toImuSample carries acc, gyr and mag in the sensor frame", "[xbus][imu]") {
    MtData2Builder builder;
    builder.addReals(DataId::Acceleration, {0.1, -0.2, 9.81}, Precision::Float64)
        .addReals(DataId::RateOfTurn, {0.01, 0.02, -0.03}, Precision::Float64)
        .addReals(DataId::MagneticField, {0.5, -0.25, 0.75}, Precision::Float64);
    const auto sample = toImuSample(decodeMtData2(builder.payload()), 123'456);
    REQUIRE(sample);
    CHECK(sample->device_time_us == 123'456);
    CHECK(sample->has_acc);
    CHECK(sample->has_gyr);
    CHECK(sample->has_mag);
    CHECK(sample->acc == Eigen::Vector3d(0.1, -0.2, 9.81));
    CHECK(sample->gyr == Eigen::Vector3d(0.01, 0.02, -0.03));
    CHECK(sample->mag == Eigen::Vector3d(0.5, -0.25, 0.75));

    MtData2Builder without_mag;
    without_mag.addReals(DataId::AccelerationHR, {1.0, 2.0, 3.0})
        .addReals(DataId::RateOfTurnHR, {4.0, 5.0, 6.0});
    const auto hr = toImuSample(decodeMtData2(without_mag.payload()), 0);
    REQUIRE(hr);
    CHECK(hr->acc == Eigen::Vector3d(1.0, 2.0, 3.0));
    CHECK(hr->gyr == Eigen::Vector3d(4.0, 5.0, 6.0));
    CHECK_FALSE(hr->has_mag);
    CHECK(hr->mag == Eigen::Vector3d::Zero());

    MtData2Builder orientation_only;
    orientation_only.addReals(DataId::EulerAngles, {1.0, 2.0, 3.0});
    CHECK_FALSE(toImuSample(decodeMtData2(orientation_only.payload()), 0));
}
