// The server's parsing of POST /v1/detect's multipart fields (server/request.h,
// ParseDetectRequest): PNG / JPEG decoding with size limits, the camera and pose JSON, obj_ids,
// roi, method and the optional switches. Fields come from the bytes as request_fields.h says.
#include "fuzz_util.h"
#include "request_fields.h"
#include "pickpose/server/request.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  const auto fields = fuzz::DecodeFields(data, size);
  RequestLimits limits;
  limits.max_side = 1024;  // keeps a mutated header's claimed size from dominating the run time
  fuzz::Expect([&] {
    const DetectRequest r = ParseDetectRequest(fields, limits);
    // The promise of request.h: whatever is returned passes the frame's own check.
    if (!r.frame.Check().empty()) std::abort();
  });
  if (auto it = fields.find("base_from_camera"); it != fields.end())
    fuzz::Expect([&] { ParsePoseJson(it->second, "base_from_camera"); });
  return 0;
}
