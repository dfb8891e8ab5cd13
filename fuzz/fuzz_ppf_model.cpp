// PPF / CPPF model databases (PpfModel::Load). The fuzz build skips the file checksum (see
// CMakeLists.txt), so mutations reach the size, table and option checks behind it.
#include "fuzz_util.h"
#include "pickpose/ppf/model.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const std::string path = fuzz::WriteInput("model.ppf", data, size);
  fuzz::Expect([&] { PpfModel::Load(path); });
  return 0;
}
