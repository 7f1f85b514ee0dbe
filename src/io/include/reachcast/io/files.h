// Reading and writing the project's files.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace reachcast {

// Writes a file through a temporary sibling (PATH.partial) and a rename, so readers never
// see half a file. InputError naming the path when it cannot be written.
void WriteFileAtomic(const std::string& path, const std::string& content);

// Parses a JSON file. InputError naming the path: `if_missing` when it cannot be opened,
// "not valid JSON: ..." when it does not parse.
nlohmann::json ReadJsonFile(const std::string& path, const std::string& if_missing);

}  // namespace reachcast
