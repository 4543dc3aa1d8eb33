// libFuzzer target over the two files a user writes or keeps: the YAML configuration and the
// calibration file, parsed from text exactly as magheadd and the tools parse them.
//
// Invariants checked on every input (a violation aborts, so the fuzzer reports it): a parse never
// throws; a refused configuration names at least one problem; a calibration file read without
// error holds only records within the plausible ranges. ASan/UBSan catch the rest.
//
// Short seeded run: part of `make test` (the sanitizer build), as ctest fuzz_settings_short_run.
// Long run (from the project root, after `make test-asan`):
//   mkdir -p /tmp/settings-corpus && build-asan/bin/fuzz_settings -max_total_time=3600 \
//       /tmp/settings-corpus test/settings/fuzz/corpus
// A crash is written to ./crash-<hash>; `build-asan/bin/fuzz_settings crash-<hash>` replays it.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "calibration_store.hpp"
#include "config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    try {
        const auto config = maghead::settings::parseConfig(text, "fuzz.yaml");
        if (!config.ok() && config.problems.empty()) std::abort();
        const auto calibration = maghead::settings::parseCalibrationFile(text, "fuzz.yaml");
        if (calibration.error.empty()) {
            for (const auto& [device_id, record] : calibration.records) {
                if (!record.hard_iron.allFinite() || record.hard_iron.cwiseAbs().maxCoeff() > 16.0)
                    std::abort();
                if (!std::isfinite(record.field_intensity)) std::abort();
            }
        }
    } catch (const std::exception& exception) {
        // Every problem must come back as a message, never as an exception.
        std::fprintf(stderr, "fuzz_settings: exception: %s\n", exception.what());
        std::abort();
    } catch (...) {
        std::abort();
    }
    return 0;
}
