// OpenAPI 3.0 description of the server (GET /v1/openapi.json); docs/server.md says the same
// in prose. Built with nlohmann::json so that it is valid JSON by construction.
#include <nlohmann/json.hpp>

#include "pickpose/server/page.h"

namespace pickpose {
namespace {

using json = nlohmann::ordered_json;

json Ref(const std::string& name) { return {{"$ref", "#/components/schemas/" + name}}; }

json JsonResponse(const std::string& description, const json& schema) {
  return {{"description", description}, {"content", {{"application/json", {{"schema", schema}}}}}};
}

json ErrorResponses() {
  json r = json::object();
  for (const auto& [code, text] : std::vector<std::pair<std::string, std::string>>{
           {"400", "malformed request (the message names the field)"},
           {"404", "unknown object, client or route"},
           {"413", "body larger than the server's limit (refused before it is read)"},
           {"422", "a valid request the detector cannot process (the message says why)"},
           {"503", "the detection queue is full: retry later"},
           {"504", "the detection did not finish within the server's time limit"}})
    r[code] = JsonResponse(text, Ref("Error"));
  return r;
}

}  // namespace

std::string OpenApiJson() {
  json pose = {{"type", "object"},
               {"required", {"R", "t"}},
               {"properties",
                {{"R", {{"type", "array"}, {"items", {{"type", "number"}}}, {"minItems", 9}, {"maxItems", 9},
                        {"description", "rotation, row-major"}}},
                 {"t", {{"type", "array"}, {"items", {{"type", "number"}}}, {"minItems", 3}, {"maxItems", 3},
                        {"description", "translation in metres"}}}}}};
  json detection = {
      {"type", "object"},
      {"required", {"obj_id", "score", "camera_from_object", "base_from_object"}},
      {"properties",
       {{"obj_id", {{"type", "integer"}}},
        {"score", {{"type", "number"}, {"description", "the detector's ranking value (calibrated probability where configured)"}}},
        {"camera_from_object", Ref("Pose")},
        {"base_from_object", {{"oneOf", {Ref("Pose"), {{"type", "null"}}}}, {"description", "base_from_camera * camera_from_object; null without base_from_camera"}}},
        {"photo", {{"type", "object"}, {"nullable", true}, {"description", "real object vs printed photo (judge=1): verdict real|photo|no data"}}},
        {"mask_check", {{"type", "object"}, {"nullable", true}, {"description", "the keypoint method's mask reprojection check; null for the depth methods"}}},
        {"grasp", {{"type", "object"}, {"nullable", true}, {"description", "grasp=suction or jaw: gripper, feasible, reason, frame, tool and pre-grasp poses, approach; jaw adds closing, opening, contact_width and contacts (base frame, or the camera's without base_from_camera)"}}},
        {"details", {{"type", "object"}, {"description", "votes, fitness, probability, ... as the detector reports them"}}}}}};
  json detect_form = {
      {"type", "object"},
      {"required", {"camera"}},
      {"properties",
       {{"depth", {{"type", "string"}, {"format", "binary"}, {"description", "16-bit PNG; raw * depth_scale = mm (required except with method keypoints)"}}},
        {"color", {{"type", "string"}, {"format", "binary"}, {"description", "PNG or JPEG of the depth image's size (required with method keypoints)"}}},
        {"camera", {{"type", "string"}, {"description", "JSON {fx, fy, cx, cy, depth_scale[, width, height]}"}}},
        {"obj_ids", {{"type", "string"}, {"description", "comma-separated object ids (default: every loaded object)"}}},
        {"method", {{"type", "string"}, {"description", "ppf | cppf | lpppf | lpi | keypoints (colour only; default: the server's first method)"}}},
        {"roi", {{"type", "string"}, {"description", "u0,v0,u1,v1: search only these pixels"}}},
        {"base_from_camera", {{"type", "string"}, {"description", "JSON pose {R, t}: detections also in the base frame"}}},
        {"judge", {{"type", "string"}, {"enum", {"0", "1"}}}},
        {"grasp", {{"type", "string"}, {"enum", {"suction", "jaw"}}}},
        {"max_detections", {{"type", "string"}, {"description", "at most this many detections"}}}}}};
  json detect_response = {
      {"type", "object"},
      {"properties",
       {{"method", {{"type", "string"}}},
        {"detections", {{"type", "array"}, {"items", Ref("Detection")}, {"description", "by descending score"}}},
        {"dropped_shared", {{"type", "integer"}}},
        {"timings_ms", {{"type", "object"}, {"additionalProperties", {{"type", "number"}}},
                        {"description", "decode, queue, detect, judge, grasp, total, overhead (total minus the others)"}}},
        {"frame", {{"type", "object"}}}}}};
  json multipart = {{"required", true}, {"content", {{"multipart/form-data", {{"schema", Ref("DetectForm")}}}}}};
  json detect_responses = ErrorResponses();
  detect_responses["200"] = JsonResponse("detections", Ref("DetectResponse"));
  json stream_responses = ErrorResponses();
  stream_responses["202"] = JsonResponse("accepted; counters of the client's stream", {{"type", "object"}});
  json client = {{"name", "client"}, {"in", "path"}, {"required", true},
                 {"schema", {{"type", "string"}, {"pattern", "^[A-Za-z0-9_-]{1,64}$"}}}};
  json doc = {
      {"openapi", "3.0.3"},
      {"info", {{"title", "pickpose perception server"}, {"version", "1"},
                {"description", "6D poses of objects in RGB-D frames (docs/server.md)"}}},
      {"paths",
       {{"/v1/health", {{"get", {{"summary", "liveness and version"}, {"responses", {{"200", JsonResponse("ok", {{"type", "object"}})}}}}}}},
        {"/v1/models", {{"get", {{"summary", "the models folder's objects, which are loaded, and the served methods"}, {"responses", {{"200", JsonResponse("models", {{"type", "object"}})}}}}}}},
        {"/v1/models/{obj_id}", {{"post", {{"summary", "load an object of models_info.json at run time (every served method)"},
                                           {"parameters", {{{"name", "obj_id"}, {"in", "path"}, {"required", true}, {"schema", {{"type", "integer"}}}}}},
                                           {"responses", {{"200", JsonResponse("loaded", {{"type", "object"}})}, {"404", JsonResponse("not in models_info.json", Ref("Error"))}}}}}}},
        {"/v1/detect", {{"post", {{"summary", "detect objects in one RGB-D frame"}, {"requestBody", multipart}, {"responses", detect_responses}}}}},
        {"/v1/stream/{client}", {{"post", {{"summary", "post a camera's frame; a frame still waiting for the detector is replaced (counted as dropped)"},
                                           {"parameters", {client}}, {"requestBody", multipart}, {"responses", stream_responses}}}}},
        {"/v1/stream/{client}/latest", {{"get", {{"summary", "the client's latest result and counters"}, {"parameters", {client}},
                                                 {"responses", {{"200", JsonResponse("latest", {{"type", "object"}})}, {"404", JsonResponse("unknown client", Ref("Error"))}}}}}}},
        {"/v1/events", {{"get", {{"summary", "server-sent events: one 'detection' event per result"},
                                 {"responses", {{"200", {{"description", "text/event-stream"}}}}}}}}},
        {"/v1/events/latest", {{"get", {{"summary", "the latest result (seq 0: none yet)"}, {"responses", {{"200", JsonResponse("latest", {{"type", "object"}})}}}}}}},
        {"/v1/view/latest.jpg", {{"get", {{"summary", "the latest frame with its detections drawn"}, {"responses", {{"200", {{"description", "image/jpeg"}}}}}}}}},
        {"/v1/metrics", {{"get", {{"summary", "Prometheus text format: requests, errors, latency quantiles, stages, stream counters"},
                                  {"responses", {{"200", {{"description", "text/plain; version=0.0.4"}}}}}}}}},
        {"/v1/openapi.json", {{"get", {{"summary", "this description"}, {"responses", {{"200", {{"description", "OpenAPI 3.0"}}}}}}}}}}},
      {"components",
       {{"schemas",
         {{"Pose", pose},
          {"Detection", detection},
          {"DetectForm", detect_form},
          {"DetectResponse", detect_response},
          {"Error", {{"type", "object"}, {"properties", {{"error", {{"type", "object"}, {"properties", {{"status", {{"type", "integer"}}}, {"message", {{"type", "string"}}}}}}}}}}}}}}}};
  return doc.dump(2);
}

}  // namespace pickpose
