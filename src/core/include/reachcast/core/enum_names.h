// An enum's names in one table: each value once with the name files, flags and reports spell
// it with, so that a type's Name and Parse functions (and the error for an unknown name, which
// lists the choices) are the same two lookups for every enum.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "reachcast/core/error.h"

namespace reachcast {

template <typename E, size_t N>
using EnumNames = std::array<std::pair<E, const char*>, N>;

// "a, b or c": the choices an error for an unknown name lists.
inline std::string OneOf(const std::vector<std::string>& names) {
  std::string s;
  for (size_t i = 0; i < names.size(); ++i) s += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
  return s;
}

// The table's names in its order, as OneOf lists them.
template <typename E, size_t N>
std::string NameChoices(const EnumNames<E, N>& names) {
  std::vector<std::string> n;
  for (const auto& entry : names) n.emplace_back(entry.second);
  return OneOf(n);
}

// The value's name (the table holds every value).
template <typename E, size_t N>
std::string_view NameOf(const EnumNames<E, N>& names, E value) {
  for (const auto& [v, n] : names) {
    if (v == value) return n;
  }
  return names.front().second;
}

// The value a name stands for, if the table has the name.
template <typename E, size_t N>
std::optional<E> FindName(const EnumNames<E, N>& names, std::string_view text) {
  for (const auto& [v, n] : names) {
    if (text == n) return v;
  }
  return std::nullopt;
}

// The value a name stands for, else an InputError naming the file, the field, the text and the choices.
template <typename E, size_t N>
E ParseName(const EnumNames<E, N>& names, const std::string& text, const std::string& file, const std::string& field) {
  for (const auto& [v, n] : names) {
    if (text == n) return v;
  }
  throw InputError(file, field, text, "expected " + NameChoices(names));
}

}  // namespace reachcast
