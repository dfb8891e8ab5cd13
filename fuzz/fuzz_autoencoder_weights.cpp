// Patch autoencoder weights (PatchAutoencoder::Load): magic, version, the options and metadata JSON
// blocks, then the parameters through libtorch's archive reader. The fuzz build skips the checksum
// (see CMakeLists.txt). libtorch itself is not instrumented (Debian's build): coverage counts only
// our code, and a crash inside libtorch would be libtorch's (docs/hardening.md).
#include "fuzz_util.h"
#include "pickpose/learn/autoencoder.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const std::string path = fuzz::WriteInput("weights.bin", data, size);
  fuzz::Expect([&] { PatchAutoencoder::Load(path); });
  return 0;
}
