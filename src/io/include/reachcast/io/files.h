// Reading and writing the project's files.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "reachcast/core/atomic_file.h"  // WriteFileAtomic and the other atomic outputs

namespace reachcast {

// Parses a JSON file. InputError naming the path: `if_missing` when it cannot be opened,
// "not valid JSON: ..." when it does not parse.
nlohmann::json ReadJsonFile(const std::string& path, const std::string& if_missing);

// A whole file's bytes. InputError naming the path: `if_missing` when it cannot be opened,
// "read failed" on a read error.
std::string ReadWholeFile(const std::string& path, const std::string& if_missing = "cannot be opened");

}  // namespace reachcast
