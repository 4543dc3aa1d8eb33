#pragma once
// The BROAD recordings of ../shared/data/broad (real IMU data with an optical reference; format
// in ../shared/data/README.md), read for the tests: one row per sample, mag in uT.
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "common/imu_sample.hpp"
#include "estimation/rotation.hpp"

namespace maghead::test {

inline const std::string kBroadDir = std::string(MAGHEAD_SHARED_DIR) + "/data/broad/";

struct BroadRow {
    double t = 0.0;
    ImuSample sample;
    estimation::Quat q_ref = estimation::Quat::Identity();  // sensor to ENU
    bool ref_valid = false;
    bool moving = false;  // the samples BROAD scores
};

inline std::vector<BroadRow> readBroad(const std::string& name) {
    std::ifstream in(kBroadDir + name);
    REQUIRE(in.good());
    std::vector<BroadRow> rows;
    std::string line, cell;
    double v[15];
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#' || line[0] == 't') continue;
        std::stringstream ss(line);
        int n = 0;
        while (n < 15 && std::getline(ss, cell, ','))
            v[n++] = cell == "nan" ? std::numeric_limits<double>::quiet_NaN() : std::stod(cell);
        REQUIRE(n == 15);
        BroadRow r;
        r.t = v[0];
        r.sample.device_time_us = static_cast<std::int64_t>(std::llround(v[0] * 1e6));
        r.sample.gyr = estimation::Vec3(v[1], v[2], v[3]);
        r.sample.acc = estimation::Vec3(v[4], v[5], v[6]);
        r.sample.mag = estimation::Vec3(v[7], v[8], v[9]);
        r.sample.has_acc = r.sample.has_gyr = r.sample.has_mag = true;
        r.ref_valid =
            std::isfinite(v[10]) && std::isfinite(v[11]) && std::isfinite(v[12]) && std::isfinite(v[13]);
        if (r.ref_valid) r.q_ref = estimation::Quat(v[10], v[11], v[12], v[13]).normalized();
        r.moving = v[14] == 1.0;
        rows.push_back(r);
    }
    return rows;
}

}  // namespace maghead::test
