// Writing output files safely.
#pragma once

#include <string>

namespace reachcast {

// Writes a file through a temporary sibling (PATH.partial) and a rename, so readers never
// see half a file. InputError naming the path when it cannot be written.
void WriteFileAtomic(const std::string& path, const std::string& content);

}  // namespace reachcast
