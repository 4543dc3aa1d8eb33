#pragma once

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace maghead::daemon {

/// A bounded, lock-free, single-producer single-consumer ring. The producer (the I/O thread)
/// never waits: when the ring is full, tryPush fails and the caller counts an overrun. The
/// consumer may block in waitPop until an element arrives or it is stopped.
/// Capacity must be a power of two; no allocation after construction.
/// The consumer sleeps on a futex, and the producer makes the wake-up system call only when the
/// consumer says it sleeps: a busy estimator costs the I/O thread nothing, and no spinning
/// (std::atomic::wait spins with sched_yield first) burns CPU at 400 Hz.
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
        wake();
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

    /// Consumer side: waits until an element is there (true), or until `wake_for()` holds and
    /// wakeConsumer() is called (false, once the ring is empty: elements come first).
    template <typename WakeFor>
    bool waitPop(T& out, WakeFor wake_for) {
        for (;;) {
            if (tryPop(out)) return true;
            if (wake_for()) return false;
            // Read the signal, then say we sleep, then look again: a push (or wake) after that
            // look changes the signal (so the futex does not sleep) and sees sleeping_ (so it wakes us).
            const std::uint32_t seen = signal_.load(std::memory_order_seq_cst);
            sleeping_.store(true, std::memory_order_seq_cst);
            if (head_.load(std::memory_order_seq_cst) == tail_.load(std::memory_order_relaxed) && !wake_for())
                futex(FUTEX_WAIT_PRIVATE, seen);
            sleeping_.store(false, std::memory_order_relaxed);
        }
    }
    /// The same until `stop` is set (and wakeConsumer() called).
    bool waitPop(T& out, const std::atomic<bool>& stop) {
        return waitPop(out, [&stop] { return stop.load(std::memory_order_seq_cst); });
    }

    /// Wakes a consumer blocked in waitPop (after setting what it waits for).
    void wakeConsumer() { wake(); }

    std::size_t size() const {
        return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
    }
    static constexpr std::size_t capacity() { return Capacity; }

private:
    void wake() {
        signal_.fetch_add(1, std::memory_order_seq_cst);
        if (sleeping_.load(std::memory_order_seq_cst)) futex(FUTEX_WAKE_PRIVATE, 1);
    }
    void futex(int operation, std::uint32_t value) {
        static_assert(sizeof(std::atomic<std::uint32_t>) == sizeof(std::uint32_t));
        ::syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&signal_), operation, value, nullptr, nullptr,
                  0);
    }

    static constexpr std::size_t kCacheLine = 64;
    alignas(kCacheLine) std::atomic<std::size_t> head_{0};      // next slot to write (producer)
    alignas(kCacheLine) std::atomic<std::size_t> tail_{0};      // next slot to read (consumer)
    alignas(kCacheLine) std::atomic<std::uint32_t> signal_{0};  // changes on every push and wake
    std::atomic<bool> sleeping_{false};                         // the consumer is in (or near) FUTEX_WAIT
    alignas(kCacheLine) std::array<T, Capacity> slots_{};
};

}  // namespace maghead::daemon
