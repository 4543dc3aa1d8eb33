#pragma once
// maghead-offline's inputs: the interchange CSV (by column names) and Xbus captures.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/imu_sample.hpp"

namespace maghead::offline {

struct InputRecording {
    std::vector<ImuSample> samples;                     ///< one per output row
    std::vector<double> t_s;                            ///< the time written out for each sample
    std::optional<double> latitude_deg, longitude_deg;  ///< the first GNSS position seen (Xbus)
    std::optional<std::uint64_t> device_id;             ///< from a DeviceId reply in the capture
    std::string description;                            ///< for messages ("12000 samples from X")
};

/// The CSV interchange format: a header line naming the columns (any order, extra columns
/// ignored), lines starting with '#' are comments. Needs t_s, gyr_x..z, acc_x..z, mag_x..z;
/// "nan" marks a missing reading. Optional: vel_n, vel_e, the GNSS velocity (m/s, north and east
/// of true north, "nan" between fixes). Throws UsageError with the line number on bad input.
InputRecording readCsv(const std::string& path);

/// An Xbus byte stream (as captured from the serial port): every MTData2 message carrying
/// acceleration, rate of turn or magnetic field is one sample, timed by SampleTimeFine.
InputRecording readXbus(const std::string& path);

}  // namespace maghead::offline
