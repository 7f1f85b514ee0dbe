// The model layer's TorchScript module files (private): what the training network
// (networks.cpp) and the deployment artefact (export.cpp) both read and write.
#pragma once

#include <torch/script.h>

#include <string>

namespace reachcast::model {

// A module file loaded on the CPU; InputError naming `path` when it is missing or LibTorch
// cannot read it ("not <what>").
torch::jit::Module LoadModuleFile(const std::string& path, const std::string& what);

// The module's bytes, serialised in memory: LibTorch's zip writer throws from its destructor
// when the stream it writes to fails (a full disk), which would end the process; callers
// write the bytes atomically. InputError naming `target` when serialising fails.
std::string ModuleBytes(const torch::jit::Module& m, const std::string& target);

// An undefined tensor as the empty one a module's method takes for an absent argument.
inline torch::Tensor OrEmpty(const torch::Tensor& t) { return t.defined() ? t : torch::empty({0}); }

}  // namespace reachcast::model
