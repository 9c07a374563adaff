// omnilux check-config: validate a config file as `run` and a reload do, print the
// effective configuration.
#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>

#include "app/sato_pipeline.h"
#include "cli/command.h"
#include "config/loader.h"
#include "runtime/files_output.h"

namespace omnilux {
namespace {

class CheckConfigCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("file", file_, "Config file (TOML)");
    app.add_flag("--quiet,-q", quiet_, "Only validate; print nothing when valid");
    app.add_flag("--keys-only", keys_only_,
                 "Check the keys, not the files and folders they name (a config written away from its rig)");
    app.add_flag("--reference", reference_, "Print the reference of every config key (Markdown) and exit");
    app.footer(
        "Checks what `run` checks before it opens a camera: the keys, and (unless --keys-only) the files a "
        "rebuild reads (recordings, meshes, calibration and response files) and the output folders.\n"
        "Exit status: 0 valid, 2 invalid (one line per problem: FILE:LINE:COL: key.path: reason).");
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
    if (!keys_only_ && !files_ok(*load.config)) return 2;
    if (!quiet_) std::cout << to_toml(*load.config);
    return 0;
  }

 private:
  // What a rebuild turns the config into, made by the same functions `run` and a reload
  // use, so a config check-config accepts is one the daemon accepts. Says why not on stderr.
  bool files_ok(const RigConfig& config) const {
    const RigConfig resolved = with_resolved_paths(config, file_);
    if (Result<std::unique_ptr<MapPipeline>> pipeline = make_sato_pipeline(resolved, file_); !pipeline) {
      std::fprintf(stderr, "%s: %s\n", file_.c_str(), pipeline.error().message.c_str());
      return false;
    }
    if (Status s = check_files_outputs(resolved, file_); !s) {
      std::fprintf(stderr, "%s\n", s.error().message.c_str());
      return false;
    }
    return true;
  }

  std::string file_;
  bool quiet_ = false;
  bool keys_only_ = false;
  bool reference_ = false;
};

}  // namespace

std::unique_ptr<Command> make_check_config_command() { return std::make_unique<CheckConfigCommand>(); }

}  // namespace omnilux
