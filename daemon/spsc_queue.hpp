#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace maghead::daemon {

/// A bounded, lock-free, single-producer single-consumer ring. The producer (the I/O thread)
/// never waits: when the ring is full, tryPush fails and the caller counts an overrun. The
/// consumer may block in waitPop until an element arrives or the timeout passes.
/// Capacity must be a power of two; no allocation after construction.
template <typename T, std::size_t Capacity>
class SpscQueue {
    static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "capacity must be a power of two");

public:
    /// Producer side. Returns false (and leaves the ring unchanged) when full.
    bool tryPush(const T& value) {
        const std::size_t head = head_.load(std::memory_order_relaxed);
        if (head - tail_.load(std::memory_order_acquire) == Capacity) return false;
        slots_[head & (Capacity - 1)] = value;
        head_.store(head + 1, std::memory_order_release);
        signal_.fetch_add(1, std::memory_order_release);
        signal_.notify_one();
        return true;
    }

    /// Consumer side. Returns false when empty.
    bool tryPop(T& out) {
        const std::size_t tail = tail_.load(std::memory_order_relaxed);
        if (head_.load(std::memory_order_acquire) == tail) return false;
        out = slots_[tail & (Capacity - 1)];
        tail_.store(tail + 1, std::memory_order_release);
        return true;
    }

    /// Consumer side: waits until an element is there, or until `stop` is set and
    /// wakeConsumer() called. Returns false only when stopped with the ring empty.
    bool waitPop(T& out, const std::atomic<bool>& stop) {
        for (;;) {
            // Read the signal before looking, so that a push after the look changes it.
            const std::uint32_t seen = signal_.load(std::memory_order_acquire);
            if (tryPop(out)) return true;
            if (stop.load(std::memory_order_acquire)) return false;
            signal_.wait(seen, std::memory_order_acquire);
        }
    }

    /// Wakes a consumer blocked in waitPop (after setting its stop flag).
    void wakeConsumer() {
        signal_.fetch_add(1, std::memory_order_release);
        signal_.notify_all();
    }

    std::size_t size() const {
        return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
    }
    static constexpr std::size_t capacity() { return Capacity; }

private:
    static constexpr std::size_t kCacheLine = 64;
    alignas(kCacheLine) std::atomic<std::size_t> head_{0};      // next slot to write (producer)
    alignas(kCacheLine) std::atomic<std::size_t> tail_{0};      // next slot to read (consumer)
    alignas(kCacheLine) std::atomic<std::uint32_t> signal_{0};  // changes on every push and wake
    alignas(kCacheLine) std::array<T, Capacity> slots_{};
};

}  // namespace maghead::daemon
