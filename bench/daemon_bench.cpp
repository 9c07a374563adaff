// omnilux bench daemon: the whole daemon on a replayed simulated rig — the live
// latency from a frame's arrival to its composite at the viewport's 30 fps, the wall
// time of a rebuild (calibration kept, HDR merge, stereo map, layers), and how soon a
// change of light reaches the composite.
//
// The rig is a recording of the scene (the default lab, 1280 × 960 viewport, 1024²
// fisheye) rendered by the simulator into a temporary folder, replayed at its recorded
// rate, with the lab's two test objects on the table. Rows:
//   rebuild           wall time of each map build (the first also calibrates); params:
//                     its stage_ms and the render's parts
//   live-composite    latency p50 (time_ms) and p99 with the map's layers applied, and
//                     the control API's GET /status time, asked every 100 ms
//   live-composite-slow-clients  the same with 50 slow clients (loopback) holding
//                     connections to the control API, each trickling a header that never
//                     ends and connecting again when refused; for at least 1.5 header
//                     deadlines; the refusals by reason
//   live-composite-two-consoles  the same with two web consoles open, each as the page
//                     loads and polls: the map's six images once, the MJPEG stream of
//                     the composites at the http output's 15 fps, /status every second
//                     and /history.json every two; error.p99_ratio: its p99 over the
//                     live-composite row's (the same rig, the same run, no console)
//   live-composite-rebuilding  the same while a rebuild runs beside it
//   live-passthrough  the same daemon without a map: frames shown as they come (the peer:
//                     what conversion, queueing and the sinks cost without compositing)
//   light-change      config/scenes/lab_lights_off.toml replayed: two strips switch off
//                     while the daemon runs, its light meter triggers a rebuild, which
//                     relights the layers in use at once, then renders them in full.
//                     time_ms: from the end of that build's bracket capture to the first
//                     composite on show under the new light (the relit one; the full one,
//                     with params.relit false, when the relight was refused); errors: the
//                     relit and the rebuilt state against the truth of the new light.
#include "bench/daemon_bench.h"

#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "app/frame_convert.h"
#include "app/sato_pipeline.h"
#include "bench/bench_rig.h"
#include "bench/scenes_bench.h"
#include "bench/stages.h"
#include "core/error.h"
#include "drivers/recording.h"
#include "drivers/replay_camera.h"
#include "render/composite_metrics.h"
#include "render/compositor.h"
#include "render/layers.h"
#include "render/object_mesh.h"
#include "runtime/daemon.h"
#include "runtime/latency_stats.h"
#include "sim/rig_cameras.h"
#include "sim/scene_loader.h"
#include "sim/sim_recording.h"
#include "sim/sim_rig.h"
#include "sim/sim_scene.h"
#include "sim/truth_lighting.h"

