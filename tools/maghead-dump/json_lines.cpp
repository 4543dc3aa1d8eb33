#include "json_lines.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <string_view>

#include "xbus/messages.hpp"

namespace maghead::dump {

namespace {

// Writes a JSON object key by key; numbers in their shortest exact form.
class ObjectWriter {
public:
    explicit ObjectWriter(std::string& out) : out_(out) { out_ += '{'; }
    ~ObjectWriter() { out_ += '}'; }
    ObjectWriter(const ObjectWriter&) = delete;
    ObjectWriter& operator=(const ObjectWriter&) = delete;

    void key(std::string_view name) {
        if (!first_) out_ += ',';
        first_ = false;
        out_ += '"';
        out_ += name;
        out_ += "\":";
    }
    void number(std::string_view name, double value) {
        key(name);
        appendNumber(value);
    }
    void integer(std::string_view name, long long value) {
        key(name);
        appendInteger(value);
    }
    void string(std::string_view name, std::string_view value) {
        key(name);
        appendString(value);
    }
    template <std::size_t N>
    void array(std::string_view name, const xbus::Reals<N>& reals) {
        key(name);
        out_ += '[';
        for (std::size_t i = 0; i < N; ++i) {
            if (i > 0) out_ += ',';
            appendNumber(reals.values[i]);
        }
        out_ += ']';
    }
    std::string& raw() { return out_; }

