// Template definitions for pickpose/io/config.h.
#pragma once

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "pickpose/core/error.h"

namespace pickpose {
namespace detail {

// A value for an error message: never throws (invalid UTF-8 is replaced) and stays short.
inline std::string Show(const nlohmann::json& j) {
  std::string text = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (text.size() > 200) text = text.substr(0, 200) + "...";
  return text;
}

// Strict conversions: nlohmann's get<T>() would turn true into 1 or 2.5 into 2 silently.
inline bool StrictGet(const nlohmann::json& j, bool& out) {
  if (!j.is_boolean()) return false;
  out = j.get<bool>();
  return true;
}
inline bool StrictGet(const nlohmann::json& j, int& out) {
  double v = 0;
  if (j.is_number_integer()) {
    v = static_cast<double>(j.get<long long>());
  } else if (j.is_number_float() && std::floor(j.get<double>()) == j.get<double>()) {
    v = j.get<double>();  // 3.0 is an integer
  } else {
    return false;
  }
  if (v < -2147483648.0 || v > 2147483647.0) return false;
  out = static_cast<int>(v);
  return true;
}
inline bool StrictGet(const nlohmann::json& j, double& out) {
  if (!j.is_number()) return false;
  out = j.get<double>();
  return true;
}
inline bool StrictGet(const nlohmann::json& j, std::string& out) {
  if (!j.is_string()) return false;
  out = j.get<std::string>();
  return true;
}
inline bool StrictGet(const nlohmann::json& j, std::vector<double>& out) {
  if (!j.is_array()) return false;
  std::vector<double> v;
  for (const auto& x : j) {
    if (!x.is_number()) return false;
    v.push_back(x.get<double>());
  }
  out = std::move(v);
  return true;
}

template <class T>
void FromJsonVisitor::operator()(const char* name, T& value, const char*, const char*) {
  auto it = in->find(name);
  if (it == in->end()) return;
  ++used;
  T parsed = value;
  if (!StrictGet(*it, parsed)) {
    Fail(context, ".", name, ": expected a value like ", Show(nlohmann::json(value)), ", got ", Show(*it));
  }
  value = parsed;
}

struct NameVisitor {
  std::set<std::string>* names;
  template <class T>
  void operator()(const char* name, T&, const char*, const char*) { names->insert(name); }
};

}  // namespace detail

template <class Options>
void ApplyOptions(const nlohmann::json& section, Options& options, const std::string& context) {
  // Not Require(..., section.dump()): the message would be built (and could throw) on success too.
  if (!section.is_object()) Fail(context, ": expected an object of options, got ", detail::Show(section));
  std::set<std::string> names;
  detail::NameVisitor nv{&names};
  options.Visit(nv);
  for (auto it = section.begin(); it != section.end(); ++it) {
    if (!names.count(it.key())) {
      std::string known;
      for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
      Fail(context, ": unknown option '", it.key(), "' (known: ", known, ")");
    }
  }
  detail::FromJsonVisitor v{&section, context};
  options.Visit(v);
}

template <class Options>
void ApplyConfigSection(const nlohmann::json& config, const std::string& section, Options& options,
                        const std::string& file) {
  if (!config.is_object()) Fail(file, ": expected an object of sections, got ", detail::Show(config));
  auto it = config.find(section);
  if (it == config.end()) return;
  ApplyOptions(*it, options, file + ": " + section);
}

}  // namespace pickpose