namespace omnilux::bench {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// The viewport camera's frame rate the latency is measured at.
constexpr double kLiveFps = 30;
// The live frames a rebuild must run beside for its row: a second's worth.
constexpr std::uint64_t kMinRebuildingComposites = 30;

// The light-change row's scene, in default_scenes_dir() (or --scenes DIR).
constexpr const char* kLightChangeScene = "lab_lights_off.toml";
// --quick runs it at this scale per side (a 640 x 480 viewport, a 512² fisheye): the
// truth of the new light then renders in about a quarter of its 55 s at full size.
constexpr double kQuickLightChangeScale = 0.5;
// At full size the daemon's first build (calibration and a 1280 x 960 render included)
// takes 15 to 60 s on 2 cores, up to past the scene's switch at 25 s: the bench moves
// the change to this, so that it meets a daemon with a map and a light meter's baseline.
constexpr double kFullSizeSwitchS = 75;
// The longest the bench waits for a build to end, and for the first composite with a
// published state.
constexpr auto kBuildTimeout = 15min;
constexpr auto kShownTimeout = 30s;
// After the switch, how long the light meter has to trigger a rebuild (its readings
// every [metering] interval, two confirmations) before the bench asks for one.
constexpr auto kDetectTimeout = 60s;
// The light meter's threshold for the row: switching two of the lab's six strips off
// moves the metering frame's mean log-radiance by 0.125, below the default 0.2.
constexpr double kLightChangeThreshold = 0.1;
// How often the bench looks at the daemon while it waits: fine enough to catch the
// interim state, which stays in use for the whole full render.
constexpr auto kPoll = 10ms;

// The control API of the live rows that ask it: loopback, any free port.
constexpr const char* kLiveHttpListen = "127.0.0.1:8480";
// How often those rows ask for /status: as a monitor might, often enough for a p99 over
// a few seconds.
constexpr auto kStatusInterval = 100ms;
// A /status answer later than this counts as failed.
constexpr auto kStatusTimeout = 10s;
// The slow-clients row: as many slow clients as the tester's slowloris, within the
// server's 64 connections so that the bench's own requests are served.
constexpr int kSlowClients = 50;
// Each slow client sends a byte this often: a header that never ends, far slower than
// any real client sends one.
constexpr auto kSlowByteInterval = 100ms;
// The slow-clients row runs at least this many of the server's header deadlines, so that
// it sees the slow clients refused and connecting again.
constexpr double kSlowClientsDeadlines = 1.5;
// The console rows: as many consoles as a lab might keep open on one rig, each polling
// as web/console.js does, the stream at the example config's rate.
constexpr int kConsoles = 2;
constexpr auto kConsoleStatusPeriod = 1s;
constexpr auto kConsoleHistoryPeriod = 2s;
constexpr double kConsoleStreamFps = 15;
constexpr std::array<const char*, 6> kConsoleMapImages = {"fev1", "fev2", "features", "matches", "mesh",
                                                          "calibration"};

void check(const Status& s) {
  if (!s.ok()) throw Error(s.error().code, "bench daemon: " + s.error().message);
}

// Polls `done` every kPoll until it holds; throws naming `what` after `timeout`.
template <class Pred>
void wait_for(Pred done, Clock::duration timeout, const std::string& what) {
  const auto deadline = Clock::now() + timeout;
  while (!done()) {
    if (Clock::now() > deadline) throw Error(ErrorCode::kTimeout, "bench daemon: " + what);
    std::this_thread::sleep_for(kPoll);
  }
}

// A loopback connection to `port` with the request sent; -1 when it fails.
int send_loopback(int port, const std::string& request) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (fd < 0 || ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 ||
      ::send(fd, request.data(), request.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(request.size())) {
    if (fd >= 0) ::close(fd);
    return -1;
  }
  return fd;
}

// GET `path` over a new connection: the whole response, or none when it is not a 200
// within kStatusTimeout.
std::optional<std::string> http_get(int port, const std::string& path) {
  const int fd = send_loopback(port, "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  if (fd < 0) return std::nullopt;
  std::string response;
  const auto deadline = Clock::now() + kStatusTimeout;
  char chunk[4096];
  bool closed = false;
  while (!closed && Clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(kPoll).count())) <= 0) {
      continue;
    }
    const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    closed = n <= 0;
    if (n > 0) response.append(chunk, static_cast<std::size_t>(n));
  }
  ::close(fd);
  if (!closed || response.rfind("HTTP/1.1 200", 0) != 0) return std::nullopt;
  return response;
}

// A counter or gauge of /metrics text (`name` with its labels), 0 when absent.
double metric_value(const std::string& metrics, const std::string& name) {
  const std::size_t at = metrics.find("\n" + name + " ");
  return at == std::string::npos ? 0 : std::stod(metrics.substr(at + name.size() + 2));
}

