// A subcommand of the omnilux binary (docs/DESIGN.md §8).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace omnilux {

class Command {
 public:
  virtual ~Command() = default;
  // Declares the subcommand's options on its CLI11 app, which is already named and
  // described.
  virtual void configure(CLI::App& app) = 0;
  // Runs after a successful parse and returns the exit status: 0 success, 2 bad usage or
  // bad input, 1 failure at run time. May throw omnilux::Error; the CLI maps its code.
  virtual int run() = 0;
};

struct CommandInfo {
  std::string name;
  std::string summary;
  std::function<std::unique_ptr<Command>()> make;  // null: not built yet
};

// Every subcommand, in the order `omnilux --help` lists them.
const std::vector<CommandInfo>& command_table();

// The factories of the commands that exist, one per file in cli/commands/.
std::unique_ptr<Command> make_bench_command();
std::unique_ptr<Command> make_calibrate_command();
std::unique_ptr<Command> make_cameras_command();
std::unique_ptr<Command> make_check_config_command();
std::unique_ptr<Command> make_composite_command();
std::unique_ptr<Command> make_hdr_command();
std::unique_ptr<Command> make_map_command();
std::unique_ptr<Command> make_probe_command();
std::unique_ptr<Command> make_record_command();
std::unique_ptr<Command> make_run_command();
std::unique_ptr<Command> make_sim_command();

}  // namespace omnilux
