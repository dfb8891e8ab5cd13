#include "pickpose/trial/records.h"

#include <fstream>

#include "pickpose/core/error.h"

namespace pickpose {

nlohmann::json RecordToJson(const PickRecord& r) {
  return {{"pick", r.pick},
          {"pile", r.pile},
          {"method", r.method},
          {"candidates", r.candidates},
          {"score", r.score},
          {"planned", r.planned},
          {"reachable", r.reachable},
          {"grasp_in_base", {r.grasp_in_base.x(), r.grasp_in_base.y(), r.grasp_in_base.z()}},
          {"outcome", r.outcome},
          {"cause", r.cause},
          {"cups_sealed", r.cups_sealed},
          {"perception_s", r.perception_s},
          {"planning_s", r.planning_s},
          {"motion_s", r.motion_s},
          {"cycle_s", r.cycle_s},
          {"nearest_plank", r.nearest_plank},
          {"te_mm", r.te_mm},
          {"re_deg", r.re_deg},
          {"recognised", r.recognised},
          {"success", r.success},
          {"held", r.held},
          {"obj_id", r.obj_id},
          {"photo_candidates", r.photo_candidates},
          {"photo_rejected", r.photo_rejected},
          {"photo_chosen", r.photo_chosen},
          {"photo_grasped", r.photo_grasped},
          {"add_mm", r.add_mm},
          {"verify", r.verify},
          {"views_searched", r.views_searched},
          {"chosen_view", r.chosen_view},
          {"approach_tilt_deg", r.approach_tilt_deg},
          {"pushes", r.pushes},
          {"push_detail", r.push_detail},
          {"photos_rejected_in_base", [&] {
             nlohmann::json list = nlohmann::json::array();
             for (const Vec3d& q : r.photos_rejected_in_base) list.push_back({q.x(), q.y(), q.z()});
             return list;
           }()}};
}

PickRecord RecordFromJson(const nlohmann::json& j, const std::string& context) {
  PickRecord r;
  try {
    r.pick = j.at("pick").get<int>();
    r.pile = j.at("pile").get<int>();
    r.method = j.at("method").get<std::string>();
    r.candidates = j.at("candidates").get<int>();
    r.score = j.at("score").get<double>();
    r.planned = j.at("planned").get<bool>();
    r.reachable = j.at("reachable").get<bool>();
    const auto& g = j.at("grasp_in_base");
    Require(g.is_array() && g.size() == 3, context, ": grasp_in_base must have 3 numbers");
    r.grasp_in_base = Vec3d(g[0].get<double>(), g[1].get<double>(), g[2].get<double>());
    r.outcome = j.at("outcome").get<std::string>();
    r.cause = j.at("cause").get<std::string>();
    r.cups_sealed = j.at("cups_sealed").get<int>();
    r.perception_s = j.at("perception_s").get<double>();
    r.planning_s = j.at("planning_s").get<double>();
    r.motion_s = j.at("motion_s").get<double>();
    r.cycle_s = j.at("cycle_s").get<double>();
    r.nearest_plank = j.at("nearest_plank").get<int>();
    r.te_mm = j.at("te_mm").get<double>();
    r.re_deg = j.at("re_deg").get<double>();
    r.recognised = j.at("recognised").get<bool>();
    r.success = j.at("success").get<bool>();
    r.held = j.at("held").get<int>();
    // Object-trial fields (absent in records written before them).
    r.obj_id = j.value("obj_id", 0);
    r.photo_candidates = j.value("photo_candidates", 0);
    r.photo_rejected = j.value("photo_rejected", 0);
    r.photo_chosen = j.value("photo_chosen", false);
    r.photo_grasped = j.value("photo_grasped", false);
    r.add_mm = j.value("add_mm", -1.0);
    r.verify = j.value("verify", std::string());
    r.views_searched = j.value("views_searched", 0);
    r.chosen_view = j.value("chosen_view", 0);
    r.approach_tilt_deg = j.value("approach_tilt_deg", 0.0);
    r.pushes = j.value("pushes", 0);
    r.push_detail = j.value("push_detail", std::string());
    if (j.contains("photos_rejected_in_base")) {
      const auto& list = j.at("photos_rejected_in_base");
      Require(list.is_array(), context, ": photos_rejected_in_base must be a list");
      for (const auto& q : list) {
        Require(q.is_array() && q.size() == 3, context, ": each photos_rejected_in_base entry must have 3 numbers");
        r.photos_rejected_in_base.emplace_back(q[0].get<double>(), q[1].get<double>(), q[2].get<double>());
      }
    }
  } catch (const nlohmann::json::exception& e) {
    Fail(context, ": not a pick record (", e.what(), ")");
  }
  return r;
}

std::vector<PickRecord> ReadRecords(const std::string& path) {
  std::ifstream in(path);
  Require(in.good(), path, ": cannot open the records file");
  std::vector<PickRecord> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(n);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {
      Fail(where, ": not JSON (", e.what(), ")");
    }
    out.push_back(RecordFromJson(j, where));
  }
  return out;
}

nlohmann::json SummaryToJson(const TrialSummary& s) {
  nlohmann::json outcomes = nlohmann::json::object();
  for (const auto& [k, v] : s.outcomes) outcomes[k] = v;
  return {{"method", s.method},
          {"picks", s.picks},
          {"successes", s.successes},
          {"recognised", s.recognised},
          {"detections", s.detections},
          {"piles", s.piles},
          {"pushes", s.pushes},
          {"recognition_rate", s.recognition_rate},
          {"grasp_success_rate", s.grasp_success_rate},
          {"grasps", s.grasps},
          {"success_per_grasp", s.success_per_grasp},
          {"photo_detections", s.photo_detections},
          {"photo_rejected", s.photo_rejected},
          {"photo_rejection_rate", s.photo_detections > 0
                                       ? nlohmann::json(static_cast<double>(s.photo_rejected) / s.photo_detections)
                                       : nlohmann::json(nullptr)},
          {"photos_grasped", s.photos_grasped},
          {"mean_cycle_s", s.mean_cycle_s},
          {"mean_perception_s", s.mean_perception_s},
          {"outcomes", outcomes}};
}

}  // namespace pickpose
