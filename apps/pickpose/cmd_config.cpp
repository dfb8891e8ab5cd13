// `pickpose config`: prints every options struct's defaults with units, and checks config files.
#ifdef PICKPOSE_HAS_IO

#include <iostream>
#include <set>
#include <string>
#include <vector>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/io/config.h"

#ifdef PICKPOSE_HAS_GEOMETRY
#include "pickpose/geometry/icp.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/geometry/segmentation.h"
#endif
#ifdef PICKPOSE_HAS_EVAL
#include "pickpose/eval/evaluate.h"
#include "pickpose/eval/refine.h"
#endif
#ifdef PICKPOSE_HAS_PPF
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/interpretation.h"
#include "pickpose/ppf/model.h"
#endif
#ifdef PICKPOSE_HAS_GRASP
#include "pickpose/grasp/suction.h"
#endif
#ifdef PICKPOSE_HAS_TRIAL
#include "pickpose/trial/plank_trial.h"
#endif
#ifdef PICKPOSE_HAS_JUDGE
#include "pickpose/judge/judge.h"
#endif
#ifdef PICKPOSE_HAS_SIM
#ifdef PICKPOSE_HAS_LPPPF
#include "pickpose/lpppf/appearance.h"
#include "pickpose/lpppf/lpi.h"
#include "pickpose/lpppf/lpppf.h"
#include "pickpose/lpppf/outline.h"
#endif
#include "pickpose/sim/content.h"
#include "pickpose/sim/generator.h"
#include "pickpose/sim/physics.h"
#endif
#ifdef PICKPOSE_HAS_CALIB
#include "pickpose/calib/calibrate.h"
#ifdef PICKPOSE_CALIB_SIM
#include "pickpose/calib/sim_captures.h"
#endif
#endif

