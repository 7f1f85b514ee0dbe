// The network's one definition, src/model/reachnet.ts.in, as the library holds it (private to
// the model layer; TorchScriptSource in networks.h gives it for a configuration).
#pragma once

namespace reachcast::model {

// reachnet.ts.in's text, directives and all (generated into the build by CMakeLists.txt).
extern const char* const kReachNetSource;

}  // namespace reachcast::model
