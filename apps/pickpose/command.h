// apps/pickpose/command.h: how the CLI's subcommands register themselves.
//
// Each cmd_<domain>.cpp defines its subcommands with a static RegisterCommand; main.cpp only
// builds the CLI11 app from the registry, runs it and turns errors into messages and exit codes.
// Subcommands only parse flags, fill the library's options structs and call the library.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace pickpose::app {

// Several specs may share a name: the subcommand is made once and each setup adds its own
// subcommands to it (e.g. `calibrate ppf` and `calibrate handeye`).
struct CommandSpec {
  std::string name;
  std::string description;
  // Adds options to `sub` and sets its callback.
  std::function<void(CLI::App& sub)> setup;
  int order = 100;  // position in --help
};

std::vector<CommandSpec>& CommandRegistry();

struct RegisterCommand {
  RegisterCommand(CommandSpec spec) { CommandRegistry().push_back(std::move(spec)); }
};

// Thread count chosen with the global --threads option (0 = library default: all cores).
int RequestedThreads();
// Whether --threads was given (it then overrides a config file's thread counts).
bool ThreadsGiven();

}  // namespace pickpose::app