namespace pickpose::app {
namespace {

using nlohmann::ordered_json;

// One config-file section: its name, and how to describe and check its options struct.
struct OptionsSection {
  const char* name;
  ordered_json (*describe)();
  void (*check)(const nlohmann::json& section, const std::string& context);
};

template <class Options>
ordered_json Describe() { return DescribeOptionsOrdered(Options{}); }

template <class Options>
void CheckSection(const nlohmann::json& section, const std::string& context) {
  Options options;
  ApplyOptions(section, options, context);
  RequireValid(options, context);
}

template <class Options>
OptionsSection Section(const char* name) { return {name, &Describe<Options>, &CheckSection<Options>}; }

// For sections whose Check() also needs run-time arguments given on the command line (e.g. the
// models folder of `sim objects`): --check verifies keys and types only.
template <class Options>
void CheckSectionKeys(const nlohmann::json& section, const std::string& context) {
  Options options;
  ApplyOptions(section, options, context);
}
template <class Options>
OptionsSection SectionKeysOnly(const char* name) { return {name, &Describe<Options>, &CheckSectionKeys<Options>}; }

// THE table of options structs that config files can set, in the order they are printed.
// To add yours: include its header above under your module's PICKPOSE_HAS_<MODULE> guard and
// add one line `Section<YourOptions>("section_name"),` under the same guard below. The section
// name is the key your command reads with ApplyConfigSection(config, "section_name", ...).
const std::vector<OptionsSection>& Sections() {
  static const std::vector<OptionsSection> sections = {
#ifdef PICKPOSE_HAS_GEOMETRY
      Section<OrganizedNormalOptions>("organized_normals"),
      Section<PlaneRansacOptions>("plane_ransac"),
      Section<EuclideanClusterOptions>("euclidean_cluster"),
      Section<IcpOptions>("icp"),
#endif
#ifdef PICKPOSE_HAS_EVAL
      Section<EvalOptions>("eval"),
      Section<RefineOptions>("refine"),
#endif
#ifdef PICKPOSE_HAS_PPF
      Section<PpfModelOptions>("ppf_model"),
      Section<PpfOptions>("ppf"),
      Section<InterpretationOptions>("interpretation"),
#endif
#ifdef PICKPOSE_HAS_LPPPF
      Section<LpppfMatchOptions>("lpppf_match"),
      Section<OutlineRefineOptions>("lpppf_outline"),
      Section<LpiOptions>("lpi"),
      Section<AppearanceOptions>("lpppf_appearance"),
#endif
#ifdef PICKPOSE_HAS_JUDGE
      Section<SliceJudgeOptions>("judge_slices"),
      Section<AgreementJudgeOptions>("judge_agreement"),
#endif
#ifdef PICKPOSE_HAS_SIM
      Section<PhysicsOptions>("sim_physics"),
      Section<PlankSceneOptions>("sim_planks"),
      Section<PlankOptions>("plank"),
      Section<WoodOptions>("wood"),
      SectionKeysOnly<ObjectSceneOptions>("sim_objects"),
#endif
#ifdef PICKPOSE_HAS_GRASP
      Section<SuctionGripper>("suction_gripper"),
      Section<SuctionPlanOptions>("suction_plan"),
#endif
#ifdef PICKPOSE_HAS_TRIAL
      Section<PlankCellOptions>("trial_cell"),
      Section<PlankControllerOptions>("trial_controller"),
      Section<SuctionRunOptions>("suction_run"),
      Section<LinkCheckOptions>("arm_links"),
      Section<PushOptions>("push"),
      Section<PushRunOptions>("push_run"),
#endif
#ifdef PICKPOSE_HAS_CALIB
      Section<CornerDetectionOptions>("calib_corners"),
      Section<HandEyeOptions>("handeye"),
      Section<HandEyeRefineOptions>("handeye_refine"),
#ifdef PICKPOSE_CALIB_SIM
      Section<SimCalibOptions>("sim_calib"),
#endif
#endif
  };
  return sections;
}

// YAML that is itself a valid config file: values as JSON scalars / flow sequences (valid YAML),
// unit and doc as comments.
void PrintYaml(std::ostream& out) {
  out << "# pickpose defaults: `pickpose config --print --format yaml > my.yaml`, edit, pass --config my.yaml\n";
  for (const OptionsSection& s : Sections()) {
    out << s.name << ":\n";
    const ordered_json d = s.describe();
    for (auto it = d.begin(); it != d.end(); ++it) {
      const auto& f = it.value();
      out << "  " << it.key() << ": " << f["default"].dump() << "  # [" << f["unit"].get<std::string>() << "] "
          << f["doc"].get<std::string>() << "\n";
    }
  }
}

void PrintJson(std::ostream& out) {
  ordered_json all = ordered_json::object();
  for (const OptionsSection& s : Sections()) all[s.name] = s.describe();
  out << all.dump(2) << "\n";
}

void CheckFile(const std::string& path, std::ostream& out) {
  const nlohmann::json config = ReadConfigFile(path);
  Require(config.is_object(), path, ": expected sections (an object), got ", config.dump());
  std::set<std::string> known;
  for (const OptionsSection& s : Sections()) known.insert(s.name);
  known.insert("calibration_report");  // written by `calibrate ppf` beside its "ppf" section; read by nothing
  for (auto it = config.begin(); it != config.end(); ++it) {
    if (!known.count(it.key())) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      Fail(path, ": unknown section '", it.key(), "' (known: ", list, ")");
    }
  }
  for (const OptionsSection& s : Sections()) {
    auto it = config.find(s.name);
    if (it != config.end()) s.check(*it, path + ": " + s.name);
  }
  out << path << ": OK (" << config.size() << " section" << (config.size() == 1 ? "" : "s") << ")\n";
}

struct ConfigArgs {
  bool print = false;
  std::string format = "yaml";
  std::string check;
};

const RegisterCommand kConfig({
    "config",
    "print the defaults of every options struct with units, or check a config file",
    [](CLI::App& sub) {
      auto args = std::make_shared<ConfigArgs>();
      sub.footer(
          "Examples:\n"
          "  pickpose config --print                   defaults as YAML (a valid config file)\n"
          "  pickpose config --print --format json     defaults with unit and doc per field\n"
          "  pickpose config --check cell.yaml         unknown sections/keys or wrong types are errors");
      auto* print = sub.add_flag("--print", args->print, "print every options struct's defaults with units");
      sub.add_option("--format", args->format, "output format of --print")
          ->check(CLI::IsMember({"yaml", "json"}))
          ->capture_default_str();
      auto* check = sub.add_option("--check", args->check, "config file (.json, .yaml, .yml) to validate");
      print->excludes(check);
      sub.callback([args, &sub]() {
        if (!args->check.empty()) {
          CheckFile(args->check, std::cout);
        } else if (args->print) {
          if (args->format == "json") PrintJson(std::cout);
          else PrintYaml(std::cout);
        } else {
          std::cout << sub.help();
        }
      });
    },
    90,
});

}  // namespace
}  // namespace pickpose::app

#endif  // PICKPOSE_HAS_IO
