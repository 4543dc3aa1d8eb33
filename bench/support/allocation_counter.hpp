#pragma once

// Counts heap allocations, for the benchmarks' "allocations per sample" figure: the global
// operator new is replaced by one that counts. Include this header in exactly one source file of
// a benchmark executable (its main), and read heapAllocations() around the measured loop.

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>

namespace maghead::bench {
inline std::atomic<std::uint64_t> g_heap_allocations{0};
inline std::uint64_t heapAllocations() { return g_heap_allocations.load(std::memory_order_relaxed); }
}  // namespace maghead::bench

void* operator new(std::size_t size) {
    maghead::bench::g_heap_allocations.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
