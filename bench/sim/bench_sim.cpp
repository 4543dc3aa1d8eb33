// How fast the simulator runs: samples per second of the model alone, and with the emulated
// device encoding every sample as MTData2 (what maghead-sim --fast does, minus the writing).
#include <chrono>
#include <cstdio>
#include <string>

#include "sim/device.hpp"
#include "sim/simulator.hpp"

namespace {

template <typename Body>
void measure(const char* what, maghead::sim::Scenario scenario, int rate_hz, Body body) {
    maghead::sim::SimParams params;
    params.scenario = scenario;
    params.rate_hz = rate_hz;
    maghead::sim::Simulator sim(params);
    maghead::sim::DeviceParams device_params;
    device_params.power_up_in_measurement = true;
    maghead::sim::EmulatedDevice device(params, device_params);
    maghead::sim::Frame frame;
    std::size_t samples = 0, bytes = 0;
    const auto start = std::chrono::steady_clock::now();
    while (sim.next(frame)) {
        bytes += body(device, frame);
        ++samples;
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf(
        "%-34s %-12s %3d Hz: %8zu samples (%6.0f s simulated) in %6.3f s = %5.2f us/sample, %.0fx real time, "
        "%zu bytes\n",
        what, std::string(maghead::sim::scenarioName(scenario)).c_str(), rate_hz, samples, sim.duration_s(),
        seconds, 1e6 * seconds / static_cast<double>(samples), sim.duration_s() / seconds, bytes);
}

}  // namespace

int main() {
    using maghead::sim::Scenario;
    auto model_only = [](maghead::sim::EmulatedDevice&, const maghead::sim::Frame&) -> std::size_t {
        return 0;
    };
    auto with_device = [](maghead::sim::EmulatedDevice& device, const maghead::sim::Frame& frame) {
        device.onSample(frame);
        const std::size_t n = device.output().size();
        device.clearOutput();
        return n;
    };
    for (Scenario scenario : {Scenario::calibration, Scenario::vehicle, Scenario::two_imu}) {
        measure("model", scenario, 100, model_only);
        measure("model + device (MTData2 encode)", scenario, 100, with_device);
    }
    measure("model + device (MTData2 encode)", Scenario::vehicle, 400, with_device);
    return 0;
}
