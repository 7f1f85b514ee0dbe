// Data-parallel training (distributed.h): the rendezvous store, the Gloo process group and the
// launcher's environment (torchrun, SLURM).
#include "reachcast/train/distributed.h"

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <cerrno>
#include <chrono>
#include <cstdlib>

#include "reachcast/core/error.h"

namespace reachcast::train {

bool DistributedOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, const std::string& v, const std::string& why) {
    if (error) *error = {f, v, why};
    return false;
  };
  if (world_size < 1 || world_size > 1024) return fail("world_size", std::to_string(world_size), "must be 1..1024");
  if (rank < 0 || rank >= world_size) return fail("rank", std::to_string(rank), "must be in [0, world size)");
  const auto colon = master.rfind(':');
  if (colon == std::string::npos || colon == 0) return fail("master", master, "expected host:port");
  try {
    const int port = std::stoi(master.substr(colon + 1));
    if (port < 1 || port > 65535) return fail("master", master, "port must be 1..65535");
  } catch (const std::exception&) {
    return fail("master", master, "port is not a number");
  }
  if (timeout_s < 1) return fail("timeout_s", std::to_string(timeout_s), "at least 1");
  return true;
}

namespace {
int EnvironmentInt(const std::function<const char*(const char*)>& get, const char* name, int lo, int hi) {
  const char* raw = get(name);
  const std::string text = raw ? raw : "";
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno != 0 || v < lo || v > hi) {
    throw InputError("environment", name, text,
                     "expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi));
  }
  return static_cast<int>(v);
}
}  // namespace

bool FromLauncherEnvironment(const std::function<const char*(const char*)>& get, DistributedOptions* o,
                             std::string* source) {
  const char *world = "WORLD_SIZE", *rank = "RANK";
  if (get("WORLD_SIZE") && get("RANK")) {
    *source = "torchrun's WORLD_SIZE, RANK, MASTER_ADDR, MASTER_PORT";
  } else if (get("SLURM_NTASKS") && get("SLURM_PROCID")) {
    world = "SLURM_NTASKS", rank = "SLURM_PROCID";
    *source = "SLURM's SLURM_NTASKS, SLURM_PROCID with MASTER_ADDR, MASTER_PORT";
  } else {
    return false;
  }
  DistributedOptions d = *o;
  d.world_size = EnvironmentInt(get, world, 1, 1024);
  d.rank = EnvironmentInt(get, rank, 0, d.world_size - 1);
  const char* addr = get("MASTER_ADDR");
  if (d.world_size > 1 && (!addr || !*addr)) {
    throw InputError("environment", "MASTER_ADDR", "",
                     std::string(world) + " = " + std::to_string(d.world_size) +
                         " asks for several ranks: set MASTER_ADDR to rank 0's host");
  }
  const int port = get("MASTER_PORT") ? EnvironmentInt(get, "MASTER_PORT", 1, 65535) : 29500;
  if (addr && *addr) d.master = std::string(addr) + ":" + std::to_string(port);
  const char* agent = get("TORCHELASTIC_USE_AGENT_STORE");
  d.store_hosted = agent && std::string(agent) == "True";
  *o = d;
  return true;
}

struct ProcessGroup::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
  int rank = 0, world = 1;
};

ProcessGroup::ProcessGroup(const DistributedOptions& o) : impl_(std::make_unique<Impl>()) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting("distributed training", err);
  const auto colon = o.master.rfind(':');
  const std::string host = o.master.substr(0, colon);
  c10d::TCPStoreOptions so;
  so.port = static_cast<std::uint16_t>(std::stoi(o.master.substr(colon + 1)));
  so.isServer = o.rank == 0 && !o.store_hosted;
  so.numWorkers = static_cast<std::size_t>(o.world_size);
  so.waitWorkers = true;
  so.timeout = std::chrono::seconds(o.timeout_s);
  try {
    // Each process group of a run (one per fit) under keys of its own: a store that outlives
    // them (torchrun's) still holds the earlier groups' keys. Every rank makes the same
    // groups in the same order, so the counts agree.
    static int groups = 0;
    c10::intrusive_ptr<c10d::Store> tcp = c10::make_intrusive<c10d::TCPStore>(host, so);
    impl_->store = c10::make_intrusive<c10d::PrefixStore>("reachcast/" + std::to_string(++groups), tcp);
    auto opts = c10d::ProcessGroupGloo::Options::create();
    opts->timeout = std::chrono::seconds(o.timeout_s);
    opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(host));
    impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, o.rank, o.world_size, opts);
  } catch (const std::exception& e) {
    throw InputError("distributed training", "--master", o.master,
                     "cannot form the process group of " + std::to_string(o.world_size) + " ranks (rank " +
                         std::to_string(o.rank) + "): " + e.what());
  }
  impl_->rank = o.rank;
  impl_->world = o.world_size;
}

ProcessGroup::~ProcessGroup() = default;

void ProcessGroup::AverageInPlace(std::vector<torch::Tensor>& tensors) {
  if (tensors.empty()) return;
  // One flat buffer: Gloo's allreduce takes one tensor per device, all of one shape.
  std::vector<torch::Tensor> flat;
  for (const auto& t : tensors) flat.push_back(t.reshape({-1}));
  std::vector<torch::Tensor> buffer{torch::cat(flat)};
  impl_->pg->allreduce(buffer)->wait();
  buffer[0].div_(impl_->world);
  int64_t at = 0;
  for (auto& t : tensors) {
    t.copy_(buffer[0].narrow(0, at, t.numel()).view_as(t));
    at += t.numel();
  }
}

void ProcessGroup::BroadcastInPlace(std::vector<torch::Tensor>& tensors) {
  for (auto& t : tensors) {
    std::vector<torch::Tensor> one{t};
    impl_->pg->broadcast(one)->wait();
  }
}

int ProcessGroup::rank() const { return impl_->rank; }
int ProcessGroup::world_size() const { return impl_->world; }

}  // namespace reachcast::train
