// The one way a command takes an enum flag: the type's name table (core/enum_names.h, beside
// the enum in its header: the same names the library writes into its files), so that a flag,
// its help, its default and its completion all come from the type. An unknown value is an InputError naming
// the flag, the value and the choices: status 2 and one line, as every usage error.
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <utility>
#include <vector>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/error.h"
#include "reachcast/dataset/dataset.h"
#include "reachcast/io/recording.h"

namespace reachcast::app {

template <typename E>
using EnumChoices = std::vector<std::pair<std::string, E>>;

// The choices of an enum: each value of its name table with its name, in the table's order.
template <typename E, size_t N>
EnumChoices<E> ChoicesOf(const EnumNames<E, N>& names) {
  EnumChoices<E> c;
  for (const auto& [v, n] : names) c.emplace_back(n, v);
  return c;
}

// "a, b or c" (OneOf, the same list every unknown name's error gives)
template <typename E>
std::string ChoiceList(const EnumChoices<E>& c) {
  std::vector<std::string> names;
  for (const auto& entry : c) names.push_back(entry.first);
  return OneOf(names);
}

// Adds `flag` setting *value to the choice it names; the help lists the choices and the
// default is *value's name.
template <typename E>
CLI::Option* AddEnumFlag(CLI::App* cmd, const std::string& flag, E* value, const EnumChoices<E>& choices,
                         const std::string& help) {
  std::string shown;
  std::string names;
  for (const auto& [n, v] : choices) {
    names += (names.empty() ? "" : ",") + n;
    if (v == *value) shown = n;
  }
  return cmd
      ->add_option_function<std::string>(
          flag,
          [value, choices, flag](const std::string& text) {
            for (const auto& [n, v] : choices) {
              if (n == text) {
                *value = v;
                return;
              }
            }
            throw InputError("command line", flag, text, "expected " + ChoiceList(choices));
          },
          help)
      ->type_name("{" + names + "}")
      ->default_str(shown);
}

// The choices the commands share.
inline EnumChoices<RecordingFormat> FormatChoices() { return ChoicesOf(kRecordingFormatNames); }
inline EnumChoices<RecordingCompression> CompressionChoices() { return ChoicesOf(kRecordingCompressionNames); }
inline EnumChoices<dataset::OnsetSource> OnsetChoices() { return ChoicesOf(dataset::kOnsetSourceNames); }

}  // namespace reachcast::app
