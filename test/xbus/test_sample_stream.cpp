// SampleStream: the one policy from MTData2 messages to the estimators' samples, shared by the
// daemon, maghead-offline and the latency floor. Duplicates and stale samples are dropped and
// counted, time-less samples take their time from PacketCounter when the period is known, and a
// discontinuity keeps time monotonic and carries the gap's real length.
#include <catch2/catch.hpp>

#include <optional>
#include <vector>

#include "xbus/mtdata2_builder.hpp"
#include "xbus/sample_stream.hpp"

using namespace maghead::xbus;

namespace {

// An inertial message; counter and time only when given.
MtData2Builder inertial(std::optional<std::uint16_t> counter, std::optional<std::uint32_t> ticks) {
    MtData2Builder builder;
    if (counter) builder.addPacketCounter(*counter);
    if (ticks) builder.addSampleTimeFine(*ticks);
    builder.addReals(DataId::Acceleration, {0.0, 0.0, 9.81}, Precision::Float32)
        .addReals(DataId::RateOfTurn, {0.0, 0.0, 0.1}, Precision::Float32);
    return builder;
}

}  // namespace

TEST_CASE("SampleStream drops duplicates and stale samples, and counts them", "[xbus][stream]") {
    SampleStream stream;
    std::vector<std::int64_t> times;
    for (const auto& [counter, ticks] : std::vector<std::pair<std::uint16_t, std::uint32_t>>{
             {1, 100}, {2, 200}, {2, 200}, {3, 300}, {4, 250}, {5, 500}}) {
        if (const StreamSample* sample = stream.onMtData2(inertial(counter, ticks).payload(), std::nullopt))
            times.push_back(sample->imu.device_time_us);
    }
    CHECK(times == std::vector<std::int64_t>{10'000, 20'000, 30'000, 50'000});
    CHECK(stream.counters().duplicates == 1);
    CHECK(stream.counters().out_of_order == 1);
    CHECK(stream.counters().samples == 4);
}

TEST_CASE("SampleStream times a message without SampleTimeFine from PacketCounter, or drops it",
          "[xbus][stream]") {
    SampleStream unknown_rate;
    CHECK(unknown_rate.onMtData2(inertial(7, std::nullopt).payload(), std::nullopt) == nullptr);
    CHECK(unknown_rate.counters().without_time == 1);

    // A device that sends no SampleTimeFine gave every sample time 0 before: the filter never ran.
    SampleStream at_100_hz({10'000, {}});
    std::vector<std::int64_t> times;
    for (const std::uint16_t counter : std::vector<std::uint16_t>{65534, 65535, 0, 2}) {  // wraps; one lost
        const StreamSample* sample =
            at_100_hz.onMtData2(inertial(counter, std::nullopt).payload(), std::nullopt);
        REQUIRE(sample != nullptr);
        CHECK(sample->time_from_counter);
        times.push_back(sample->imu.device_time_us);
    }
    CHECK(times[1] - times[0] == 10'000);
    CHECK(times[2] - times[1] == 10'000);
    CHECK(times[3] - times[2] == 20'000);
    CHECK(at_100_hz.counters().lost == 1);
}

TEST_CASE("SampleStream keeps time monotonic across a reopen and a device restart, with the real gap",
          "[xbus][stream]") {
    SampleStream stream;
    const StreamSample* first = stream.onMtData2(inertial(10, 50'000).payload(), 1'000'000);
    REQUIRE(first != nullptr);
    CHECK(first->imu.time_gap_us == 0);
    const StreamSample* second = stream.onMtData2(inertial(11, 50'100).payload(), 1'010'000);
    REQUIRE(second != nullptr);
    const std::int64_t before = second->imu.device_time_us;
    CHECK(second->imu.time_gap_us == 0);

    // Unplugged for 10 s; the device restarted meanwhile (its clock and counter from 0).
    stream.onReopen();
    const StreamSample* after = stream.onMtData2(inertial(0, 0).payload(), 11'010'000);
    REQUIRE(after != nullptr);
    CHECK(after->imu.time_gap_us == 10'000'000);
    CHECK(after->imu.device_time_us == before + 10'000'000);
    CHECK(after->lost_before == 0);  // a restarted counter is no loss
    const StreamSample* next = stream.onMtData2(inertial(1, 100).payload(), 11'020'000);
    REQUIRE(next != nullptr);
    CHECK(next->imu.device_time_us == before + 10'000'000 + 10'000);
    CHECK(next->imu.time_gap_us == 0);
    CHECK(stream.counters().discontinuities == 1);
}

TEST_CASE(
    "SampleStream takes a jump in SampleTimeFine as a gap, measured by the caller's clock or the device's",
    "[xbus][stream]") {
    SampleStream with_clock;
    REQUIRE(with_clock.onMtData2(inertial(1, 1'000).payload(), 5'000'000) != nullptr);
    const StreamSample* jumped = with_clock.onMtData2(inertial(2, 1'000 + 200'000).payload(), 25'000'000);
    REQUIRE(jumped != nullptr);  // 20 s later on both clocks: beyond the tracker's 10 s
    CHECK(jumped->imu.time_gap_us == 20'000'000);

    SampleStream offline;  // no clock: the device's own step
    REQUIRE(offline.onMtData2(inertial(1, 1'000).payload(), std::nullopt) != nullptr);
    const StreamSample* step = offline.onMtData2(inertial(2, 1'000 + 200'000).payload(), std::nullopt);
    REQUIRE(step != nullptr);
    CHECK(step->imu.time_gap_us == 20'000'000);
    CHECK(step->imu.device_time_us == 20'100'000);
}

TEST_CASE("SampleStream hands a GNSS position to the next sample, once", "[xbus][stream]") {
    SampleStream stream;
    MtData2Builder gnss;
    gnss.addPacketCounter(1).addSampleTimeFine(100).addReals(DataId::LatLon, {52.5, 13.4},
                                                             Precision::Float64);
    CHECK(stream.onMtData2(gnss.payload(), std::nullopt) == nullptr);  // no inertial data
    const StreamSample* with = stream.onMtData2(inertial(2, 200).payload(), std::nullopt);
    REQUIRE(with != nullptr);
    REQUIRE(with->position.has_value());
    CHECK((*with->position)[0] == 52.5);
    CHECK((*with->position)[1] == 13.4);
    const StreamSample* without = stream.onMtData2(inertial(3, 300).payload(), std::nullopt);
    REQUIRE(without != nullptr);
    CHECK_FALSE(without->position.has_value());
}
