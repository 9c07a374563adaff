// omnilux bench: one stage's speed-against-error benchmark.
#include <cstdio>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>

#include "bench/bench.h"
#include "cli/cli_checks.h"
#include "cli/command.h"
#include "core/strings.h"

namespace omnilux {
namespace {

class BenchCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("stage", stage_, "Stage to benchmark (see --list)");
    app.add_option("--json", options_.json_file, "Write the rows as JSON to this file");
    app.add_option("--plot", options_.plot_file, "Draw time against error as a PNG");
    app.add_option("--scene", options_.scene_file, "Simulated scene file (default: the lab)");
    app.add_option("--scenes", options_.scenes_dir, "bench scenes: the folder of scene files (default: config/scenes)");
    app.add_flag("--quick", options_.quick, "Reduced run for CI");
    app.add_option("--repeats", options_.repeats, "Timed runs per row (0: the stage's default)")
        ->check(within(0, kMaxCliCount));
    app.add_flag("--list", list_, "List the stages and exit");
    std::string footer = "Stages:";
    for (const auto& s : bench::stages()) footer += "\n  " + s.name + "  " + s.summary;
    if (bench::stages().empty()) footer += " none in this build";
    app.footer(footer);
  }

  int run() override {
    if (list_) {
      for (const auto& s : bench::stages()) std::cout << s.name << "\t" << s.summary << "\n";
      return 0;
    }
    std::vector<std::string> names;
    for (const auto& s : bench::stages()) names.push_back(s.name);
    const bench::Stage* stage = nullptr;
    for (const auto& s : bench::stages()) {
      if (s.name == stage_) stage = &s;
    }
    if (!stage) {
      std::fprintf(stderr, "omnilux bench: unknown stage '%s'%s (stages: %s)\n", stage_.c_str(),
                   did_you_mean(stage_, names).c_str(), names.empty() ? "none" : join(names, ", ").c_str());
      return 2;
    }
    const bench::Report report = stage->run(options_);
    std::cout << report.table();
    if (!options_.json_file.empty()) {
      std::ofstream out(options_.json_file);
      out << report.to_json().dump(2) << "\n";
      if (!out) {
        std::fprintf(stderr, "omnilux bench: %s: cannot write the JSON report\n", options_.json_file.c_str());
        return 1;
      }
    }
    if (!options_.plot_file.empty()) report.write_plot(options_.plot_file);
    return 0;
  }

 private:
  std::string stage_;
  bench::Options options_;
  bool list_ = false;
};

}  // namespace

std::unique_ptr<Command> make_bench_command() { return std::make_unique<BenchCommand>(); }

}  // namespace omnilux
