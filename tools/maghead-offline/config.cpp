#include "config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <map>

#include "common/angles.hpp"

namespace maghead::offline {

MagUnit parseMagUnit(const std::string& text) {
    if (text == "uT") return MagUnit::kMicroTesla;
    if (text == "nT") return MagUnit::kNanoTesla;
    if (text == "au") return MagUnit::kArbitrary;
    throw UsageError("--mag-unit must be uT, nT or au (got '" + text + "')");
}

std::optional<double> nanoTeslaPerUnit(MagUnit unit) {
    switch (unit) {
        case MagUnit::kMicroTesla:
            return 1000.0;
        case MagUnit::kNanoTesla:
            return 1.0;
        case MagUnit::kArbitrary:
            return std::nullopt;
    }
    return std::nullopt;
}

namespace {

using Setter = std::function<void(const YAML::Node&, const std::string& key)>;

double number(const YAML::Node& node, const std::string& key) {
    try {
        const double value = node.as<double>();
        if (!std::isfinite(value)) throw UsageError("config: " + key + " must be finite");
        return value;
    } catch (const YAML::Exception&) {
        throw UsageError("config: " + key + " must be a number");
    }
}
double positive(const YAML::Node& node, const std::string& key) {
    const double value = number(node, key);
    if (!(value > 0.0)) throw UsageError("config: " + key + " must be > 0");
    return value;
}
bool boolean(const YAML::Node& node, const std::string& key) {
    try {
        return node.as<bool>();
    } catch (const YAML::Exception&) {
        throw UsageError("config: " + key + " must be true or false");
    }
}

Setter num(double& field) {
    return [&field](const YAML::Node& n, const std::string& k) { field = number(n, k); };
}
Setter pos(double& field) {
    return [&field](const YAML::Node& n, const std::string& k) { field = positive(n, k); };
}
Setter deg(double& field_rad) {
    return [&field_rad](const YAML::Node& n, const std::string& k) { field_rad = degToRad(number(n, k)); };
}
Setter flag(bool& field) {
    return [&field](const YAML::Node& n, const std::string& k) { field = boolean(n, k); };
}
Setter opt(std::optional<double>& field) {
    return [&field](const YAML::Node& n, const std::string& k) { field = number(n, k); };
}

void applySection(const YAML::Node& section, const std::string& name,
                  const std::map<std::string, Setter>& setters) {
    if (!section.IsMap()) throw UsageError("config: " + name + " must be a map");
    for (const auto& item : section) {
        const std::string key = item.first.as<std::string>();
        const auto it = setters.find(key);
        if (it == setters.end()) throw UsageError("config: unknown key " + name + "." + key);
        it->second(item.second, name + "." + key);
    }
}

}  // namespace

void loadConfigFile(const std::string& path, ToolConfig& config) {
    YAML::Node root;
    try {
        root = YAML::LoadFile(path);
    } catch (const YAML::BadFile&) {
        throw UsageError("cannot read config file " + path);
    } catch (const YAML::Exception& error) {
        throw UsageError("config file " + path + ": " + error.what());
    }
    if (root.IsNull()) return;
    if (!root.IsMap()) throw UsageError("config file " + path + ": the top level must be a map");

    auto& e = config.estimator;
    auto& d = e.detector;
    auto& p = e.procedure;
    auto& s1 = e.stage1;
    auto& s2 = e.stage2;
    auto& r = config.reference;
    for (const auto& item : root) {
        const std::string key = item.first.as<std::string>();
        const YAML::Node& value = item.second;
        if (key == "mode") {
            const std::string mode = value.as<std::string>();
            if (mode == "vehicle")
                s2.mode = estimation::MotionMode::kVehicle;
            else if (mode == "free")
                s2.mode = estimation::MotionMode::kFree;
            else
                throw UsageError("config: mode must be vehicle or free (got '" + mode + "')");
        } else if (key == "mag_unit") {
            config.mag_unit = parseMagUnit(value.as<std::string>());
        } else if (key == "mounting") {
            if (!value.IsSequence() || value.size() != 9)
                throw UsageError("config: mounting must be 9 numbers (R_bs, row by row)");
            estimation::Mat3 m;
            for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = number(value[i], "mounting");
            if ((m * m.transpose() - estimation::Mat3::Identity()).norm() > 1e-6 || m.determinant() < 0.0)
                throw UsageError("config: mounting must be a rotation matrix");
            s2.mounting = m;
        } else if (key == "reference") {
            std::map<std::string, Setter> setters{
                {"declination_deg", opt(r.declination_deg)},
                {"inclination_deg", opt(r.inclination_deg)},
                {"field_intensity", opt(r.field_intensity)},
                {"latitude_deg", opt(r.latitude_deg)},
                {"longitude_deg", opt(r.longitude_deg)},
                {"date", [&r](const YAML::Node& n, const std::string&) { r.date = n.as<std::string>(); }},
                {"learn_rest_s", pos(e.reference.learn_rest_s)},
            };
            applySection(value, key, setters);
        } else if (key == "detector") {
            std::map<std::string, Setter> setters{
                {"window_samples",
                 [&d](const YAML::Node& n, const std::string& k) {
                     const double v = positive(n, k);
                     if (v < 2 || v > estimation::StaticDetector::kMaxWindow)
                         throw UsageError("config: " + k + " must be 2 to 256");
                     d.window_samples = static_cast<int>(v);
                 }},
                {"acc_noise_std", pos(d.acc_noise_std)},
                {"gyr_noise_std", pos(d.gyr_noise_std)},
                {"threshold", pos(d.threshold)},
                {"gravity", pos(d.gravity)},
                {"gravity_tolerance", pos(d.gravity_tolerance)},
                {"enter_static_s", num(d.enter_static_s)},
                {"leave_static_s", num(d.leave_static_s)},
                {"max_mean_rate", pos(d.max_mean_rate)},
                {"max_acc_drift", num(d.max_acc_drift)},
            };
            applySection(value, key, setters);
        } else if (key == "calibration") {
            std::map<std::string, Setter> setters{
                {"hold_s", pos(p.hold_s)},
                {"max_interruption_s", num(p.max_interruption_s)},
                {"min_poses", [&p](const YAML::Node& n,
                                   const std::string& k) { p.min_poses = static_cast<int>(positive(n, k)); }},
                {"timeout_s", pos(p.timeout_s)},
                {"good_enough_rel", pos(p.good_enough_rel)},
                {"max_hard_iron_rel", pos(p.max_hard_iron_rel)},
                {"max_acc_bias", pos(p.max_acc_bias)},
                {"max_gyr_bias", pos(p.max_gyr_bias)},
                {"gyr_noise_density", pos(s1.gyr_noise_density)},
                {"acc_rest_std", pos(s1.acc_rest_std)},
                {"gyr_rest_std", pos(s1.gyr_rest_std)},
                {"mag_noise_rel", pos(s1.mag_noise_rel)},
            };
            applySection(value, key, setters);
        } else if (key == "heading") {
            std::map<std::string, Setter> setters{
                {"gyr_noise_density", pos(s2.gyr_noise_density)},
                {"gyr_bias_walk", pos(s2.gyr_bias_walk)},
                {"gyr_rest_std", pos(s2.gyr_rest_std)},
                {"acc_rest_std", pos(s2.acc_rest_std)},
                {"mag_noise_rel", pos(s2.mag_noise_rel)},
                {"level_std_deg", deg(s2.level_std)},
                {"free_acc_std", pos(s2.free_acc_std)},
                {"free_acc_norm_tolerance", pos(s2.free_acc_norm_tolerance)},
                {"free_max_rate", pos(s2.free_max_rate)},
                {"gate_norm", flag(s2.gate_norm)},
                {"gate_norm_rel", pos(s2.gate_norm_rel)},
                {"gate_dip", flag(s2.gate_dip)},
                {"gate_dip_deg", deg(s2.gate_dip_rad)},
                {"gate_nis", flag(s2.gate_nis)},
                {"gate_nis_threshold", pos(s2.gate_nis_threshold)},
                {"nis_lockout_s", num(s2.nis_lockout_s)},
            };
            applySection(value, key, setters);
        } else {
            throw UsageError("config: unknown key " + key);
        }
    }
    s1.gravity = d.gravity;
    s2.gravity = d.gravity;
}

namespace {
estimation::Vec3 vector3(const YAML::Node& node, const std::string& key, const std::string& path) {
    if (!node[key] || !node[key].IsSequence() || node[key].size() != 3)
        throw UsageError("calibration file " + path + ": " + key + " must be 3 numbers");
    estimation::Vec3 v;
    for (int i = 0; i < 3; ++i) v[i] = number(node[key][i], key);
    return v;
}
}  // namespace

estimation::Calibration loadCalibrationFile(const std::string& path) {
    YAML::Node root;
    try {
        root = YAML::LoadFile(path);
    } catch (const YAML::BadFile&) {
        throw UsageError("cannot read calibration file " + path);
    } catch (const YAML::Exception& error) {
        throw UsageError("calibration file " + path + ": " + error.what());
    }
    if (!root.IsMap()) throw UsageError("calibration file " + path + ": not a map");
    estimation::Calibration c;
    c.hard_iron = vector3(root, "hard_iron", path);
    c.gyr_bias = vector3(root, "gyr_bias", path);
    c.acc_bias = vector3(root, "acc_bias", path);
    if (root["hard_iron_std"]) c.hard_iron_std = vector3(root, "hard_iron_std", path);
    if (!root["field_intensity"] || !root["field_inclination_deg"])
        throw UsageError("calibration file " + path +
                         ": field_intensity and field_inclination_deg are required");
    c.field_intensity = positive(root["field_intensity"], "field_intensity");
    c.field_inclination = degToRad(number(root["field_inclination_deg"], "field_inclination_deg"));
    c.valid = true;
    return c;
}

void saveCalibrationFile(const std::string& path, const estimation::Calibration& c) {
    YAML::Emitter out;
    auto seq = [&out](const estimation::Vec3& v) {
        out << YAML::Flow << YAML::BeginSeq << v.x() << v.y() << v.z() << YAML::EndSeq;
    };
    out << YAML::Comment("maghead calibration: sensor frame, corrections to subtract from raw data");
    out << YAML::BeginMap;
    out << YAML::Key << "hard_iron" << YAML::Value;
    seq(c.hard_iron);
    out << YAML::Key << "hard_iron_std" << YAML::Value;
    seq(c.hard_iron_std);
    out << YAML::Key << "gyr_bias" << YAML::Value;
    seq(c.gyr_bias);
    out << YAML::Key << "acc_bias" << YAML::Value;
    seq(c.acc_bias);
    out << YAML::Key << "field_intensity" << YAML::Value << c.field_intensity;
    out << YAML::Key << "field_inclination_deg" << YAML::Value << radToDeg(c.field_inclination);
    out << YAML::EndMap;
    std::ofstream file(path);
    if (!file) throw UsageError("cannot write calibration file " + path);
    file << out.c_str() << "\n";
    if (!file) throw UsageError("error writing calibration file " + path);
}

}  // namespace maghead::offline
