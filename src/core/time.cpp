// Timestamps (time.h): nanoseconds on a recording's clock, and their exact decimal text, so that
// a stamp written to a file reads back to the same nanosecond.
#include "reachcast/core/time.h"

#include <cctype>
#include <cinttypes>
#include <cstdio>
#include <limits>

namespace reachcast {

std::string FormatSecondsExact(TimeNs t) {
  const bool negative = t < 0;
  const uint64_t mag = negative ? static_cast<uint64_t>(-(t + 1)) + 1 : static_cast<uint64_t>(t);
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%s%" PRIu64 ".%09" PRIu64, negative ? "-" : "", mag / uint64_t{1000000000},
                mag % uint64_t{1000000000});
  return buf;
}

bool ParseSecondsExact(const std::string& text, TimeNs* out) {
  size_t i = 0;
  bool negative = false;
  if (i < text.size() && (text[i] == '-' || text[i] == '+')) negative = text[i++] == '-';
  int64_t whole = 0;
  size_t digits = 0;
  while (i < text.size() && std::isdigit(static_cast<unsigned char>(text[i]))) {
    if (whole > 9'000'000'000LL) return false;  // beyond the int64 nanosecond range
    whole = whole * 10 + (text[i++] - '0');
    ++digits;
  }
  int64_t frac = 0;
  int frac_digits = 0;
  if (i < text.size() && text[i] == '.') {
    ++i;
    while (i < text.size() && std::isdigit(static_cast<unsigned char>(text[i]))) {
      if (frac_digits == 9) return false;
      frac = frac * 10 + (text[i++] - '0');
      ++frac_digits;
    }
  }
  if (digits == 0 && frac_digits == 0) return false;
  if (i != text.size()) return false;
  for (int k = frac_digits; k < 9; ++k) frac *= 10;
  if (whole > (std::numeric_limits<int64_t>::max() - frac) / kNsPerSecond) return false;  // beyond int64 ns
  const int64_t ns = whole * kNsPerSecond + frac;
  *out = negative ? -ns : ns;
  return true;
}

}  // namespace reachcast
