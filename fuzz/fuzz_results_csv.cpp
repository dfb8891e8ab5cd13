// BOP result CSV (scene_id,im_id,obj_id,score,R,t,time): ReadResultsCsv on arbitrary bytes.
#include "fuzz_util.h"
#include "pickpose/io/bop.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const std::string path = fuzz::WriteInput("input.csv", data, size);
  fuzz::Expect([&] { ReadResultsCsv(path); });
  return 0;
}
