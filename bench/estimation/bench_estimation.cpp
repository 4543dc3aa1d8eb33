// Cost per sample of each estimation stage, and heap allocations per sample (goal: zero),
// on a simulated drive with calibration (core/sim, seed 1). Prints figures; never fails on speed.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <vector>

#include "estimation/estimator.hpp"
#include "estimation/hard_iron_filter.hpp"
#include "estimation/heading_filter.hpp"
#include "estimation/static_detector.hpp"
#include "estimation/vehicle_calibration.hpp"
#include "sim/simulator.hpp"
#include "support/allocation_counter.hpp"

using namespace maghead;
using namespace maghead::estimation;

namespace {

struct Recorded {
    std::vector<ImuSample> samples;
    std::vector<char> at_rest;
};

template <typename Body>
void measure(const char* name, std::size_t count, Body&& body) {
    const long allocations_before = static_cast<long>(maghead::bench::heapAllocations());
    const auto start = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < count; ++i) body(i);
    const auto stop = std::chrono::steady_clock::now();
    const long allocations = static_cast<long>(maghead::bench::heapAllocations()) - allocations_before;
    const double ns =
        std::chrono::duration<double, std::nano>(stop - start).count() / static_cast<double>(count);
    std::printf("%-44s %9.1f ns/sample  %.4f allocations/sample (%ld over %zu samples)\n", name, ns,
                static_cast<double>(allocations) / static_cast<double>(count), allocations, count);
}

}  // namespace

int main() {
    sim::SimParams params;
    params.scenario = sim::Scenario::vehicle;
    params.vehicle.with_calibration = true;
    sim::Simulator simulator(params);
    Recorded rec;
    rec.samples.reserve(static_cast<std::size_t>(simulator.sampleCount()));
    rec.at_rest.reserve(static_cast<std::size_t>(simulator.sampleCount()));
    sim::Frame frame;
    while (simulator.next(frame)) {
        rec.samples.push_back(frame.imu[0].sample);
        rec.at_rest.push_back(frame.truth.is_static ? 1 : 0);
    }
    const std::size_t n = rec.samples.size();
    std::printf("estimation benchmark: %zu samples of a simulated drive with calibration (100 Hz)\n", n);

    volatile double sink = 0.0;
    {
        StaticDetector detector;
        measure("static detector", n, [&](std::size_t i) {
            sink = sink + (detector.update(rec.samples[i].acc, rec.samples[i].gyr, 0.01) ? 1.0 : 0.0);
        });
    }
    {
        HardIronFilter filter;
        measure("stage 1 (hard iron, 15 states), all samples", n,
                [&](std::size_t i) { filter.update(rec.samples[i], rec.at_rest[i] != 0); });
        sink = sink + filter.hardIron().x();
        HardIronFilter moving;
        moving.update(rec.samples[0], true);
        measure("stage 1, propagation only (moving)", n,
                [&](std::size_t i) { moving.update(rec.samples[i], false); });
        HardIronFilter still;
        measure("stage 1, every sample at rest (3 updates)", n,
                [&](std::size_t i) { still.update(rec.samples[i], true); });
        sink = sink + moving.hardIron().x() + still.hardIron().x();
    }
    {
        HeadingFilterParams p;
        p.gate_nis = false;
        HeadingFilter filter(p);
        HeadingReference reference;
        reference.intensity = simulator.earthFieldNed().norm();
        reference.inclination = simulator.earthField_nT().inclination_rad;
        filter.setReference(reference);
        measure("stage 2 (heading filter), truth rest flags", n,
                [&](std::size_t i) { filter.update(rec.samples[i], rec.at_rest[i] != 0); });
        HeadingFilter moving(p);
        moving.setReference(reference);
        measure("stage 2, moving (mag + level)", n,
                [&](std::size_t i) { moving.update(rec.samples[i], false); });
        HeadingFilter still(p);
        still.setReference(reference);
        measure("stage 2, at rest (zero rate + accel + mag)", n,
                [&](std::size_t i) { still.update(rec.samples[i], true); });
        sink = sink + filter.headingMagnetic() + moving.headingMagnetic() + still.headingMagnetic();
    }
    {
        EstimatorParams p;
        p.calibrate_first = true;
        p.reference.declination = simulator.earthField_nT().declination_rad;
        Estimator estimator(p);
        measure("whole chain (Estimator: detector+stage1+stage2)", n,
                [&](std::size_t i) { sink = sink + estimator.update(rec.samples[i]).heading_true; });
    }
    {
        // maghead-offline --mode free's path: detector, online hard iron, stage 2, the output.
        EstimatorParams p;
        p.heading.mode = MotionMode::kFree;
        p.reference.declination = simulator.earthField_nT().declination_rad;
        Estimator estimator(p);
        measure("whole chain, free mode (detector+online HI+stage2)", n,
                [&](std::size_t i) { sink = sink + estimator.update(rec.samples[i]).heading_true; });
    }
    {
        // The in-vehicle calibration on a car-park drive with the car's iron (seed 1), the solve
        // included (it runs on the sample that completes the coverage), then stage 2 with its result.
        sim::SimParams car;
        car.scenario = sim::Scenario::car_park;
        car.car_iron.enabled = true;
        sim::Simulator car_sim(car);
        std::vector<ImuSample> drive;
        drive.reserve(static_cast<std::size_t>(car_sim.sampleCount()));
        while (car_sim.next(frame)) drive.push_back(frame.imu[0].sample);
        Calibration sensor;
        sensor.valid = true;
        sensor.hard_iron = car.imu[0].hard_iron_nT / car.mag_unit_nT;
        sensor.field_intensity = car_sim.earthFieldNed().norm();
        sensor.field_inclination = car_sim.earthField_nT().inclination_rad;
        const Mat3 mounting = EstimatorParams{}.heading.mounting;
        const VehicleReference reference{sensor.field_intensity, sensor.field_inclination};
        std::size_t needed = 0;  // the samples until done, from a first run
        {
            VehicleCalibration first;
            first.start(sensor, mounting, reference);
            while (needed < drive.size() && first.progress().step == VehicleCalibrationStep::kCollecting)
                first.update(drive[needed++]);
        }
        VehicleCalibration calibration;
        calibration.start(sensor, mounting, reference);
        measure("vehicle calibration until done (solve included)", needed,
                [&](std::size_t i) { calibration.update(drive[i]); });
        std::printf("  (%s after %zu samples)\n", toString(calibration.progress().step), needed);
        EstimatorParams p;
        p.reference.declination = car_sim.earthField_nT().declination_rad;
        Estimator estimator(p);
        estimator.setCalibration(calibration.result());
        measure("whole chain with the vehicle correction", drive.size(),
                [&](std::size_t i) { sink = sink + estimator.update(drive[i]).heading_true; });
    }
    return sink == 12345.0 ? 1 : 0;
}
