// pickpose/server/page.h: the live viewer page (GET /) and the OpenAPI description.
#pragma once

#include <string>

namespace pickpose {

// The page with `latest_event` (a result's JSON, or "null") as its initial state.
std::string ViewerPage(const std::string& latest_event);
// OpenAPI 3.0 description of the server's routes (GET /v1/openapi.json).
std::string OpenApiJson();

}  // namespace pickpose
