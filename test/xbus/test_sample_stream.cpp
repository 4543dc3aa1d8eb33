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

TEST_CASE("SampleStream takes a device restart in a file for a gap of unknown length, not a wrap",
          "[xbus][stream]") {
    // 100 s of streaming, then the device unplugged and powered up again: both counters from 0.
    SampleStream file;  // no clock, no UtcTime
    REQUIRE(file.onMtData2(inertial(9'999, 999'900).payload(), std::nullopt) != nullptr);
    const StreamSample* last = file.onMtData2(inertial(10'000, 1'000'000).payload(), std::nullopt);
    REQUIRE(last != nullptr);
    const std::int64_t before = last->imu.device_time_us;
    const StreamSample* restarted = file.onMtData2(inertial(0, 5'000).payload(), std::nullopt);
    REQUIRE(restarted != nullptr);
    CHECK(restarted->imu.time_gap_us == maghead::kUnknownTimeGapUs);
    CHECK(restarted->lost_before == 0);
    CHECK(restarted->imu.device_time_us == before + kUsPerTick);  // monotonic, no length made up
    const StreamSample* next = file.onMtData2(inertial(1, 5'100).payload(), std::nullopt);
    REQUIRE(next != nullptr);
    CHECK(next->imu.time_gap_us == 0);
    CHECK(next->imu.device_time_us == before + kUsPerTick + 10'000);
    CHECK(file.counters().lost == 0);
    CHECK(file.counters().discontinuities == 1);
    CHECK(file.counters().unknown_gaps == 1);

    // Timed from PacketCounter alone, a restart (or a step beyond the tracker's 10 s) is the same.
    SampleStream counter_only({10'000, {}});
    REQUIRE(counter_only.onMtData2(inertial(5'000, std::nullopt).payload(), std::nullopt) != nullptr);
    const StreamSample* from_zero = counter_only.onMtData2(inertial(0, std::nullopt).payload(), std::nullopt);
    REQUIRE(from_zero != nullptr);
    CHECK(from_zero->imu.time_gap_us == maghead::kUnknownTimeGapUs);
    CHECK(from_zero->lost_before == 0);
    CHECK(counter_only.counters().lost == 0);
}

TEST_CASE("SampleStream measures a restart in a file by the device's UtcTime", "[xbus][stream]") {
    auto at = [](std::uint16_t counter, std::uint32_t ticks, UtcTime utc) {
        MtData2Builder builder = inertial(counter, ticks);
        builder.addUtcTime(utc);
        return builder;
    };
    // Over a new year: 23:59:59.990 to 00:00:05.000, 5.01 s.
    SampleStream file;
    REQUIRE(file.onMtData2(at(9'999, 999'900, {980'000'000, 2028, 12, 31, 23, 59, 59, 0x07}).payload(),
                           std::nullopt) != nullptr);
    const StreamSample* last = file.onMtData2(
        at(10'000, 1'000'000, {990'000'000, 2028, 12, 31, 23, 59, 59, 0x07}).payload(), std::nullopt);
    REQUIRE(last != nullptr);
    const std::int64_t before = last->imu.device_time_us;
    const StreamSample* restarted =
        file.onMtData2(at(0, 5'000, {0, 2029, 1, 1, 0, 0, 5, 0x07}).payload(), std::nullopt);
    REQUIRE(restarted != nullptr);
    CHECK(restarted->imu.time_gap_us == 5'010'000);
    CHECK(restarted->imu.device_time_us == before + 5'010'000);
    CHECK(file.counters().unknown_gaps == 0);

    // UTC not yet valid after the power-up (flags without 0x04): unknown again.
    SampleStream no_fix;
    REQUIRE(no_fix.onMtData2(at(10'000, 1'000'000, {0, 2026, 6, 1, 12, 0, 0, 0x07}).payload(),
                             std::nullopt) != nullptr);
    const StreamSample* invalid =
        no_fix.onMtData2(at(0, 5'000, {0, 2026, 6, 1, 12, 0, 5, 0x03}).payload(), std::nullopt);
    REQUIRE(invalid != nullptr);
    CHECK(invalid->imu.time_gap_us == maghead::kUnknownTimeGapUs);
}

TEST_CASE("utcMicroseconds: valid UtcTime since 1970, else nothing", "[xbus][stream]") {
    CHECK(utcMicroseconds(UtcTime{0, 1970, 1, 1, 0, 0, 0, 0x04}) == 0);
    CHECK(utcMicroseconds(UtcTime{500'000'000, 2000, 3, 1, 0, 0, 1, 0x04}) == 951'868'801'500'000);
    CHECK_FALSE(utcMicroseconds(UtcTime{0, 2000, 3, 1, 0, 0, 1, 0x03}));
    CHECK_FALSE(utcMicroseconds(UtcTime{0, 2000, 13, 1, 0, 0, 1, 0x04}));
    CHECK_FALSE(utcMicroseconds(std::nullopt));
    // And back: the UtcTime of a time since 1970 gives that time again.
    CHECK(utcTimeOf(951'868'801'500'000, 0x04) == UtcTime{500'000'000, 2000, 3, 1, 0, 0, 1, 0x04});
    for (const std::int64_t us :
         {std::int64_t{0}, std::int64_t{1'797'514'699'136'153}, std::int64_t{4'102'444'799'999'999}})
        CHECK(utcMicroseconds(utcTimeOf(us, 0x04)) == us);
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
