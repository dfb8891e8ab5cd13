// Config files: JSON through nlohmann::json, YAML through yaml-cpp converted to the same JSON
// (plain scalars become numbers, booleans or null as YAML 1.2's core schema says; quoted
// scalars stay strings), so a .yaml and a .json with the same content give the same options.
#include "pickpose/io/config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/io/file_util.h"

namespace pickpose {
namespace {

using nlohmann::json;

bool IsOneOf(const std::string& s, std::initializer_list<const char*> options) {
  return std::any_of(options.begin(), options.end(), [&](const char* o) { return s == o; });
}

// YAML 1.2 core schema resolution of a plain (unquoted) scalar.
json PlainScalar(const std::string& s) {
  if (IsOneOf(s, {"", "~", "null", "Null", "NULL"})) return nullptr;
  if (IsOneOf(s, {"true", "True", "TRUE"})) return true;
  if (IsOneOf(s, {"false", "False", "FALSE"})) return false;
  std::int64_t i = 0;
  if (io_detail::ParseInt64(s, &i)) return i;
  if (IsOneOf(s, {".inf", ".Inf", ".INF", "+.inf", "+.Inf", "+.INF"})) return std::numeric_limits<double>::infinity();
  if (IsOneOf(s, {"-.inf", "-.Inf", "-.INF"})) return -std::numeric_limits<double>::infinity();
  if (IsOneOf(s, {".nan", ".NaN", ".NAN"})) return std::numeric_limits<double>::quiet_NaN();
  double d = 0;
  // Only decimal text: "nan", "inf" or "infinity" without the dot are strings in YAML.
  const bool has_digit = std::any_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
  if (has_digit && s.find_first_not_of("0123456789+-.eE") == std::string::npos && io_detail::ParseDouble(s, &d))
    return d;
  return s;
}

json YamlToJson(const YAML::Node& node, const std::string& path) {
  switch (node.Type()) {
    case YAML::NodeType::Undefined:
    case YAML::NodeType::Null:
      return nullptr;
    case YAML::NodeType::Scalar:
      // yaml-cpp tags quoted scalars "!" and plain ones "?".
      if (node.Tag() == "!") return node.Scalar();
      return PlainScalar(node.Scalar());
    case YAML::NodeType::Sequence: {
      json a = json::array();
      for (const auto& item : node) a.push_back(YamlToJson(item, path));
      return a;
    }
    case YAML::NodeType::Map: {
      json o = json::object();
      for (const auto& kv : node) {
        Require(kv.first.IsScalar(), path, ": line ", kv.first.Mark().line + 1, ": map keys must be plain text");
        const std::string key = kv.first.Scalar();
        Require(!o.contains(key), path, ": line ", kv.first.Mark().line + 1, ": key '", key, "' appears twice");
        o[key] = YamlToJson(kv.second, path);
      }
      return o;
    }
  }
  return nullptr;
}

}  // namespace

nlohmann::json ReadConfigFile(const std::string& path) {
  const std::string ext = io_detail::Extension(path);
  Require(ext == "json" || ext == "yaml" || ext == "yml", path,
          ": unknown config file extension (.json, .yaml or .yml expected)");
  const std::string text = io_detail::ReadFileBytes(path);
  if (ext == "json") {
    try {
      return json::parse(text);
    } catch (const json::exception& e) {
      Fail(path, ": malformed JSON: ", e.what());
    }
  }
  try {
    const YAML::Node root = YAML::Load(text);
    json j = YamlToJson(root, path);
    if (j.is_null()) j = json::object();  // an empty file
    // YAML, unlike the JSON parser, accepts any bytes in strings; nlohmann's dump() throws on
    // invalid UTF-8 later (in an error message, say). Found by fuzz_config.
    try {
      (void)j.dump();
    } catch (const json::exception&) {
      Fail(path, ": not valid UTF-8 text (a key or string holds bytes that are no UTF-8)");
    }
    return j;
  } catch (const YAML::Exception& e) {
    Fail(path, ": malformed YAML at line ", e.mark.line + 1, ", column ", e.mark.column + 1, ": ", e.msg);
  }
}

}  // namespace pickpose
