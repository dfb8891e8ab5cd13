// Template definitions for pickpose/io/config.h.
#pragma once

#include <set>

#include "pickpose/core/error.h"

namespace pickpose {
namespace detail {

template <class T>
void FromJsonVisitor::operator()(const char* name, T& value, const char*, const char*) {
  auto it = in->find(name);
  if (it == in->end()) return;
  ++used;
  try {
    T parsed = it->template get<T>();
    value = parsed;
  } catch (const nlohmann::json::exception&) {
    Fail(context, ".", name, ": expected a value like ", nlohmann::json(value).dump(), ", got ",
         it->dump());
  }
}

struct NameVisitor {
  std::set<std::string>* names;
  template <class T>
  void operator()(const char* name, T&, const char*, const char*) { names->insert(name); }
};

}  // namespace detail

template <class Options>
void ApplyOptions(const nlohmann::json& section, Options& options, const std::string& context) {
  Require(section.is_object(), context, ": expected an object of options, got ", section.dump());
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

}  // namespace pickpose
