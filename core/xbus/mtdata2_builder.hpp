#pragma once
// MTData2 encoder: builds a payload packet by packet, in any precision and frame, in a fixed
// buffer (no heap). The simulator sends what it builds; tests build vectors with it.

#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <span>

#include "xbus/frame.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/protocol.hpp"

namespace maghead::xbus {

class MtData2Builder {
public:
    MtData2Builder& addPacketCounter(std::uint16_t counter);
    MtData2Builder& addSampleTimeFine(std::uint32_t ticks);
    MtData2Builder& addSampleTimeCoarse(std::uint32_t seconds);
    MtData2Builder& addUtcTime(const UtcTime& utc);
    MtData2Builder& addBaroPressure(std::uint32_t pascal);
    MtData2Builder& addStatusByte(std::uint8_t status);
    MtData2Builder& addStatusWord(std::uint32_t status);
    MtData2Builder& addGnssPvt(const GnssPvt& pvt);
    MtData2Builder& addGnssSatInfo(const GnssSatInfo& info);  ///< `count` satellites

    /// Any real item (Acceleration, EulerAngles, ...): values in order, encoded in `precision`.
    /// The frame goes into the id for every item; set it only where it applies. FP12.20 and
    /// FP16.32 round to the nearest step and saturate at their range.
    MtData2Builder& addReals(DataId id, std::span<const double> values,
                             Precision precision = Precision::Float32,
                             CoordinateFrame frame = CoordinateFrame::Enu);
    MtData2Builder& addReals(DataId id, std::initializer_list<double> values,
                             Precision precision = Precision::Float32,
                             CoordinateFrame frame = CoordinateFrame::Enu) {
        return addReals(id, std::span<const double>(values.begin(), values.size()), precision, frame);
    }
    template <std::size_t N>
    MtData2Builder& addReals(DataId id, const Reals<N>& reals) {
        return addReals(id, std::span<const double>(reals.values), reals.precision, reals.frame);
    }

    /// A packet exactly as given: any id, any bytes (for unknown ids and malformed packets).
    MtData2Builder& addRaw(std::uint16_t data_id, std::span<const std::uint8_t> data);
    MtData2Builder& addRaw(std::uint16_t data_id, std::initializer_list<std::uint8_t> data) {
        return addRaw(data_id, std::span<const std::uint8_t>(data.begin(), data.size()));
    }

    /// Every item present in `message`, each in its own precision and frame, in a fixed order
    /// (time, status, orientation, inertial, position, velocity, GNSS).
    MtData2Builder& addMessage(const MtData2& message);

    std::span<const std::uint8_t> payload() const { return {buffer_.data(), size_}; }
    /// True if a packet did not fit in kMaxDataLength bytes (or was over 255 bytes); it was left out.
    bool overflowed() const { return overflowed_; }
    /// The payload wrapped in a complete MTData2 frame (BID 0xFF) with its checksum.
    FrameBytes frame() const { return makeFrame(mid::kMtData2, payload()); }
    void clear() {
        size_ = 0;
        overflowed_ = false;
    }

private:
    // Starts a packet of `length` data bytes; nullptr (and overflowed) if it does not fit.
    std::uint8_t* beginPacket(std::uint16_t data_id, std::size_t length);

    std::array<std::uint8_t, kMaxDataLength> buffer_{};
    std::size_t size_ = 0;
    bool overflowed_ = false;
};

/// Writes one real in a precision at p (realSize(precision) bytes).
void writeReal(std::uint8_t* p, double value, Precision precision);

}  // namespace maghead::xbus
