#pragma once
// The BROAD recordings of data/broad (real IMU data with an optical reference; format and
// provenance in data/README.md), read for the tests: one row per sample, mag in uT.
#include <catch2/catch.hpp>
#include <cmath>
#include <string>
#include <vector>

#include "column_file.hpp"
#include "common/imu_sample.hpp"
#include "estimation/rotation.hpp"

namespace maghead::test {

inline const std::string kBroadDir = std::string(MAGHEAD_DATA_DIR) + "/broad/";

/// The column file of a trial, e.g. "05_undisturbed_slow_rotation_with_breaks_B".
inline std::string broadPath(const std::string& trial) {
    return kBroadDir + trial + ".cols.xz";
}

struct BroadRow {
    double t = 0.0;
    ImuSample sample;
    estimation::Quat q_ref = estimation::Quat::Identity();  // sensor to ENU
    bool ref_valid = false;
    bool moving = false;  // the samples BROAD scores
};

inline std::vector<BroadRow> readBroad(const std::string& trial) {
    const ColumnFile file = readColumnFile(broadPath(trial));
    const char* names[] = {"t_s",   "gyr_x", "gyr_y",  "gyr_z",  "acc_x",  "acc_y",  "acc_z", "mag_x",
                           "mag_y", "mag_z", "ref_qw", "ref_qx", "ref_qy", "ref_qz", "moving"};
    std::vector<const std::vector<double>*> c;
    for (const char* name : names) c.push_back(&file.column(name));
    std::vector<BroadRow> rows(file.rows());
    for (std::size_t i = 0; i < rows.size(); ++i) {
        auto v = [&](int k) { return (*c[static_cast<std::size_t>(k)])[i]; };
        BroadRow& r = rows[i];
        r.t = v(0);
        r.sample.device_time_us = static_cast<std::int64_t>(std::llround(v(0) * 1e6));
        r.sample.gyr = estimation::Vec3(v(1), v(2), v(3));
        r.sample.acc = estimation::Vec3(v(4), v(5), v(6));
        r.sample.mag = estimation::Vec3(v(7), v(8), v(9));
        r.sample.has_acc = r.sample.has_gyr = r.sample.has_mag = true;
        r.ref_valid =
            std::isfinite(v(10)) && std::isfinite(v(11)) && std::isfinite(v(12)) && std::isfinite(v(13));
        if (r.ref_valid) r.q_ref = estimation::Quat(v(10), v(11), v(12), v(13)).normalized();
        r.moving = v(14) == 1.0;
    }
    REQUIRE(!rows.empty());
    return rows;
}

}  // namespace maghead::test