    void appendNumber(double value) {
        if (!std::isfinite(value)) {
            out_ += "null";  // JSON has no NaN or infinity
            return;
        }
        char text[32];
        const auto result = std::to_chars(text, text + sizeof text, value);
        out_.append(text, result.ptr);
    }
    void appendInteger(long long value) {
        char text[24];
        const auto result = std::to_chars(text, text + sizeof text, value);
        out_.append(text, result.ptr);
    }
    void appendString(std::string_view value) {
        out_ += '"';
        for (char c : value) {
            if (c == '"' || c == '\\') {
                out_ += '\\';
                out_ += c;
            } else if (static_cast<unsigned char>(c) < 0x20) {
                char escaped[8];
                std::snprintf(escaped, sizeof escaped, "\\u%04x", static_cast<unsigned>(c));
                out_ += escaped;
            } else {
                out_ += c;
            }
        }
        out_ += '"';
    }

private:
    std::string& out_;
    bool first_ = true;
};

void appendGnssPvt(ObjectWriter& parent, const xbus::GnssPvt& p) {
    parent.key("gnss_pvt");
    ObjectWriter o(parent.raw());
    o.integer("itow", p.itow);
    o.integer("year", p.year);
    o.integer("month", p.month);
    o.integer("day", p.day);
    o.integer("hour", p.hour);
    o.integer("min", p.min);
    o.integer("sec", p.sec);
    o.integer("valid", p.valid);
    o.integer("t_acc", p.t_acc);
    o.integer("nano", p.nano);
    o.integer("fix_type", p.fix_type);
    o.integer("flags", p.flags);
    o.integer("num_sv", p.num_sv);
    o.integer("reserved1", p.reserved1);
    o.integer("lon", p.lon);
    o.integer("lat", p.lat);
    o.integer("height", p.height);
    o.integer("hmsl", p.hmsl);
    o.integer("h_acc", p.h_acc);
    o.integer("v_acc", p.v_acc);
    o.integer("vel_n", p.vel_n);
    o.integer("vel_e", p.vel_e);
    o.integer("vel_d", p.vel_d);
    o.integer("g_speed", p.g_speed);
    o.integer("head_mot", p.head_mot);
    o.integer("s_acc", p.s_acc);
    o.integer("head_acc", p.head_acc);
    o.integer("head_veh", p.head_veh);
    o.integer("gdop", p.gdop);
    o.integer("pdop", p.pdop);
    o.integer("tdop", p.tdop);
    o.integer("vdop", p.vdop);
    o.integer("hdop", p.hdop);
    o.integer("ndop", p.ndop);
    o.integer("edop", p.edop);
}

void appendGnssSatInfo(ObjectWriter& parent, const xbus::GnssSatInfo& info) {
    parent.key("gnss_sat_info");
    ObjectWriter o(parent.raw());
    o.integer("itow", info.itow);
    o.integer("num_svs", info.num_svs);
    o.key("satellites");
    std::string& out = o.raw();
    out += '[';
    for (std::size_t i = 0; i < info.count; ++i) {
        if (i > 0) out += ',';
        const xbus::GnssSatellite& sat = info.satellites[i];
        ObjectWriter s(out);
        s.integer("gnss_id", sat.gnss_id);
        s.integer("sv_id", sat.sv_id);
        s.integer("cno", sat.cno);
        s.integer("flags", sat.flags);
    }
    out += ']';
}

}  // namespace

std::string formatUtc(const xbus::UtcTime& utc) {
    char text[48];
    int length = std::snprintf(text, sizeof text, "%04u-%02u-%02uT%02u:%02u:%02u", unsigned{utc.year},
                               unsigned{utc.month}, unsigned{utc.day}, unsigned{utc.hour},
                               unsigned{utc.minute}, unsigned{utc.second});
    if (utc.nanoseconds != 0) {
        char fraction[16];
        std::snprintf(fraction, sizeof fraction, "%09u", static_cast<unsigned>(utc.nanoseconds));
        std::string_view digits(fraction);
        while (!digits.empty() && digits.back() == '0') digits.remove_suffix(1);
        length += std::snprintf(text + length, sizeof text - static_cast<std::size_t>(length), ".%.*s",
                                static_cast<int>(digits.size()), digits.data());
    }
    std::snprintf(text + length, sizeof text - static_cast<std::size_t>(length), "Z");
    return text;
}

void appendMtData2Json(std::string& out, const xbus::MtData2& m) {
    ObjectWriter o(out);
    if (m.packet_counter) o.integer("packet_counter", *m.packet_counter);
    if (m.sample_time_fine) o.integer("sample_time_fine", *m.sample_time_fine);
    if (m.sample_time_coarse) o.integer("sample_time_coarse", *m.sample_time_coarse);
    if (m.utc_time) o.string("utc", formatUtc(*m.utc_time));
    if (m.status_word) o.integer("status_word", *m.status_word);
    if (m.status_byte) o.integer("status_byte", *m.status_byte);
    if (m.acceleration) o.array("acc", *m.acceleration);
    if (m.free_acceleration) o.array("free_acc", *m.free_acceleration);
    if (m.acceleration_hr) o.array("acc_hr", *m.acceleration_hr);
    if (m.rate_of_turn) o.array("gyr", *m.rate_of_turn);
    if (m.rate_of_turn_hr) o.array("gyr_hr", *m.rate_of_turn_hr);
    if (m.magnetic_field) o.array("mag", *m.magnetic_field);
    if (m.delta_v) o.array("delta_v", *m.delta_v);
    if (m.delta_q) o.array("delta_q", *m.delta_q);
    if (m.quaternion) o.array("quat", *m.quaternion);
    if (m.rotation_matrix) o.array("rotation_matrix", *m.rotation_matrix);
    if (m.euler_angles) o.array("euler", *m.euler_angles);
    // One frame for orientation and velocity; a velocity in another frame says so separately.
    std::optional<xbus::CoordinateFrame> orientation_frame;
    if (m.quaternion) orientation_frame = m.quaternion->frame;
    if (m.rotation_matrix) orientation_frame = m.rotation_matrix->frame;
    if (m.euler_angles) orientation_frame = m.euler_angles->frame;
    if (orientation_frame) {
        o.string("frame", xbus::frameName(*orientation_frame));
    } else if (m.velocity) {
        o.string("frame", xbus::frameName(m.velocity->frame));
    }
    if (m.lat_lon) o.array("lat_lon", *m.lat_lon);
    if (m.altitude_ellipsoid) o.number("alt_ellipsoid", m.altitude_ellipsoid->values[0]);
    if (m.position_ecef) o.array("position_ecef", *m.position_ecef);
    if (m.velocity) {
        o.array("velocity", *m.velocity);
        if (orientation_frame && *orientation_frame != m.velocity->frame)
            o.string("velocity_frame", xbus::frameName(m.velocity->frame));
    }
    if (m.temperature) o.number("temperature", m.temperature->values[0]);
    if (m.baro_pressure) o.integer("baro_pa", *m.baro_pressure);
    if (m.gnss_pvt) appendGnssPvt(o, *m.gnss_pvt);
    if (m.gnss_sat_info) appendGnssSatInfo(o, *m.gnss_sat_info);
    // What was wrong with the message, only when something was.
    if (m.unknown_packets) {
        o.integer("unknown_packets", m.unknown_packets);
        char id[8];
        std::snprintf(id, sizeof id, "0x%04X", m.last_unknown_id);
        o.string("last_unknown_id", id);
    }
    if (m.malformed_packets) {
        o.integer("malformed_packets", m.malformed_packets);
        char id[8];
        std::snprintf(id, sizeof id, "0x%04X", m.last_malformed_id);
        o.string("last_malformed_id", id);
    }
    if (m.truncated) {
        o.key("truncated");
        o.raw() += "true";
    }
}

void appendOtherJson(std::string& out, const xbus::Frame& frame) {
    ObjectWriter o(out);
    char mid[8];
    std::snprintf(mid, sizeof mid, "0x%02X", frame.mid);
    o.string("mid", mid);
    if (frame.bid != xbus::kMasterBid) o.integer("bid", frame.bid);
    o.string("message", xbus::describeFrame(frame));
}

}  // namespace maghead::dump
