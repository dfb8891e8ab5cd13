// pickpose/io/config.h: options structs from JSON/YAML config files, and their defaults printed.
//
// Works on any struct with a Visit member (see pickpose/core/options.h). A config file holds
// one object per section, e.g. {"icp": {"iterations_per_stage": 20}} in JSON or
//   icp:
//     iterations_per_stage: 20
// in YAML. Unknown keys and wrongly typed values are errors that name the file, section and key.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace pickpose {

// Reads a .json, .yaml or .yml file into JSON (YAML plain scalars become numbers, booleans or
// null by YAML 1.2's core schema; quoted ones stay strings). Throws Error naming the file.
nlohmann::json ReadConfigFile(const std::string& path);

namespace detail {
struct ToJsonVisitor {
  nlohmann::json* out;
  template <class T>
  void operator()(const char* name, T& value, const char*, const char*) { (*out)[name] = value; }
};
template <class Json = nlohmann::json>
struct DescribeVisitor {
  Json* out;
  template <class T>
  void operator()(const char* name, T& value, const char* unit, const char* doc) {
    (*out)[name] = {{"default", value}, {"unit", unit}, {"doc", doc}};
  }
};
struct FromJsonVisitor {
  const nlohmann::json* in;
  std::string context;
  int used = 0;
  template <class T>
  void operator()(const char* name, T& value, const char*, const char*);
};
}  // namespace detail

template <class Options>
nlohmann::json OptionsToJson(Options options) {
  nlohmann::json j = nlohmann::json::object();
  detail::ToJsonVisitor v{&j};
  options.Visit(v);
  return j;
}

// {"field": {"default": ..., "unit": ..., "doc": ...}, ...}
template <class Options>
nlohmann::json DescribeOptions(Options options) {
  nlohmann::json j = nlohmann::json::object();
  detail::DescribeVisitor<nlohmann::json> v{&j};
  options.Visit(v);
  return j;
}

// The same, with the fields in the order Visit lists them (for printing).
template <class Options>
nlohmann::ordered_json DescribeOptionsOrdered(Options options) {
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  detail::DescribeVisitor<nlohmann::ordered_json> v{&j};
  options.Visit(v);
  return j;
}

// Overrides the fields present in `section` (a JSON object); throws Error naming `context`
// (e.g. "cell.yaml: icp") for unknown keys or wrong types.
template <class Options>
void ApplyOptions(const nlohmann::json& section, Options& options, const std::string& context);
// Values must have the field's type: booleans for bool, integers (or 3.0) for int, numbers for
// double, strings for std::string, arrays of numbers for std::vector<double>.

// Applies config[section] when the config file has that section (context "<file>: <section>").
template <class Options>
void ApplyConfigSection(const nlohmann::json& config, const std::string& section, Options& options,
                        const std::string& file);

}  // namespace pickpose

#include "pickpose/io/config_impl.h"
