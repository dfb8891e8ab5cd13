// OBJ through tinyobjloader and our conversion to Mesh (indices, normals, uvs checked by us).
#include "fuzz_util.h"
#include "pickpose/io/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const std::string path = fuzz::WriteInput("input.obj", data, size);
  fuzz::Expect([&] { ReadObj(path, 0.001); });
  return 0;
}