// Slowloris clients on the control API: each sends a request line, then a header one
// byte at a time that never ends; one the server refuses or closes connects again.
class SlowClients {
 public:
  SlowClients(int port, int count) : port_(port), fds_(static_cast<std::size_t>(count), -1) {
    for (int& fd : fds_) fd = open();
    thread_ = std::jthread([this](std::stop_token stop) {
      while (!stop.stop_requested()) {
        for (int& fd : fds_) {
          char byte;
          // Anything from the server (its 408) or its close ends this connection.
          if (fd < 0 || ::recv(fd, &byte, 1, MSG_DONTWAIT | MSG_PEEK) >= 0 ||
              ::send(fd, "a", 1, MSG_DONTWAIT | MSG_NOSIGNAL) != 1) {
            if (fd >= 0) ::close(fd);
            fd = open();
            ++reconnects_;
          }
        }
        std::this_thread::sleep_for(kSlowByteInterval);
      }
    });
  }
  ~SlowClients() {
    thread_ = {};  // joined before the descriptors close
    for (int fd : fds_) {
      if (fd >= 0) ::close(fd);
    }
  }
  std::uint64_t reconnects() const { return reconnects_; }

 private:
  int open() const { return send_loopback(port_, "GET /status HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: "); }

  int port_;
  std::vector<int> fds_;
  std::atomic<std::uint64_t> reconnects_{0};
  std::jthread thread_;
};

// Web consoles on the control API: each reads /stream.mjpg on a connection of its own
// and, on another thread, loads the map's images once and then polls /status and
// /history.json as web/console.js does.
class Consoles {
 public:
  Consoles(int port, int count) : port_(port) {
    for (int i = 0; i < count; ++i) {
      threads_.emplace_back([this](std::stop_token stop) { stream(stop); });
      threads_.emplace_back([this](std::stop_token stop) { poll(stop); });
    }
  }
  ~Consoles() { threads_.clear(); }  // stopped and joined

  std::uint64_t stream_parts() const { return parts_; }
  std::uint64_t requests() const { return requests_; }
  std::uint64_t failed() const { return failed_; }

 private:
  void stream(const std::stop_token& stop) {
    const int fd = send_loopback(port_, "GET /stream.mjpg HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
    if (fd < 0) {
      ++failed_;
      return;
    }
    static constexpr std::string_view kBoundary = "--omnilux-frame";
    std::string tail;  // the end of what came, for a boundary split across reads
    char chunk[16384];
    while (!stop.stop_requested()) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
      if (n <= 0) {
        ++failed_;
        break;
      }
      tail.append(chunk, static_cast<std::size_t>(n));
      for (std::size_t at = tail.find(kBoundary); at != std::string::npos; at = tail.find(kBoundary, at + 1)) ++parts_;
      tail.erase(0, tail.size() > kBoundary.size() ? tail.size() - kBoundary.size() + 1 : 0);
    }
    ::close(fd);
  }

  void get(const std::string& path) {
    ++requests_;
    if (!http_get(port_, path)) ++failed_;
  }

  void poll(const std::stop_token& stop) {
    for (const char* image : kConsoleMapImages) get(std::string("/map/") + image + ".png");
    auto next_status = Clock::now(), next_history = Clock::now();
    while (!stop.stop_requested()) {
      const auto now = Clock::now();
      if (now >= next_status) {
        get("/status");
        next_status += kConsoleStatusPeriod;
      }
      if (now >= next_history) {
        get("/history.json");
        next_history += kConsoleHistoryPeriod;
      }
      std::this_thread::sleep_until(std::min(next_status, next_history));
    }
  }

  int port_;
  std::atomic<std::uint64_t> parts_{0}, requests_{0}, failed_{0};
  std::vector<std::jthread> threads_;  // last: joined before the counters go
};

// What a live row puts beside the daemon's live frames.
struct LiveLoad {
  // A start-up rebuild, the frames measured until it ends (or the row's seconds pass).
  bool rebuilding = false;
  // GET /status every kStatusInterval, each over a new connection.
  bool poll_status = false;
  // Slow clients held open on the control API meanwhile (with poll_status).
  int slow_clients = 0;
  // Web consoles open meanwhile (with poll_status).
  int consoles = 0;
};

struct LiveRun {
  LiveCompositorStatus compositor;
  bool polled = false;            // poll_status: the figures below
  std::vector<double> status_ms;  // each /status answer's time
  std::uint64_t status_failed = 0;
  std::string metrics;  // /metrics at the end
  std::uint64_t slow_reconnects = 0;
  std::uint64_t console_parts = 0;     // stream parts the consoles received
  std::uint64_t console_requests = 0;  // their other requests
  std::uint64_t console_failed = 0;    // of which failed, and streams that broke
};

