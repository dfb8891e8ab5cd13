// apps/pickpose/reliability_json.h: a reliability diagram (core/logistic.h) as the JSON that
// `calibrate ppf` and `calibrate keypoints` print and store.
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "pickpose/core/logistic.h"

namespace pickpose::app {

inline nlohmann::json ReliabilityJson(const std::vector<ReliabilityBin>& bins) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& b : bins)
    j.push_back({{"lower", b.lower}, {"upper", b.upper}, {"count", b.count}, {"mean_predicted", b.mean_predicted},
                 {"observed", b.observed}});
  return j;
}

}  // namespace pickpose::app
