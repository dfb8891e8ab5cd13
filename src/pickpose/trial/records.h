// pickpose/trial/records.h: per-pick records (JSON lines) and the trial summary (JSON), as
// `pickpose trial ... --records FILE --report FILE` write them and `trial merge` reads them.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pickpose/trial/plank_trial.h"

namespace pickpose {

nlohmann::json RecordToJson(const PickRecord& record);
// Throws Error naming `context` (file and line) for missing or mistyped fields.
PickRecord RecordFromJson(const nlohmann::json& j, const std::string& context);
// Reads a JSON-lines records file (blank lines skipped). Throws Error naming the file and line.
std::vector<PickRecord> ReadRecords(const std::string& path);

// The report: picks, recognition_rate, grasp_success_rate, photo_detections, photo_rejection_rate,
// photos_grasped, mean_cycle_s (rates as fractions in [0, 1]), plus counts and outcomes.
nlohmann::json SummaryToJson(const TrialSummary& summary);

}  // namespace pickpose