// Asks for /status every kStatusInterval for `seconds`, with `slow_clients` slow clients
// open (all of them accepted before the first request) and `consoles` consoles.
void poll_status(const Daemon& daemon, double seconds, int slow_clients, int consoles, LiveRun& run) {
  const int port = daemon.http_port();
  if (port <= 0) throw Error(ErrorCode::kRuntime, "bench daemon: the control API did not start");
  std::optional<SlowClients> slow;
  if (slow_clients > 0) {
    slow.emplace(port, slow_clients);
    wait_for(
        [&] {
          const std::optional<std::string> m = http_get(port, "/metrics");
          return m && metric_value(*m, "omnilux_http_open_connections") >= slow_clients;
        },
        kShownTimeout, "the slow clients were not all accepted");
  }
  std::optional<Consoles> open_consoles;
  if (consoles > 0) open_consoles.emplace(port, consoles);
  const auto until = Clock::now() + std::chrono::duration<double>(seconds);
  for (auto next = Clock::now(); next < until; next += kStatusInterval) {
    std::this_thread::sleep_until(next);
    const auto t0 = Clock::now();
    if (http_get(port, "/status")) {
      run.status_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    } else {
      ++run.status_failed;
    }
  }
  run.polled = true;
  run.metrics = http_get(port, "/metrics").value_or("");
  if (slow) run.slow_reconnects = slow->reconnects();
  if (open_consoles) {
    run.console_parts = open_consoles->stream_parts();
    run.console_requests = open_consoles->requests();
    run.console_failed = open_consoles->failed();
  }
}

// Runs the daemon for `seconds` of live frames and returns the compositor's status (and
// with poll_status the control API's figures).
LiveRun run_live(RigConfig config, bool load_state, double seconds, const LiveLoad& load = {}) {
  RuntimeOptions runtime;
  runtime.startup_rebuild = load.rebuilding;
  runtime.load_state = load_state;
  if (load.poll_status) {
    config.daemon.http_listen = kLiveHttpListen;
    runtime.http_port = 0;
    // The stream a console reads; idle (no encoding) while none is open.
    OutputOptions http;
    http.kind = OutputKind::kHttp;
    http.stream_fps = kConsoleStreamFps;
    config.outputs.push_back(http);
  }
  RuntimeDependencies dependencies;
  dependencies.make_pipeline = make_sato_pipeline;
  Daemon daemon(config, runtime, dependencies);
  check(daemon.start());
  if (load_state && !daemon.maps().current()) throw Error(ErrorCode::kRuntime, "bench daemon: the saved map did not load");
  // Opening a recording reads it whole: time from the first composite on.
  const auto first_by = std::chrono::steady_clock::now() + 120s;
  while (daemon.compositor().status().composites == 0) {
    if (std::chrono::steady_clock::now() > first_by) throw Error(ErrorCode::kRuntime, "bench daemon: no frame composited");
    std::this_thread::sleep_for(20ms);
  }
  LiveRun run;
  if (!load.rebuilding) {
    if (load.poll_status) {
      poll_status(daemon, seconds, load.slow_clients, load.consoles, run);
    } else {
      std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    }
    run.compositor = daemon.compositor().status();
    daemon.stop();
    return run;
  }
  // While the rebuild runs, for `seconds` at most: the status last read before it ended.
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  LiveCompositorStatus status = daemon.compositor().status();
  while (std::chrono::steady_clock::now() < until && daemon.builder_status().running) {
    status = daemon.compositor().status();
    std::this_thread::sleep_for(20ms);
  }
  if (status.composites < kMinRebuildingComposites) {
    throw Error(ErrorCode::kRuntime, "bench daemon: the rebuild ended after " + std::to_string(status.composites) +
                                         " live frames, too few to measure");
  }
  daemon.stop();
  run.compositor = status;
  return run;
}

