#include <catch2/catch.hpp>

#include "latency_stats.hpp"

using maghead::daemon::LatencyStats;

TEST_CASE("latency percentiles over a period", "[latency]") {
    LatencyStats stats;
    for (int i = 1; i <= 1000; ++i) stats.add(static_cast<double>(i));  // 1..1000 us, in order
    const auto figures = stats.closePeriod();
    CHECK(figures.count == 1000);
    CHECK(figures.p50_us == Approx(500.0).margin(1.0));
    CHECK(figures.p99_us == Approx(990.0).margin(1.0));
    CHECK(figures.max_us == 1000.0);
    const auto empty = stats.closePeriod();  // a new period starts empty
    CHECK(empty.count == 0);
    CHECK(empty.max_us == 0.0);
}

TEST_CASE("a period longer than the buffer keeps its maximum and a fair median", "[latency]") {
    LatencyStats stats;
    for (std::size_t i = 0; i < 3 * LatencyStats::kCapacity; ++i) stats.add(i % 2 == 0 ? 10.0 : 20.0);
    stats.add(5000.0);
    const auto figures = stats.closePeriod();
    CHECK(figures.count == 3 * LatencyStats::kCapacity + 1);
    CHECK(figures.max_us == 5000.0);
    CHECK((figures.p50_us == 10.0 || figures.p50_us == 20.0));
}
