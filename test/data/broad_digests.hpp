#pragma once
// What the ten BROAD CSVs held, computed from the CSVs themselves before they were converted
// (2026-12-15): rows, rows whose ref_qw is nan and the sum of `moving` (awk over the CSV), and
// the CRC-32 of every value rounded to its column's type (`tools/data/colfile.py digest` on the
// CSVs). data/broad/*.cols.xz must decode to exactly these.
#include <cstdint>

namespace maghead::test {

struct BroadDigest {
    const char* trial;
    std::size_t rows;
    std::size_t ref_nan_rows;
    long moving_rows;
    std::uint32_t crc32;
};

inline constexpr BroadDigest kBroadDigests[] = {
    {"03_undisturbed_slow_rotation_C", 58412, 4086, 34385, 0x8f7f490f},
    {"05_undisturbed_slow_rotation_with_breaks_B", 59212, 2009, 29132, 0x8aa5bb58},
    {"07_undisturbed_fast_rotation_B", 52518, 1594, 33617, 0x18b063f7},
    {"10_undisturbed_slow_translation_A", 55409, 42, 34861, 0x45c8147b},
    {"14_undisturbed_slow_translation_with_breaks_B", 55402, 3867, 26641, 0xc3c5ffb4},
    {"15_undisturbed_fast_translation_A", 52556, 86, 30226, 0xaf1020d6},
    {"25_disturbed_tapping_B", 56494, 4845, 33898, 0x253cf8f1},
    {"30_disturbed_stationary_magnet_C", 50059, 1347, 27518, 0xfb19daab},
    {"32_disturbed_attached_magnet_1cm", 47639, 2203, 25147, 0x5146c8d9},
    {"35_disturbed_attached_magnet_4cm", 46885, 3921, 24398, 0x9a733665},
};

}  // namespace maghead::test
