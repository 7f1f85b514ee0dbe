// Timestamps: signed 64-bit nanoseconds on a recording's clock (ROS time for bags).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

namespace reachcast {

using TimeNs = int64_t;
inline constexpr TimeNs kNsPerSecond = 1'000'000'000;
inline constexpr TimeNs kNsPerMillisecond = 1'000'000;

inline double ToSeconds(TimeNs t) { return static_cast<double>(t) * 1e-9; }
inline TimeNs SecondsToNs(double s) { return static_cast<TimeNs>(std::llround(s * 1e9)); }

// Exact decimal rendering "1700000000.123456789" (9 fraction digits, no rounding).
std::string FormatSecondsExact(TimeNs t);
// Parses a decimal number of seconds exactly (up to 9 fraction digits; more are an error).
// Returns false on malformed text.
bool ParseSecondsExact(const std::string& text, TimeNs* out);

}  // namespace reachcast
