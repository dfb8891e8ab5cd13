// Keypoint network weights (KeypointNetwork::Load): magic, version, the options, model (keypoints,
// mesh sha256) and metadata JSON blocks, then the parameters through libtorch's archive reader.
// The fuzz build skips the checksum (see CMakeLists.txt); libtorch itself is not instrumented.
#include "fuzz_util.h"
#include "pickpose/keypoints/network.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const std::string path = fuzz::WriteInput("weights.pkw", data, size);
  fuzz::Expect([&] { KeypointNetwork::Load(path); });
  return 0;
}
