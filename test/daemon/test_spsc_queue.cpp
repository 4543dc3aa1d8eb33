// The sample queue between the I/O thread and the estimator: nothing lost, nothing reordered,
// and a full queue refuses instead of blocking the producer.
#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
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

TEST_CASE("a consumer that sleeps between elements misses no wake-up", "[spsc]") {
    // The producer pushes one element at a time with pauses, so the consumer goes to sleep before
    // nearly every one; a lost wake-up would leave it asleep. A watchdog stops it after 30 s so
    // that such a bug fails the test instead of hanging it.
    SpscQueue<int, 8> queue;
    std::atomic<bool> stop{false};
    constexpr int kCount = 3000;
    std::thread producer([&] {
        for (int i = 0; i < kCount; ++i) {
            while (!queue.tryPush(i)) std::this_thread::yield();
            if (i % 3 == 0) std::this_thread::sleep_for(std::chrono::microseconds(50 + i % 200));
        }
    });
    std::atomic<bool> finished{false};
    std::thread watchdog([&] {
        for (int waited_ms = 0; waited_ms < 30'000 && !finished.load(); waited_ms += 10)
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        stop.store(true);
        queue.wakeConsumer();
    });
    int received = 0;
    int value = -1;
    bool in_order = true;
    while (received < kCount && queue.waitPop(value, stop)) {
        in_order = in_order && value == received;
        ++received;
    }
    finished.store(true);
    producer.join();
    watchdog.join();
    CHECK(received == kCount);
    CHECK(in_order);
}
