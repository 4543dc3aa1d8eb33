#include "input.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <span>
#include <sstream>

#include "tool_options.hpp"
#include "user_file.hpp"
#include "xbus/framer.hpp"
#include "xbus/imu_sample.hpp"
#include "xbus/messages.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/sample_stream.hpp"

namespace maghead::offline {

namespace {

std::vector<std::string> splitCsv(const std::string& line) {
    std::vector<std::string> fields;
    std::string field;
    std::istringstream stream(line);
    while (std::getline(stream, field, ',')) {
        while (!field.empty() && (field.back() == '\r' || field.back() == ' ')) field.pop_back();
        while (!field.empty() && field.front() == ' ') field.erase(field.begin());
        fields.push_back(field);
    }
    if (!line.empty() && line.back() == ',') fields.emplace_back();
    return fields;
}

double parseNumber(const std::string& text, bool& ok) {
    if (text == "nan" || text == "NaN" || text == "NAN" || text.empty()) return std::nan("");
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    ok = end != text.c_str() && *end == '\0';
    return value;
}

}  // namespace

InputRecording readCsv(const std::string& path) {
    if (const std::string problem = settings::checkUserFile(path); !problem.empty())
        throw UsageError("cannot read the CSV file " + problem);
    std::ifstream file(path);
    if (!file) throw UsageError("cannot read CSV file " + path);
    InputRecording rec;
    static const char* kNeeded[] = {"t_s",   "gyr_x", "gyr_y", "gyr_z", "acc_x",
                                    "acc_y", "acc_z", "mag_x", "mag_y", "mag_z"};
    int column[10];
    bool have_header = false;
    std::size_t width = 0;
    std::string line;
    long line_number = 0;
    while (std::getline(file, line)) {
        ++line_number;
        if (line.empty() || line[0] == '#' || line == "\r") continue;
        const std::vector<std::string> fields = splitCsv(line);
        if (!have_header) {
            std::map<std::string, int> index;
            for (std::size_t i = 0; i < fields.size(); ++i) index[fields[i]] = static_cast<int>(i);
            std::string missing;
            for (int k = 0; k < 10; ++k) {
                const auto it = index.find(kNeeded[k]);
                if (it == index.end())
                    missing += std::string(missing.empty() ? "" : ",") + kNeeded[k];
                else
                    column[k] = it->second;
            }
            if (!missing.empty())
                throw UsageError(path + ": the header lacks column(s) " + missing +
                                 " (needs t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z)");
            have_header = true;
            width = fields.size();
            continue;
        }
        if (fields.size() != width)
            throw UsageError(path + ":" + std::to_string(line_number) + ": " + std::to_string(fields.size()) +
                             " fields, the header has " + std::to_string(width));
        double v[10];
        for (int k = 0; k < 10; ++k) {
            bool ok = true;
            v[k] = parseNumber(fields[static_cast<std::size_t>(column[k])], ok);
            if (!ok)
                throw UsageError(path + ":" + std::to_string(line_number) + ": " + kNeeded[k] +
                                 " is not a number ('" + fields[static_cast<std::size_t>(column[k])] + "')");
        }
        if (!std::isfinite(v[0]))
            throw UsageError(path + ":" + std::to_string(line_number) + ": t_s is missing");
        ImuSample s;
        s.device_time_us = std::llround(v[0] * 1e6);
        if (!rec.samples.empty() && s.device_time_us < rec.samples.back().device_time_us)
            throw UsageError(path + ":" + std::to_string(line_number) + ": t_s goes backwards");
        s.gyr = {v[1], v[2], v[3]};
        s.acc = {v[4], v[5], v[6]};
        s.mag = {v[7], v[8], v[9]};
        s.has_gyr = s.gyr.allFinite();
        s.has_acc = s.acc.allFinite();
        s.has_mag = s.mag.allFinite();
        rec.samples.push_back(s);
        rec.t_s.push_back(v[0]);
    }
    if (!have_header) throw UsageError(path + ": no header line (is it the interchange CSV?)");
    if (rec.samples.empty()) throw UsageError(path + ": no samples");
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
