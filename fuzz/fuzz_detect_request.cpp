// The server's parsing of POST /v1/detect's multipart fields (server/request.h,
// ParseDetectRequest and the pixel-free CheckDetectFields): PNG / JPEG decoding with size limits,
// the camera and pose JSON, obj_ids, roi, method (colour-only keypoint frames too) and the
// optional switches. Fields come from the bytes as request_fields.h says.
#include "fuzz_util.h"
#include "request_fields.h"
#include "pickpose/server/request.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const auto fields = fuzz::DecodeFields(data, size);
  RequestLimits limits;
  limits.max_side = 1024;  // keeps a mutated header's claimed size from dominating the run time
  bool parsed = false;
  fuzz::Expect([&] {
    const DetectRequest r = ParseDetectRequest(fields, limits);
    parsed = true;
    // The promises of request.h: a depth frame passes the frame's own check; a colour-only one
    // (method keypoints) has valid intrinsics and an RGB image of their size.
    if (r.frame.depth.Empty()) {
      const Intrinsics& k = r.frame.intrinsics;
      if (r.method != "keypoints" || !k.Check().empty() || r.frame.color.width != k.width ||
          r.frame.color.height != k.height || r.frame.color.channels != 3)
        std::abort();
    } else if (!r.frame.Check().empty()) {
      std::abort();
    }
  });
  // CheckDetectFields runs every check that needs no pixels: it must accept what parses.
  bool checked = false;
  fuzz::Expect([&] {
    CheckDetectFields(fields, limits);
    checked = true;
  });
  if (parsed && !checked) std::abort();
  if (auto it = fields.find("base_from_camera"); it != fields.end())
    fuzz::Expect([&] { ParsePoseJson(it->second, "base_from_camera"); });
  return 0;
}
