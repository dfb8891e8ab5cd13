// PNG (8/16-bit, grey, RGB, RGBA, palette) and JPEG, detected by content: the header summary, the
// 8-bit readers (colour and keep_channels, as masks are read), the 16-bit depth reader with its
// conversion to metres, and the in-memory decoders the server uses for uploads.
#include "fuzz_util.h"
#include "pickpose/io/image_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const std::string path = fuzz::WriteInput("input.png", data, size);
  fuzz::Expect([&] { ReadImageInfo(path); });
  fuzz::Expect([&] { ReadImageU8(path, false); });
  fuzz::Expect([&] { ReadImageU8(path, true); });
  fuzz::Expect([&] { DepthFromRaw(ReadImageU16(path), 0.1); });
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  fuzz::Expect([&] { DecodeImageU8(bytes, "upload"); });
  fuzz::Expect([&] { DecodeImageU16(bytes, "upload"); });
  return 0;
}
