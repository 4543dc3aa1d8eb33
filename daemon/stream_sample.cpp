#include "stream_sample.hpp"

#include "maghead/imu_sample_t.hpp"

namespace maghead::daemon {
namespace {

std::int8_t lcmFrame(xbus::CoordinateFrame frame) {
    switch (frame) {
        case xbus::CoordinateFrame::Enu:
            return maghead::imu_sample_t::FRAME_ENU;
        case xbus::CoordinateFrame::Ned:
            return maghead::imu_sample_t::FRAME_NED;
        case xbus::CoordinateFrame::Nwu:
            return maghead::imu_sample_t::FRAME_NWU;
    }
    return maghead::imu_sample_t::FRAME_ENU;
}

}  // namespace

xbus::SampleStreamOptions streamOptions(const settings::Config& config) {
    xbus::SampleStreamOptions options;
    if (config.device.configure_output && config.device.sample_rate_hz > 0)
        options.nominal_period_us = 1'000'000 / config.device.sample_rate_hz;
    return options;
}

QueuedSample toQueuedSample(const xbus::StreamSample& streamed, std::int64_t arrival_utime,
                            long long arrival_steady_ns) {
    QueuedSample sample;
    sample.imu = streamed.imu;
    sample.arrival_utime = arrival_utime;
    sample.host_utime = arrival_utime;  // the daemon's clock model replaces it with the sample's time
    sample.arrival_steady_ns = arrival_steady_ns;
    sample.has_device_time = !streamed.time_from_counter;
    sample.lost_samples = streamed.lost_before;
    if (streamed.packet_counter) sample.packet_counter = *streamed.packet_counter;
    if (streamed.status_word) {
        sample.has_status = true;
        sample.status_word = *streamed.status_word;
    }
    if (streamed.quaternion) {
        sample.has_orientation = true;
        for (std::size_t i = 0; i < 4; ++i) sample.device_q[i] = (*streamed.quaternion)[i];
        sample.device_frame = lcmFrame(streamed.quaternion->frame);
    }
    if (streamed.position) {
        sample.has_position = true;
        sample.latitude_deg = (*streamed.position)[0];
        sample.longitude_deg = (*streamed.position)[1];
    }
    return sample;
}

}  // namespace maghead::daemon
