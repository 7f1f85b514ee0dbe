// The nine shelf cells of the study (docs/study.md §1), row-major:
// 0 TL, 1 TC, 2 TR, 3 CL, 4 C, 5 CR, 6 BL, 7 BC, 8 BR. Left and right are as seen by
// the participant. This order is used everywhere: files, tensors, reports.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>

namespace reachcast {

enum class Region : int { TL = 0, TC, TR, CL, C, CR, BL, BC, BR };

inline constexpr int kNumRegions = 9;

// All regions in class order.
const std::array<Region, kNumRegions>& AllRegions();

// "TL" ... "BR".
std::string_view RegionToString(Region r);
// Accepts the short names ("TL", case-insensitive) and the class index ("0".."8").
std::optional<Region> RegionFromString(std::string_view s);

inline int RegionIndex(Region r) { return static_cast<int>(r); }
// Checked conversion; aborts on an index outside [0, 9) (programmer error).
Region RegionFromIndex(int index);

// Grid coordinates: row 0 = top, 1 = centre, 2 = bottom; column 0 = left, 1 = centre, 2 = right.
inline int RegionRow(Region r) { return RegionIndex(r) / 3; }
inline int RegionColumn(Region r) { return RegionIndex(r) % 3; }

}  // namespace reachcast
