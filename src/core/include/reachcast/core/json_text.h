// JSON text of an output, with the error contract kept: nlohmann refuses to write a string
// that is not valid UTF-8 (a file or folder name in another encoding, a label read from a
// Latin-1 CSV), and its type_error would name neither the file nor the cause.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "reachcast/core/error.h"

namespace reachcast {

template <class Json>
std::string JsonText(const Json& j, const std::string& file, int indent = -1) {
  try {
    return j.dump(indent);
  } catch (const nlohmann::json::type_error& e) {
    throw InputError(file, "text", "not UTF-8",
                     std::string("a name to be written into it (a file, folder, topic or label) is not valid UTF-8, "
                                 "which JSON requires (") +
                         e.what() + ")");
  }
}

}  // namespace reachcast
