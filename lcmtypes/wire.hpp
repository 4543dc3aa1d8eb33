#pragma once
// Total decoding of LCM messages received from the bus: the one way every program of ours reads
// a maghead LCM type. lcm-gen's decode() trusts a string's length field (a length of 0 or below
// makes it throw or read outside the buffer), so bytes from the bus are checked against the
// type's layout first: the fingerprint, every string's length and terminating NUL, and the total
// size. Whatever is not a well-formed message of the type is refused, never half-decoded.
#include <cstddef>

#include "maghead/applied_t.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/command_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/raw_t.hpp"
#include "maghead/status_t.hpp"

namespace maghead::wire {

/// Decodes `size` bytes at `data` into `msg`; false (and `msg` unspecified) when they are not
/// exactly one well-formed message of that type. Never throws, never reads past `size`.
[[nodiscard]] bool decode(const void* data, std::size_t size, command_t& msg);
[[nodiscard]] bool decode(const void* data, std::size_t size, status_t& msg);
[[nodiscard]] bool decode(const void* data, std::size_t size, calibration_t& msg);
[[nodiscard]] bool decode(const void* data, std::size_t size, heading_t& msg);
[[nodiscard]] bool decode(const void* data, std::size_t size, imu_sample_t& msg);
[[nodiscard]] bool decode(const void* data, std::size_t size, applied_t& msg);
/// A raw_t also needs 0 <= length <= raw_t::MAX_CHUNK.
[[nodiscard]] bool decode(const void* data, std::size_t size, raw_t& msg);

/// The same checks without decoding: whether the bytes are one well-formed message of type T.
template <typename T>
[[nodiscard]] bool wellFormed(const void* data, std::size_t size);

}  // namespace maghead::wire
