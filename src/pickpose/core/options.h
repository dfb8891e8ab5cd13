// pickpose/core/options.h: how options structs describe their fields.
//
// Every algorithm has one plain options struct with defaults in the struct and a member
//   template <class V> void Visit(V& v) { v("field", field, "unit", "what it does"); ... }
// listing its fields once. Generic code (pickpose/io/config.h) uses Visit to fill the struct
// from JSON/YAML config files and flags, and to print the defaults with units
// (`pickpose config --print`), so defaults and documentation never drift apart.
// Fields may be bool, int, double, std::string or std::vector<double>.
// Each struct also has `std::string Check() const`: empty when valid, else what is wrong.
#pragma once

#include <string>

#include "pickpose/core/error.h"

namespace pickpose {

// Throws pickpose::Error("<context>: <what Check() said>") when options are invalid.
template <class Options>
void RequireValid(const Options& options, const std::string& context) {
  const std::string why = options.Check();
  if (!why.empty()) throw Error(context + ": " + why);
}

}  // namespace pickpose
