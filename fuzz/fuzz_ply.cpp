// PLY (ascii, binary little / big endian): ReadPly and SummarizePly on arbitrary bytes.
#include "fuzz_util.h"
#include "pickpose/io/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const std::string path = fuzz::WriteInput("input.ply", data, size);
  fuzz::Expect([&] { ReadPly(path, 0.001); });
  fuzz::Expect([&] { SummarizePly(path); });
  return 0;
}
