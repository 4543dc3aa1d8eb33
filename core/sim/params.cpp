#include "sim/params.hpp"

#include <stdexcept>
#include <string>

namespace maghead::sim {

std::string_view scenarioName(Scenario scenario) {
    switch (scenario) {
        case Scenario::calibration:
            return "calibration";
        case Scenario::vehicle:
            return "vehicle";
        case Scenario::parked:
            return "parked";
        case Scenario::two_imu:
            return "two-imu";
        case Scenario::car_park:
            return "car-park";
    }
    return "unknown";
}

Scenario parseScenario(std::string_view name) {
    for (Scenario scenario :
         {Scenario::calibration, Scenario::vehicle, Scenario::parked, Scenario::two_imu, Scenario::car_park})
        if (name == scenarioName(scenario)) return scenario;
    throw std::invalid_argument("unknown scenario '" + std::string(name) +
                                "' (expected calibration, vehicle, parked, two-imu or car-park)");
}

ImuErrorParams ImuErrorParams::ideal() {
    ImuErrorParams ideal;
    ideal.gyro_noise_density = 0.0;
    ideal.gyro_bias_instability = 0.0;
    ideal.gyro_initial_bias = Eigen::Vector3d::Zero();
    ideal.accel_noise_density = 0.0;
    ideal.accel_bias_instability = 0.0;
    ideal.accel_initial_bias = Eigen::Vector3d::Zero();
    ideal.mag_noise_nT = 0.0;
    ideal.hard_iron_nT = Eigen::Vector3d::Zero();
    ideal.soft_iron = Eigen::Matrix3d::Identity();
    return ideal;
}

ImuErrorParams ImuErrorParams::secondImuDefaults() {
    ImuErrorParams second;
    second.hard_iron_nT = Eigen::Vector3d(-22000.0, 16000.0, 12000.0);
    return second;
}

}  // namespace maghead::sim
