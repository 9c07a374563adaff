// omnilux check-config: validate a config file, print the effective configuration.
#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>

#include "cli/command.h"
#include "config/loader.h"

namespace omnilux {
namespace {

class CheckConfigCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("file", file_, "Config file (TOML)");
    app.add_flag("--quiet,-q", quiet_, "Only validate; print nothing when valid");
    app.add_flag("--reference", reference_, "Print the reference of every config key (Markdown) and exit");
    app.footer("Exit status: 0 valid, 2 invalid (one line per problem: FILE:LINE:COL: key.path: reason).");
  }

  int run() override {
    if (reference_) {
      std::cout << config_reference_markdown();
      return 0;
    }
    if (file_.empty()) {
      std::fprintf(stderr, "omnilux check-config: a config file is required (see --help)\n");
      return 2;
    }
    const ConfigLoad load = load_config_file(file_);
    if (!load.ok()) {
      std::cerr << load.report();
      return 2;
    }
    if (!quiet_) std::cout << to_toml(*load.config);
    return 0;
  }

 private:
  std::string file_;
  bool quiet_ = false;
  bool reference_ = false;
};

}  // namespace

std::unique_ptr<Command> make_check_config_command() { return std::make_unique<CheckConfigCommand>(); }

}  // namespace omnilux