Row live_row(const char* method, const RigConfig& config, const LiveRun& run, int slow_clients = 0,
             int consoles = 0) {
  const CameraOptions& viewport = config.cameras.front();
  const LiveCompositorStatus& s = run.compositor;
  Row row{method,
          {{"width", viewport.width}, {"height", viewport.height}, {"fps", kLiveFps}},
          1000 * s.latency.p50_s,
          {{"latency_p99_ms", 1000 * s.latency.p99_s},
           {"latency_max_ms", 1000 * s.latency.max_s},
           {"fps", s.latency.fps},
           {"composites", s.composites},
           {"with_layers", s.with_layers},
           {"dropped", s.input_dropped}}};
  if (!run.polled) return row;
  std::vector<double> ms = run.status_ms;
  row.params["slow_clients"] = slow_clients;
  row.error["status_p50_ms"] = percentile(ms, 0.5);
  row.error["status_p99_ms"] = percentile(ms, 0.99);
  row.error["status_max_ms"] = percentile(ms, 1.0);
  row.error["status_answered"] = run.status_ms.size();
  row.error["status_failed"] = run.status_failed;
  // Every reason the server counts, as /metrics lists them.
  static const std::string kRejected = "\nomnilux_http_rejected_total{reason=\"";
  nlohmann::json rejected = nlohmann::json::object();
  for (std::size_t at = run.metrics.find(kRejected); at != std::string::npos;
       at = run.metrics.find(kRejected, at + 1)) {
    const std::size_t reason_at = at + kRejected.size();
    const std::size_t quote = run.metrics.find('"', reason_at);
    if (quote == std::string::npos) break;
    const std::string reason = run.metrics.substr(reason_at, quote - reason_at);
    rejected[reason] = metric_value(run.metrics, kRejected.substr(1) + reason + "\"}");
  }
  row.error["http_rejected"] = rejected;
  if (slow_clients > 0) row.error["slow_reconnects"] = run.slow_reconnects;
  if (consoles > 0) {
    row.params["consoles"] = consoles;
    row.error["console_stream_parts"] = run.console_parts;
    row.error["console_requests"] = run.console_requests;
    row.error["console_failed"] = run.console_failed;
  }
  return row;
}

// Builds that ended, ok or not.
std::uint64_t builds_ended(const Daemon& daemon) {
  const MapBuilderStatus b = daemon.builder_status();
  return b.builds_ok + b.builds_failed;
}

// The layers of a published state, as it saves them.
Layers state_layers(const MapState& state, const fs::path& dir) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  check(state.save(dir));
  Result<Layers> layers = load_layers(dir / "layers.exr");
  if (!layers.ok()) throw Error(layers.error().code, "bench daemon: " + layers.error().message);
  return std::move(*layers);
}

// The first viewport frame of light state `state` in the recording, BGR8, and its exposure.
std::pair<cv::Mat, double> state_frame(const Recording& recording, const std::string& camera, int state) {
  const std::vector<std::size_t> frames = recording.manifest().frames_of(camera, FrameRole::kViewport, "", state);
  if (frames.empty()) {
    throw Error(ErrorCode::kInvalidInput, fmt::format("bench daemon: {}: no viewport frame of light state {}",
                                                      recording.path_of(kManifestFile).string(), state));
  }
  const RecordedFrame& info = recording.manifest().frames[frames.front()];
  Result<cv::Mat> native = recording.load_image(info);
  if (!native.ok()) throw Error(native.error().code, "bench daemon: " + native.error().message);
  Result<cv::Mat> bgr = to_bgr8(*native, info.pixel_format);
  if (!bgr.ok()) throw Error(bgr.error().code, "bench daemon: " + bgr.error().message);
  return {*bgr, info.exposure_us};
}

// A state's composite of `frame` against the truth's, as `omnilux composite --truth-scene`
// measures it.
CompositeMetrics against_truth(const MapState& state, const Layers& layers, const cv::Mat& frame,
                               const Layers& truth_layers, const cv::Mat& truth_composite) {
  cv::Mat composite;
  check(state.composite(frame, composite));
  return compare_composites(truth_layers, truth_composite, layers, composite);
}

