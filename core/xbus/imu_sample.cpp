#include "xbus/imu_sample.hpp"

namespace maghead::xbus {

namespace {
Eigen::Vector3d vector(const Reals<3>& reals) {
    return {reals[0], reals[1], reals[2]};
}
}  // namespace

Eigen::Vector2d velocityNorthEast(const Reals<3>& velocity) {
    switch (velocity.frame) {
        case CoordinateFrame::Ned:
            return {velocity[0], velocity[1]};
        case CoordinateFrame::Nwu:
            return {velocity[0], -velocity[1]};
        case CoordinateFrame::Enu:
            break;
    }
    return {velocity[1], velocity[0]};
}

std::optional<ImuSample> toImuSample(const MtData2& message, std::int64_t device_time_us) {
    ImuSample sample;
    sample.device_time_us = device_time_us;
    if (const auto& acc = message.acceleration ? message.acceleration : message.acceleration_hr) {
        sample.acc = vector(*acc);
        sample.has_acc = true;
    }
    if (const auto& gyr = message.rate_of_turn ? message.rate_of_turn : message.rate_of_turn_hr) {
        sample.gyr = vector(*gyr);
        sample.has_gyr = true;
    }
    if (message.magnetic_field) {
        sample.mag = vector(*message.magnetic_field);
        sample.has_mag = true;
    }
    if (!sample.has_acc && !sample.has_gyr && !sample.has_mag) return std::nullopt;
    return sample;
}

}  // namespace maghead::xbus
