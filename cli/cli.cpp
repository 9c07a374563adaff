#include "cli/cli.h"

#include <cstdio>
#include <iostream>
#include <map>

#include <CLI/CLI.hpp>

#include "cli/command.h"
#include "core/error.h"
#include "core/log.h"
#include "sim/sim_backend.h"
#include "omnilux/build_config.h"

namespace omnilux {

const std::vector<CommandInfo>& command_table() {
  static const std::vector<CommandInfo> table = {
      {"run", "Run the daemon: live capture, background map rebuilds, live composite.", make_run_command},
      {"sim", "Render a recording of the simulated lab rig, with ground truth.", make_sim_command},
      {"cameras", "List the cameras each backend sees, with their exposure and gain ranges.", make_cameras_command},
      {"record",
       "Record viewport frames, calibration views, a calibration frame and fisheye brackets from the configured "
       "cameras.",
       make_record_command},
      {"calibrate", "Calibrate the viewport camera from a board image or from point correspondences (Tsai).",
       make_calibrate_command},
      {"hdr", "Recover the response curve and merge a shutter bracket into an HDR image.", make_hdr_command},
      {"map", "Build the radiance map from the two HDR fisheye images of a recording.", make_map_command},
      {"composite", "Composite the virtual objects into a recorded viewport frame.", make_composite_command},
      {"probe", "Render the radiance map as an equirectangular environment map seen from a point.", make_probe_command},
      {"bench", "Run a speed-against-error benchmark of one stage.", make_bench_command},
      {"check-config", "Validate a config file and print the effective configuration.", make_check_config_command},
  };
  return table;
}

namespace {

// A subcommand whose capability is not in this build: it says so and fails.
class NotBuiltCommand : public Command {
 public:
  explicit NotBuiltCommand(std::string name) : name_(std::move(name)) {}
  void configure(CLI::App& app) override {
    app.footer("This subcommand is not implemented in omnilux " OMNILUX_VERSION " yet.");
    app.allow_extras();
  }
  int run() override {
    std::fprintf(stderr, "omnilux %s: not implemented in omnilux %s yet\n", name_.c_str(), OMNILUX_VERSION);
    return 1;
  }

 private:
  std::string name_;
};

}  // namespace

int run_cli(int argc, char** argv) {
  CLI::App app{"omnilux: measured-light AR compositing for a mounted capture rig", "omnilux"};
  app.require_subcommand(1, 1);
  app.fallthrough();  // global options such as --log-level also after the subcommand
  app.set_version_flag("--version", OMNILUX_VERSION);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "Log level: trace, debug, info, warn, error, critical, off")
      ->check(CLI::IsMember(log_level_names()));

  std::map<CLI::App*, std::unique_ptr<Command>> commands;
  for (const CommandInfo& info : command_table()) {
    CLI::App* sub = app.add_subcommand(info.name, info.summary);
    std::unique_ptr<Command> command =
        info.make ? info.make() : std::unique_ptr<Command>(new NotBuiltCommand(info.name));
    command->configure(*sub);
    commands.emplace(sub, std::move(command));
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int status = app.exit(e);
    return status == 0 ? 0 : 2;
  }

  init_logging(*parse_log_level(log_level));
  register_sim_backend();  // drivers/ cannot see sim/: every subcommand gets `driver = "sim"` here
  for (auto& [sub, command] : commands) {
    if (!sub->parsed()) continue;
    try {
      return command->run();
    } catch (const Error& e) {
      std::fprintf(stderr, "omnilux %s: %s\n", sub->get_name().c_str(), e.what());
      return exit_status(e.code());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "omnilux %s: %s\n", sub->get_name().c_str(), e.what());
      return 1;
    }
  }
  return 2;  // unreachable: require_subcommand(1, 1)
}

}  // namespace omnilux
