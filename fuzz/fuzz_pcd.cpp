// PCD v0.7 (ascii, binary, binary_compressed / LZF): ReadPcd and SummarizePcd on arbitrary bytes.
#include "fuzz_util.h"
#include "pickpose/io/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const std::string path = fuzz::WriteInput("input.pcd", data, size);
  fuzz::Expect([&] { ReadPcd(path); });
  fuzz::Expect([&] { SummarizePcd(path); });
  return 0;
}
