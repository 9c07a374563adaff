#include "runtime/service.h"

#include <signal.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <thread>

#include <fmt/format.h>

#include "config/loader.h"
#include "core/atomic_file.h"
#include "core/log.h"
#include "runtime/daemon.h"
#include "runtime/state_store.h"
#include "runtime/window_output.h"

namespace omnilux {

namespace {

using Clock = std::chrono::steady_clock;

std::shared_ptr<spdlog::logger> logger() {
  static const auto log = module_logger("daemon");
  return log;
}

sigset_t handled_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGHUP);
  return set;
}

// The next handled signal within `timeout`, or 0.
int wait_signal(const sigset_t& set, std::chrono::milliseconds timeout) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(timeout.count() / 1000);
  ts.tv_nsec = static_cast<long>((timeout.count() % 1000) * 1'000'000);
  const int sig = sigtimedwait(&set, nullptr, &ts);
  return sig > 0 ? sig : 0;
}

const OutputOptions* window_options(const RigConfig& config) {
  for (const OutputOptions& o : config.outputs) {
    if (o.kind == OutputKind::kWindow) return &o;
  }
  return nullptr;
}

std::unique_ptr<WindowOutput> open_window(const RigConfig& config, ErrorLog& errors) {
  const OutputOptions* o = window_options(config);
  if (!o) return nullptr;
  Result<std::unique_ptr<WindowOutput>> window = WindowOutput::open(*o);
  if (!window) {
    errors.report("output window", window.error().message + "; running without it");
    return nullptr;
  }
  return std::move(window).value();
}

// The end of a bounded run (--frames): the last composite written to the files outputs,
// the status as report.json in the state folder, and a few lines on stdout saying what
// was done and where everything is.
void report_bounded_run(Daemon& daemon) {
  // A built map is saved after it is published: give the save time to end, so that the
  // report names the state it left.
  constexpr auto kSaveWait = std::chrono::seconds(20);
  // The builder's record of a build is written once its save has ended.
  const auto published = daemon.maps().current();
  for (const auto until = Clock::now() + kSaveWait; published && published->origin != "loaded" && Clock::now() < until;) {
    const MapBuilderStatus b = daemon.builder_status();
    if (b.last_ok && b.last_ok->generation >= published->generation) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const nlohmann::json status = daemon.status();
  const std::filesystem::path state_dir = status.value("state_dir", std::string());
  const std::filesystem::path report = state_dir / "report.json";
  if (Status s = write_file_atomically(report, status.dump(2) + "\n"); !s) {
    logger()->error("{}", s.error().message);
  }
  std::printf("omnilux run: done\n");
  const nlohmann::json& c = status["compositor"];
  std::printf("  composited  %llu frames (%llu with the map) at %.1f fps, latency p50 %.1f ms, p99 %.1f ms; "
              "dropped %llu\n",
              c.value("composites", 0ULL), c.value("with_layers", 0ULL), c.value("fps", 0.0),
              c["latency_ms"].value("p50", 0.0), c["latency_ms"].value("p99", 0.0),
              status["drops"].value("compositor_queue", 0ULL));
  const nlohmann::json& map = status["map"];
  if (map.is_object()) {
    const nlohmann::json& summary = map["summary"];
    const nlohmann::json stage_ms = summary.value("stage_ms", nlohmann::json::object());
    std::string stages;
    for (const auto& [name, ms] : stage_ms.items()) {
      if (name.find('.') == std::string::npos && ms.is_number()) stages += fmt::format(" {} {:.0f} ms,", name, ms.get<double>());
    }
    if (!stages.empty()) stages.pop_back();
    std::printf("  map         generation %llu (%s):%s\n", map.value("generation", 0ULL),
                map.value("origin", std::string()).c_str(), stages.c_str());
    if (summary.contains("map")) {
      const nlohmann::json& m = summary["map"];
      std::printf("              %d points, mean confidence %.3f, %zu warnings\n", m.value("points", 0),
                  m.value("mean_confidence", 0.0), m.value("warnings", nlohmann::json::array()).size());
    }
  }
  if (Result<std::vector<std::string>> written = daemon.save_composite(); written) {
    for (const std::string& f : *written) std::printf("  composite   %s\n", f.c_str());
  } else {
    std::printf("  composite   not written: %s\n", written.error().message.c_str());
  }
  const std::vector<StateGeneration> generations = StateStore(state_dir).generations();
  if (!generations.empty()) std::printf("  state       %s\n", generations.front().dir.string().c_str());
  std::printf("  report      %s\n", report.string().c_str());
  std::fflush(stdout);
}

}  // namespace

