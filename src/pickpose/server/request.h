// pickpose/server/request.h: the fields of a detection request (POST /v1/detect and
// /v1/stream/CLIENT, multipart/form-data) parsed into a frame and the detection's settings.
//
// Fuzzing entry point: ParseDetectRequest(fields, limits) with any field map; it either returns a
// request that passes RgbdFrame::Check() (colour-only keypoint requests: a colour image of the
// intrinsics' size, no depth) or throws pickpose::Error naming the field and problem.
//
// Fields (docs/server.md):
//   depth             16-bit PNG, raw * depth_scale = mm (required, except with method keypoints)
//   color             PNG or JPEG, the depth image's size (optional; cppf uses it, the page shows it)
//   camera            JSON {"fx","fy","cx","cy","depth_scale"} (+ optional "width","height")
//   obj_ids           "1,5,8" (optional: every loaded object)
//   method            ppf | cppf | lpppf | keypoints (optional: the server's default)
//   roi               "u0,v0,u1,v1": only these pixels are searched (optional)
//   base_from_camera  JSON {"R": 9 numbers row-major, "t": 3 numbers in metres} (optional)
//   judge             "1": the photo verdict of each detection (judge/judge.h)
//   grasp             "suction": a suction grasp (grasp/suction.h) for each detection; "jaw": a
//                     parallel-jaw grasp of the Robotiq 2F-85 (grasp/parallel_jaw.h)
//   max_detections    at most this many detections in the answer (optional)
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/geometry/cloud.h"

namespace pickpose {

struct RequestLimits {
  int max_side = 4096;       // px: larger images are refused before their pixels are decoded
  int max_obj_ids = 256;
  int max_detections = 1000;
};

struct DetectRequest {
  RgbdFrame frame;                       // depth in metres, colour RGB (may be empty)
  std::vector<int> obj_ids;              // empty: every loaded object
  std::string method;                    // empty: the server's default
  std::optional<PixelRoi> roi;           // already applied to frame.depth
  std::optional<Pose> base_from_camera;
  bool judge = false;
  std::string grasp;                     // "", "suction" or "jaw"
  int max_detections = -1;               // -1: all
  double decode_ms = 0;                  // PNG/JPEG decoding and parsing
};

// field name -> bytes. Unknown fields are refused (a misspelt "obj_id" must not silently detect
// every object).
DetectRequest ParseDetectRequest(const std::map<std::string, std::string>& fields, const RequestLimits& limits = {});

// Every check of ParseDetectRequest that needs no pixel decoded (image headers, sizes, every other
// field): a stream frame is checked when it arrives and decoded only if the detector takes it.
void CheckDetectFields(const std::map<std::string, std::string>& fields, const RequestLimits& limits = {});

// {"R": [9], "t": [3]} (metres) as a rigid transform; throws Error naming `what` for anything else
// (wrong counts, non-finite numbers, a matrix that is not a rotation within 1e-3).
Pose ParsePoseJson(const std::string& text, const std::string& what);
// A pose as {"R": 9 numbers row-major, "t": 3 numbers in metres}, as JSON text.
std::string PoseJson(const Pose& pose);

}  // namespace pickpose
