// Cost of one WMM2025 evaluation (field and secular variation at a point and date): the daemon
// calls it when the GNSS position or the date changes, never per inertial sample.
#include <chrono>
#include <cstdio>

#include "geomag/wmm.hpp"

int main() {
    using Clock = std::chrono::steady_clock;
    const auto& model = maghead::geomag::MagneticModel::wmm2025();
    constexpr int kCalls = 200000;
    double checksum = 0.0;
    const auto start = Clock::now();
    for (int i = 0; i < kCalls; ++i) {
        // Points spread over the globe so that no result can be reused.
        const double latitude = -89.0 + 178.0 * (i % 997) / 996.0;
        const double longitude = -180.0 + 360.0 * (i % 991) / 990.0;
        const auto result =
            model.field({latitude, longitude, 0.1 * (i % 11)}, 2025.0 + 5.0 * (i % 101) / 100.0);
        if (result) checksum += result->declination_deg;
    }
    const double elapsed_ns = std::chrono::duration<double, std::nano>(Clock::now() - start).count();
    std::printf("wmm2025 field(): %.0f ns per call (%d calls; checksum %.3f)\n", elapsed_ns / kCalls, kCalls,
                checksum);
    return 0;
}