// The light-change row: see the top of the file.
Row light_change_row(const Options& options, const fs::path& work) {
  const fs::path file =
      (options.scenes_dir.empty() ? default_scenes_dir() : fs::path(options.scenes_dir)) / kLightChangeScene;
  SceneOptions scene = load_scene(file).value();
  if (options.quick) {
    scene = scaled_scene(std::move(scene), kQuickLightChangeScale);
  } else {
    // The whole timeline later by the same amount: its changes keep their spacing.
    double earliest = kFullSizeSwitchS;
    for (const SceneEvent& e : scene.events) earliest = std::min(earliest, e.at_s.value_or(kFullSizeSwitchS));
    for (SceneEvent& e : scene.events) {
      if (e.at_s) *e.at_s += kFullSizeSwitchS - earliest;
    }
  }
  const std::vector<SceneState> states = scene_states(scene);
  if (states.size() < 2 || !states[1].at_s) {
    throw Error(ErrorCode::kInvalidInput, file.string() + ": events: the light-change row needs a change timed by at_s");
  }
  const fs::path dir = work / "light-change";
  const fs::path recording_dir = dir / "recording";
  const SimRig rig(scene);
  SimRecordingOptions recording_options;
  recording_options.scene_toml = scene_to_toml;
  const Result<RecordingManifest> written = write_sim_recording(rig, recording_dir, recording_options);
  if (!written.ok()) throw Error(written.error().code, "bench daemon: " + written.error().message);
  RigConfig config = replay_rig(scene, recording_dir, dir / "state", lab_test_objects());
  config.cameras.front().frame_rate_hz = kLiveFps;
  config.map.light_change_threshold = kLightChangeThreshold;
  const std::string viewport_name = config.cameras.front().name;

  RuntimeOptions runtime;
  runtime.load_state = false;
  runtime.http_port = 0;
  RuntimeDependencies dependencies;
  dependencies.make_pipeline = make_sato_pipeline;
  Daemon daemon(config, runtime, dependencies);
  check(daemon.start());
  wait_for([&] { return builds_ended(daemon) >= 1; }, kBuildTimeout, "the first build did not end");
  const MapBuilderStatus first = daemon.builder_status();
  if (!first.last_ok) throw Error(ErrorCode::kRuntime, "bench daemon: the first build failed: " + first.last->error);
  const std::uint64_t first_generation = first.last_ok->generation;
  const auto first_end = Clock::now();

  // The rebuild the change asks for: the light meter's, unless the switch came while the
  // first build ran (its metering then took the new light as the baseline) or the meter
  // missed it; then a request, as an operator would make it.
  std::string trigger = "light";
  wait_for([&] { return replay_state_since(recording_dir, 1).has_value(); },
           std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(*states[1].at_s)) + kBuildTimeout,
           "the replay never switched the light");
  const auto switched = *replay_state_since(recording_dir, 1);
  if (switched < Clock::time_point(std::chrono::nanoseconds(first.last_ok->capture_end_ns))) {
    throw Error(ErrorCode::kRuntime, fmt::format("bench daemon: {}: the light changed before the first build's "
                                                 "brackets were taken; move its events later",
                                                 file.string()));
  }
  const auto detect_by = std::max(switched, first_end) + kDetectTimeout;
  while (!daemon.builder_status().running && builds_ended(daemon) < 2) {
    if (Clock::now() > detect_by) {
      trigger = "request";
      daemon.request_rebuild();
      break;
    }
    std::this_thread::sleep_for(kPoll);
  }
  // The interim state, held for its layers; it stays in use while the full render runs.
  std::shared_ptr<const PublishedMap> interim;
  wait_for(
      [&] {
        const auto current = daemon.maps().current();
        if (current && current->generation > first_generation && current->origin == "relight") interim = current;
        return builds_ended(daemon) >= 2 && !daemon.builder_status().running;
      },
      kBuildTimeout, "the light-change build did not end");
  const MapBuilderStatus built = daemon.builder_status();
  if (!built.last || !built.last->ok) {
    throw Error(ErrorCode::kRuntime,
                "bench daemon: the light-change build failed: " + (built.last ? built.last->error : std::string()));
  }
  wait_for([&] { return daemon.builder_status().last->full_latency_s.has_value(); }, kShownTimeout,
           "the rebuilt state was never composited");
  const RebuildRecord record = *daemon.builder_status().last;
  const std::shared_ptr<const PublishedMap> full = daemon.maps().current();
  daemon.stop();
  if (!full || full->generation != record.generation) {
    throw Error(ErrorCode::kRuntime, "bench daemon: another state replaced the light-change build's");
  }
  const bool relit = interim && record.interim_generation == interim->generation && record.relight_latency_s;

  // Both states' composites of a frame of the new light against its truth's.
  const Recording recording = Recording::open(recording_dir).value();
  const auto [frame, exposure_us] = state_frame(recording, viewport_name, 1);
  const fs::path truth_file = recording.path_of(state_scene_file(1));
  const SceneOptions truth_scene = load_scene(truth_file).value();
  TruthOptions truth_options;
  truth_options.viewport_exposure_us = exposure_us;
  const auto truth_start = Clock::now();
  const TruthRender truth = render_truth_layers(SimScene(truth_scene), sim_viewport_camera(truth_scene.viewport),
                                                build_objects(config.objects), config.render, truth_options);
  const double truth_ms = std::chrono::duration<double, std::milli>(Clock::now() - truth_start).count();
  cv::Mat truth_composite;
  Compositor(truth.layers, ResponseLut::srgb()).composite(frame, truth_composite);
  const Layers full_layers = state_layers(*full->state, dir / "rebuilt");
  const CompositeMetrics rebuilt = against_truth(*full->state, full_layers, frame, truth.layers, truth_composite);

  nlohmann::json params = {{"scene", scene.name},
                           {"viewport", fmt::format("{}x{}", scene.viewport.width, scene.viewport.height)},
                           {"fisheye", fmt::format("{}x{}", scene.fisheye.width, scene.fisheye.height)},
                           {"objects", config.objects.size()},
                           {"switch_at_s", *states[1].at_s},
                           {"light_change_threshold", kLightChangeThreshold},
                           {"trigger", trigger},
                           {"relit", relit},
                           {"full_latency_ms", 1000 * record.full_latency_s.value_or(0)},
                           {"build_ms", 1000 * record.duration_s},
                           {"truth_ms", truth_ms}};
  params.update(build_params(record.summary));
  nlohmann::json error = {{"psnr_object_db_rebuilt", rebuilt.psnr_object_db},
                          {"psnr_shadow_db_rebuilt", rebuilt.psnr_shadow_db}};
  double time_ms = 1000 * record.full_latency_s.value_or(0);
  if (relit) {
    const Layers relit_layers = state_layers(*interim->state, dir / "relit");
    const CompositeMetrics m = against_truth(*interim->state, relit_layers, frame, truth.layers, truth_composite);
    error["psnr_object_db_relit"] = m.psnr_object_db;
    error["psnr_shadow_db_relit"] = m.psnr_shadow_db;
    const nlohmann::json& layers = interim->summary["layers"];
    for (const char* key : {"estimated_rel_error", "relight_ms", "components", "transfer_bytes"}) {
      params[key] = layers.value(key, nlohmann::json());
    }
    time_ms = 1000 * *record.relight_latency_s;
  } else {
    const nlohmann::json why = record.summary.value("relight", nlohmann::json::object());
    params["relight_refused"] = why.value("reason", std::string("no relit state was published"));
  }
  return {"light-change", params, time_ms, error};
}

}  // namespace