int serve(const ServeOptions& options) {
  // Before any thread exists, so that every thread inherits the mask and only
  // sigtimedwait() below sees these signals.
  const sigset_t signals = handled_signals();
  if (pthread_sigmask(SIG_BLOCK, &signals, nullptr) != 0) {
    std::fprintf(stderr, "omnilux run: cannot block signals\n");
    return 1;
  }

  const ConfigLoad load = load_config_file(options.config_file);
  if (!load.ok()) {
    std::cerr << load.report();
    return 2;
  }
  if (options.config_log_level) {
    if (auto level = parse_log_level(load.config->daemon.log_level)) spdlog::set_level(*level);
  }

  RuntimeOptions runtime;
  runtime.config_file = std::filesystem::absolute(options.config_file);
  runtime.max_frames = options.max_frames;
  RuntimeDependencies dependencies;
  dependencies.make_pipeline = options.make_pipeline;
  Daemon daemon(with_resolved_paths(*load.config, options.config_file), runtime, dependencies);
  if (Status s = daemon.start(); !s) {
    std::fprintf(stderr, "omnilux run: %s\n", s.error().message.c_str());
    daemon.stop(options.stop_budget);
    return exit_status(s.error().code);
  }
  logger()->info("running with {}{}", options.config_file.string(),
                 options.max_frames ? " until " + std::to_string(options.max_frames) + " frames are composited" : "");

  std::unique_ptr<WindowOutput> window = open_window(daemon.config(), daemon.errors());
  int status = 0;
  auto next_status_line = Clock::now();
  for (;;) {
    const int sig = wait_signal(signals, window ? std::chrono::milliseconds(10) : std::chrono::milliseconds(100));
    if (sig == SIGTERM || sig == SIGINT) {
      logger()->info("{} received", sig == SIGTERM ? "SIGTERM" : "SIGINT");
      break;
    }
    if (sig == SIGHUP) {
      logger()->info("SIGHUP received: reloading {}", options.config_file.string());
      const ConfigLoad next = load_config_file(options.config_file);
      if (!next.ok()) {
        std::string report = next.report();
        if (!report.empty() && report.back() == '\n') report.pop_back();
        daemon.reload_failed(report);
      } else {
        const RigConfig before = daemon.config();
        if (daemon.reload(with_resolved_paths(*next.config, options.config_file))) {
          const OutputOptions* was = window_options(before);
          const OutputOptions* now = window_options(daemon.config());
          if ((was == nullptr) != (now == nullptr) || (was && now && !(*was == *now))) {
            window.reset();
            window = open_window(daemon.config(), daemon.errors());
          }
        }
      }
    }
    if (daemon.finished()) {
      status = daemon.exit_status();
      if (status == 0 && options.max_frames > 0) report_bounded_run(daemon);
      if (status != 0) std::fprintf(stderr, "omnilux run: %s\n", daemon.exit_reason().c_str());
      break;
    }
    if (window && !window->update(daemon.composites().latest())) {
      logger()->info("the window was closed; the daemon goes on without it");
      window.reset();
    }
    if (Clock::now() >= next_status_line) {
      next_status_line = Clock::now() + std::chrono::seconds(10);
      daemon.notifier().status(daemon.status_line());
    }
  }

  window.reset();
  const bool in_time = daemon.stop(options.stop_budget);
  if (!in_time) {
    // A thread is stuck in a driver or library call: leave without unwinding it.
    spdlog::shutdown();
    std::fflush(nullptr);
    std::_Exit(status);
  }
  return status;
}

}  // namespace omnilux
