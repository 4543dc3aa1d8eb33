#include "input.hpp"

#include <charconv>
#include <cmath>
#include <limits>
#include <optional>
#include <span>

#include "csv.hpp"
#include "tool_options.hpp"
#include "user_file.hpp"
#include "xbus/framer.hpp"
#include "xbus/imu_sample.hpp"
#include "xbus/messages.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/sample_stream.hpp"

namespace maghead::offline {

InputRecording readCsv(const std::string& path) {
    if (const std::string problem = settings::checkUserFile(path); !problem.empty())
        throw UsageError("cannot read the CSV file " + problem);
    InputRecording rec;
    static constexpr const char* kNeeded[] = {"t_s",   "gyr_x", "gyr_y", "gyr_z", "acc_x",
                                              "acc_y", "acc_z", "mag_x", "mag_y", "mag_z"};
    std::size_t column[10] = {};
    // Optional: the GNSS velocity (m/s, north and east of true north; nan between fixes).
    std::optional<std::size_t> vel_n_column, vel_e_column;
    const auto header = [&](const tools::CsvFields& fields) -> std::string {
        vel_n_column = tools::columnIndex(fields, "vel_n");
        vel_e_column = tools::columnIndex(fields, "vel_e");
        if (vel_n_column.has_value() != vel_e_column.has_value())
            return std::string("the header has ") +
                   (vel_n_column ? "vel_n without vel_e" : "vel_e without vel_n") +
                   " (the GNSS velocity needs both)";
        std::string missing;
        for (int k = 0; k < 10; ++k) {
            const std::optional<std::size_t> index = tools::columnIndex(fields, kNeeded[k]);
            if (index)
                column[k] = *index;
            else
                missing += std::string(missing.empty() ? "" : ",") + kNeeded[k];
        }
        if (missing.empty()) return {};
        return "the header lacks column(s) " + missing +
               " (needs t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z)";
    };
    const auto row = [&](const tools::CsvFields& fields) -> std::string {
        double v[10];
        for (int k = 0; k < 10; ++k) {
            const std::string_view field = fields[column[k]];
            const std::optional<double> value =
                field.empty() ? std::numeric_limits<double>::quiet_NaN() : tools::parseNumberOrNan(field);
            if (!value) return std::string(kNeeded[k]) + " is not a number ('" + std::string(field) + "')";
            v[k] = *value;
        }
        if (!std::isfinite(v[0])) return "t_s is missing";
        ImuSample s;
        s.device_time_us = std::llround(v[0] * 1e6);
        if (!rec.samples.empty() && s.device_time_us < rec.samples.back().device_time_us)
            return "t_s goes backwards";
        s.gyr = {v[1], v[2], v[3]};
        s.acc = {v[4], v[5], v[6]};
        s.mag = {v[7], v[8], v[9]};
        s.has_gyr = s.gyr.allFinite();
        s.has_acc = s.acc.allFinite();
        s.has_mag = s.mag.allFinite();
        if (vel_n_column) {
            double velocity[2];
            const std::size_t columns[2] = {*vel_n_column, *vel_e_column};
            for (int k = 0; k < 2; ++k) {
                const std::string_view field = fields[columns[k]];
                const std::optional<double> value =
                    field.empty() ? std::numeric_limits<double>::quiet_NaN() : tools::parseNumberOrNan(field);
                if (!value)
                    return std::string(k == 0 ? "vel_n" : "vel_e") + " is not a number ('" +
                           std::string(field) + "')";
                velocity[k] = *value;
            }
            s.gnss_velocity_ne = {velocity[0], velocity[1]};
            s.has_gnss_velocity = s.gnss_velocity_ne.allFinite();
        }
        rec.samples.push_back(s);
        rec.t_s.push_back(v[0]);
        return {};
    };
    const auto finish = [&]() -> std::string { return rec.samples.empty() ? "no samples" : ""; };
    if (const std::string problem = tools::readCsvLines(path, "CSV file", header, row, finish);
        !problem.empty())
        throw UsageError(problem);
    rec.description = std::to_string(rec.samples.size()) + " samples from " + path;
    return rec;
}

InputRecording readXbus(const std::string& path) {
    constexpr std::size_t kMaxCaptureBytes = std::size_t{1} << 30;  // hours of data at 400 Hz
    const settings::UserFile capture = settings::readUserFile(path, kMaxCaptureBytes);
    if (!capture.error.empty()) throw UsageError("cannot read the Xbus capture " + capture.error);
    const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(capture.text.data()),
                                              capture.text.size());
    InputRecording rec;
    xbus::Framer framer;
    xbus::SampleStream stream;  // the daemon's own policy from message to sample
    auto on_frame = [&](const xbus::Frame& frame) {
        if (frame.mid == xbus::mid::kDeviceId && !rec.device_id)
            rec.device_id = xbus::decodeDeviceId(frame.payload);
        if (frame.mid != xbus::mid::kMtData2) return;
        const xbus::StreamSample* sample = stream.onMtData2(frame.payload, std::nullopt);
        if (sample == nullptr) return;
        if (sample->position && !rec.latitude_deg) {
            rec.latitude_deg = (*sample->position)[0];
            rec.longitude_deg = (*sample->position)[1];
        }
        rec.samples.push_back(sample->imu);
        rec.t_s.push_back(static_cast<double>(sample->imu.device_time_us) * 1e-6);
    };
    framer.feed(bytes, on_frame);
    framer.finish(on_frame);
    if (rec.samples.empty()) {
        throw UsageError(path + ": no MTData2 message with inertial data and SampleTimeFine" +
                         std::string(stream.counters().without_time > 0
                                         ? " (inertial messages lack SampleTimeFine)"
                                         : "") +
                         " in " + std::to_string(bytes.size()) + " bytes");
    }
    rec.description = std::to_string(rec.samples.size()) + " samples from " + path + " (" +
                      std::to_string(framer.stats().frames) + " frames, " +
                      std::to_string(framer.stats().checksum_errors) + " checksum errors, " +
                      std::to_string(stream.counters().lost) + " lost, " +
                      std::to_string(stream.counters().discontinuities) + " discontinuities)";
    return rec;
}

}  // namespace maghead::offline
