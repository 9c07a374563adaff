// omnilux run: the daemon.
#include <CLI/CLI.hpp>

#include "app/sato_pipeline.h"
#include "cli/command.h"
#include "runtime/service.h"

namespace omnilux {
namespace {

class RunCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app_ = &app;
    app.add_option("--config,-c", config_file_, "Rig config file (TOML)")->required();
    app.add_option("--frames", frames_,
                   "Exit after this many frames composited with the map, outputs written (0: run until stopped)")
        ->check(CLI::NonNegativeNumber);
    app.footer(
        "Signals: SIGTERM/SIGINT stop within 2 s (exit 0); SIGHUP reloads the config, keeping the running one "
        "when the file has problems.\nExit status: 0 stopped or done, 1 failure at run time, 2 bad config.");
  }

  int run() override {
    ServeOptions options;
    options.config_file = config_file_;
    options.max_frames = frames_;
    // --log-level on the command line wins over the config's.
    options.config_log_level = app_->get_parent() == nullptr || app_->get_parent()->count("--log-level") == 0;
    options.make_pipeline = make_sato_pipeline;
    return serve(options);
  }

 private:
  CLI::App* app_ = nullptr;
  std::string config_file_;
  std::uint64_t frames_ = 0;
};

}  // namespace

std::unique_ptr<Command> make_run_command() { return std::make_unique<RunCommand>(); }

}  // namespace omnilux
