// A TensorFlow Lite model file (as facemesh --detector/--landmarks takes one): loaded, and run
// once on zero inputs of its declared shapes when it loads (the face models take one image of
// at most 256 x 256 x 3 floats: a model declaring more is loaded and checked, not run).
#include <torch/torch.h>

#include <algorithm>

#include "fuzz_util.h"
#include "reachcast/facemesh/tflite.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const std::string path = fuzz::WriteInput(data, size, "model.tflite");
  fuzz::ExpectCleanOrInputError([&] {
    facemesh::TfliteModel m(path);
    m.OperatorCounts();
    constexpr int64_t kLimit = 4 * 256 * 256 * 3;
    for (const facemesh::TfliteTensorInfo& t : m.inputs()) {
      int64_t n = 1;
      for (int d : t.shape) {
        if (d < 0) return;  // a dynamic dimension: no shape to run it on
        n = std::min<int64_t>(n * d, kLimit + 1);
      }
      if (n > kLimit) return;
    }
    std::vector<torch::Tensor> inputs;
    for (const facemesh::TfliteTensorInfo& t : m.inputs()) {
      std::vector<int64_t> shape(t.shape.begin(), t.shape.end());
      inputs.push_back(torch::zeros(shape));
    }
    m.Run(inputs);
  });
  return 0;
}
