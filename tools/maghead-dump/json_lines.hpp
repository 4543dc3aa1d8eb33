#pragma once
// maghead-dump's output: one JSON object per message, keys present only for items carried.

#include <string>

#include "xbus/frame.hpp"
#include "xbus/mtdata2.hpp"

namespace maghead::dump {

/// Appends one line (no newline) for an MTData2 message: values in the device's units and order.
void appendMtData2Json(std::string& out, const xbus::MtData2& message);

/// Appends one line for any other message: {"mid":"0x31","message":"GoToConfigAck"}.
void appendOtherJson(std::string& out, const xbus::Frame& frame);

/// Go-style RFC 3339 UTC: 2019-01-20T13:47:24.1219Z (fraction without trailing zeros).
std::string formatUtc(const xbus::UtcTime& utc);

}  // namespace maghead::dump
