// The nine shelf cells (region.h): names, indices, rows and columns, in the one order used by
// files, tensors and reports.
#include "reachcast/core/region.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>

namespace reachcast {
namespace {
constexpr std::array<std::string_view, kNumRegions> kNames = {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"};
}  // namespace

const std::array<Region, kNumRegions>& AllRegions() {
  static const std::array<Region, kNumRegions> all = {Region::TL, Region::TC, Region::TR, Region::CL, Region::C,
                                                      Region::CR, Region::BL, Region::BC, Region::BR};
  return all;
}

std::string_view RegionToString(Region r) { return kNames.at(static_cast<size_t>(RegionIndex(r))); }

std::optional<Region> RegionFromString(std::string_view s) {
  std::string upper;
  for (char c : s) upper.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
  for (int i = 0; i < kNumRegions; ++i) {
    if (upper == kNames[static_cast<size_t>(i)]) return static_cast<Region>(i);
  }
  if (upper.size() == 1 && upper[0] >= '0' && upper[0] <= '8') return static_cast<Region>(upper[0] - '0');
  return std::nullopt;
}

Region RegionFromIndex(int index) {
  if (index < 0 || index >= kNumRegions) {
    std::fprintf(stderr, "reachcast: region index %d outside [0, %d)\n", index, kNumRegions);
    std::abort();
  }
  return static_cast<Region>(index);
}

}  // namespace reachcast
