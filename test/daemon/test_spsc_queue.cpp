// The sample queue between the I/O thread and the estimator: nothing lost, nothing reordered,
// and a full queue refuses instead of blocking the producer.
#include <catch2/catch.hpp>

#include <thread>

#include "spsc_queue.hpp"

using maghead::daemon::SpscQueue;

TEST_CASE("a full queue refuses and keeps its contents", "[spsc]") {
    SpscQueue<int, 4> queue;
    for (int i = 0; i < 4; ++i) REQUIRE(queue.tryPush(i));
    CHECK_FALSE(queue.tryPush(99));
    CHECK(queue.size() == 4);
    for (int i = 0; i < 4; ++i) {
        int value = -1;
        REQUIRE(queue.tryPop(value));
        CHECK(value == i);
    }
    int value = -1;
    CHECK_FALSE(queue.tryPop(value));
}

TEST_CASE("a producer and a consumer thread pass every element in order", "[spsc]") {
    SpscQueue<std::uint64_t, 64> queue;
    std::atomic<bool> stop{false};
    constexpr std::uint64_t kCount = 50'000;
    std::thread producer([&] {
        for (std::uint64_t i = 0; i < kCount;) {
            if (queue.tryPush(i))
                ++i;
            else {
                // The consumer is behind: retry, as a test may; the daemon counts an overrun.
                std::this_thread::yield();
            }
        }
    });
    std::uint64_t expected = 0;
    bool in_order = true;
    std::uint64_t value = 0;
    while (expected < kCount && queue.waitPop(value, stop)) {
        in_order = in_order && value == expected;
        ++expected;
    }
    producer.join();
    CHECK(in_order);
    CHECK(expected == kCount);
}

TEST_CASE("a blocked consumer wakes when stopped", "[spsc]") {
    SpscQueue<int, 8> queue;
    std::atomic<bool> stop{false};
    bool popped = true;
    std::thread consumer([&] {
        int value = 0;
        popped = queue.waitPop(value, stop);
    });
    stop.store(true);
    queue.wakeConsumer();
    consumer.join();
    CHECK_FALSE(popped);
}