nlohmann::json build_params(const nlohmann::json& summary) {
  nlohmann::json out = {{"stage_ms", nlohmann::json::object()}};
  if (!summary.is_object()) return out;
  if (summary.contains("stage_ms") && summary["stage_ms"].is_object()) out["stage_ms"] = summary["stage_ms"];
  const auto layers = summary.find("layers");
  if (layers != summary.end() && layers->is_object() && layers->contains("parts")) {
    out["render_parts"] = (*layers)["parts"];
  }
  return out;
}

Report run_daemon_bench(const Options& options) {
  Report report("daemon");
  report.set_plot_error("latency_p99_ms");
  SceneOptions scene = options.scene_file.empty() ? builtin_lab_scene() : load_scene(options.scene_file).value();
  const int rebuilds = options.repeats > 0 ? options.repeats : (options.quick ? 1 : 3);
  const double live_seconds = options.quick ? 3 : 10;

  const fs::path work = fs::temp_directory_path() / ("omnilux-bench-daemon-" + std::to_string(::getpid()));
  fs::remove_all(work);
  const SimRig rig(scene);
  const Result<RecordingManifest> written = write_sim_recording(rig, work / "recording", SimRecordingOptions{});
  if (!written.ok()) throw Error(written.error().code, "bench daemon: " + written.error().message);
  RigConfig config = replay_rig(scene, work / "recording", work / "state", lab_test_objects());
  config.cameras.front().frame_rate_hz = kLiveFps;
  const nlohmann::json size_params = {{"viewport", std::to_string(scene.viewport.width) + "x" +
                                                       std::to_string(scene.viewport.height)},
                                      {"fisheye", std::to_string(scene.fisheye.width) + "x" +
                                                      std::to_string(scene.fisheye.height)},
                                      {"objects", config.objects.size()}};

  // Rebuilds: the start-up build, then requested ones; the state of the last is saved.
  {
    RuntimeOptions runtime;
    runtime.load_state = false;
    RuntimeDependencies dependencies;
    dependencies.make_pipeline = make_sato_pipeline;
    Daemon daemon(config, runtime, dependencies);
    check(daemon.start());
    std::uint64_t done = 0;
    for (int k = 0; k < rebuilds; ++k) {
      if (k > 0) daemon.request_rebuild();
      MapBuilderStatus b;
      do {
        std::this_thread::sleep_for(50ms);
        b = daemon.builder_status();
      } while (b.builds_ok + b.builds_failed == done || b.running);
      done = b.builds_ok + b.builds_failed;
      if (!b.last || !b.last->ok) {
        throw Error(ErrorCode::kRuntime, "bench daemon: the build failed: " + (b.last ? b.last->error : ""));
      }
      nlohmann::json params = size_params;
      params["build"] = k;
      params["calibrated"] = k == 0;
      params.update(build_params(b.last->summary));
      report.add({"rebuild", params, 1000 * b.last->duration_s, nlohmann::json::object()});
      // The state is saved after the map is published; the live rows load it.
      const auto saved_by = std::chrono::steady_clock::now() + 30s;
      while (daemon.builder_status().last->saved_generation == 0 && std::chrono::steady_clock::now() < saved_by) {
        std::this_thread::sleep_for(20ms);
      }
    }
    daemon.stop();
  }

  Row alone = live_row("live-composite", config, run_live(config, true, live_seconds, {.poll_status = true}));
  Row consoles = live_row("live-composite-two-consoles", config,
                          run_live(config, true, live_seconds, {.poll_status = true, .consoles = kConsoles}), 0,
                          kConsoles);
  const double alone_p99 = alone.error["latency_p99_ms"].get<double>();
  if (alone_p99 > 0) consoles.error["p99_ratio"] = consoles.error["latency_p99_ms"].get<double>() / alone_p99;
  report.add(std::move(alone));
  report.add(std::move(consoles));
  const double header_timeout_s = std::chrono::duration<double>(ControlServerOptions{}.header_timeout).count();
  const double slow_seconds = std::max(live_seconds, kSlowClientsDeadlines * header_timeout_s);
  report.add(live_row("live-composite-slow-clients", config,
                      run_live(config, true, slow_seconds, {.poll_status = true, .slow_clients = kSlowClients}),
                      kSlowClients));
  report.add(live_row("live-composite-rebuilding", config, run_live(config, true, live_seconds, {.rebuilding = true})));
  report.add(live_row("live-passthrough", config, run_live(config, false, live_seconds)));
  report.add(light_change_row(options, work));
  fs::remove_all(work);
  return report;
}

}  // namespace omnilux::bench
