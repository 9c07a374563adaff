#include "runtime/daemon.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <future>
#include <numbers>

#include <fmt/format.h>

#include "app/frame_convert.h"
#include "app/rig_inputs.h"
#include "core/log.h"
#include "runtime/light_meter.h"
#include "omnilux/build_config.h"

namespace omnilux {

namespace {

using Clock = std::chrono::steady_clock;

std::shared_ptr<spdlog::logger> logger() {
  static const auto log = module_logger("daemon");
  return log;
}

// How often a wait on another thread's answer checks for shutdown.
constexpr std::chrono::milliseconds kStopPoll{50};
// Between two samples of the live path's history.
constexpr std::chrono::seconds kHistoryInterval{1};

template <class T>
Result<T> await(std::future<Result<T>>& future, const std::stop_token& stop) {
  while (future.wait_for(kStopPoll) != std::future_status::ready) {
    if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");
  }
  return future.get();
}

// The console's folder: `configured`, else share/omnilux/web beside the folder of the
// running binary (bin/../share: the installed layout, which the build tree copies);
// empty, with a warning, when it has no index.html (GET / then lists the endpoints).
std::filesystem::path web_console_dir(const std::string& configured) {
  std::filesystem::path dir = configured;
  if (dir.empty()) {
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (ec) return {};
    dir = exe.parent_path().parent_path() / "share" / "omnilux" / "web";
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(dir / "index.html", ec)) {
    logger()->warn("the web console's files are not in {} (daemon.web_dir): GET / lists the endpoints instead",
                   dir.string());
    return {};
  }
  return dir;
}

const OutputOptions* find_output(const RigConfig& config, OutputKind kind) {
  for (const OutputOptions& o : config.outputs) {
    if (o.kind == kind) return &o;
  }
  return nullptr;
}

// What the map depends on besides the objects and the render options: a change means a
// full build, the others only a re-render.
bool map_inputs_differ(const RigConfig& a, const RigConfig& b) {
  if (!(a.board == b.board) || !(a.map == b.map) || !(a.hdr == b.hdr) || !(a.photometry == b.photometry)) return true;
  auto camera_inputs = [](const RigConfig& c) {
    std::vector<CameraOptions> cams = c.cameras;
    for (CameraOptions& o : cams) o.exposure_us = o.gain = o.frame_rate_hz = 0;  // live-only settings
    return cams;
  };
  return camera_inputs(a) != camera_inputs(b);
}

}  // namespace

Daemon::Daemon(RigConfig config, RuntimeOptions options, RuntimeDependencies dependencies)
    : options_(std::move(options)),
      dependencies_(std::move(dependencies)),
      config_(std::move(config)),
      viewport_queue_(std::max<std::size_t>(options_.viewport_queue_frames, 1)) {
  if (!dependencies_.make_camera) dependencies_.make_camera = omnilux::make_camera;
  config_loaded_unix_ms_ = unix_now_ms();
}

Daemon::~Daemon() { stop(); }

RigConfig Daemon::config() const {
  std::lock_guard lock(config_mutex_);
  return config_;
}

MapBuilderOptions Daemon::builder_options(const RigConfig& config) const {
  MapBuilderOptions o;
  o.rebuild_interval_s = config.map.rebuild_interval_s;
  o.light_change_threshold = config.map.light_change_threshold;
  o.metering_interval = options_.metering_interval;
  return o;
}

std::shared_ptr<CameraWorker> Daemon::make_worker(const CameraOptions& options) {
  CameraWorker::FrameHandler on_frame;
  if (options.role == CameraRole::kViewport) {
    on_frame = [this](Frame&& frame) {
      // The builder reads the newest frame; the pixels are shared, never written.
      latest_viewport_.store(std::make_shared<const Frame>(frame));
      viewport_queue_.push(std::move(frame));
    };
  }
  return std::make_shared<CameraWorker>(options, dependencies_.make_camera, options_.camera, std::move(on_frame),
                                        errors_);
}

std::vector<std::shared_ptr<CameraWorker>> Daemon::workers() const {
  std::lock_guard lock(workers_mutex_);
  std::vector<std::shared_ptr<CameraWorker>> out;
  for (const auto& [name, worker] : workers_) out.push_back(worker);
  return out;
}

std::vector<CameraWorkerStatus> Daemon::camera_status() const {
  std::vector<CameraWorkerStatus> out;
  for (const auto& w : workers()) out.push_back(w->status());
  return out;
}

void Daemon::load_state(MapPipeline& pipeline) {
  struct Loaded {
    std::shared_ptr<const MapState> state;
    std::int64_t saved_unix_ms = 0;
  };
  std::vector<std::string> rejected;
  auto loaded = load_newest<Loaded>(
      *store_,
      [&](const StateGeneration& g) -> Result<Loaded> {
        // Nothing a damaged file does may stop the start: the generation is passed over.
        Result<std::shared_ptr<const MapState>> state = fail(ErrorCode::kInternal, "not loaded");
        try {
          state = pipeline.load(g.dir);
        } catch (const std::exception& e) {
          state = fail(ErrorCode::kInvalidInput, g.dir.string() + ": the saved state does not load: " + e.what());
        } catch (...) {
          state = fail(ErrorCode::kInvalidInput, g.dir.string() + ": the saved state does not load");
        }
        if (!state) return state.error();
        if (!state.value()) return fail(ErrorCode::kInvalidInput, g.dir.string() + ": the saved state is empty");
        return Loaded{std::move(state).value(), g.saved_unix_ms};
      },
      &rejected);
  // Each damaged generation once, naming its file and field; the start-up build replaces it.
  for (const std::string& why : rejected) {
    errors_.report("state", "saved state discarded, the start-up build replaces it: " + why, true);
  }
  if (!loaded) {
    if (loaded.error().code == ErrorCode::kNotFound) {
      logger()->info("no saved state in {}: the first map comes from the start-up build", store_->dir().string());
    } else {
      logger()->info("no saved generation in {} loads: the first map comes from the start-up build",
                     store_->dir().string());
    }
    return;
  }
  const auto published = maps_.publish(loaded->state, "loaded", "startup", loaded->saved_unix_ms);
  logger()->info("saved state loaded: map generation {} (saved {} s ago)", published->generation,
                 (unix_now_ms() - loaded->saved_unix_ms) / 1000);
}

Status Daemon::start_http(const RigConfig& config) {
  if (config.daemon.http_listen.empty()) return {};
  const auto hp = parse_host_port(config.daemon.http_listen);
  if (!hp) return fail(ErrorCode::kInvalidInput, "daemon.http_listen: not HOST:PORT: " + config.daemon.http_listen);
  ControlServerOptions o;
  o.host = hp->host;
  o.port = options_.http_port >= 0 ? options_.http_port : hp->port;
  o.token = config.daemon.http_token;
  o.web_dir = web_console_dir(config.daemon.web_dir);
  if (const OutputOptions* http = find_output(config, OutputKind::kHttp)) {
    o.images = true;
    o.stream_fps = http->stream_fps;
    o.jpeg_quality = http->jpeg_quality;
  }
  Result<std::unique_ptr<ControlServer>> server = ControlServer::start(o, *this);
  if (!server) return server.error();
  std::lock_guard lock(outputs_mutex_);
  http_ = std::move(server).value();
  return {};
}

void Daemon::build_outputs(const RigConfig& config, const RigConfig* previous) {
  std::vector<std::shared_ptr<FilesOutput>> next;
  std::vector<std::shared_ptr<FilesOutput>> retired;
  {
    std::lock_guard lock(outputs_mutex_);
    std::vector<std::shared_ptr<FilesOutput>> old = files_;
    for (const OutputOptions& o : config.outputs) {
      if (o.kind != OutputKind::kFiles) continue;
      // An output whose options did not change keeps running (and counting).
      auto same = std::find_if(old.begin(), old.end(), [&](const auto& f) { return f && f->options() == o; });
      if (previous && same != old.end()) {
        next.push_back(*same);
        *same = nullptr;
      } else {
        next.push_back(std::make_shared<FilesOutput>(o, o.dir, errors_));
        logger()->info("files output: every {} composites to {} as {}", o.every_n, o.dir,
                       o.format == ImageFileFormat::kExr ? "EXR" : "PNG");
      }
    }
    for (auto& f : old) {
      if (f) retired.push_back(f);
    }
    files_ = next;
  }
  std::vector<std::shared_ptr<CompositeSink>> sinks(next.begin(), next.end());
  compositor_->set_sinks(std::move(sinks));
  for (auto& f : retired) f->finish(nullptr);
}

Status Daemon::start() {
  if (started_.exchange(true)) return fail(ErrorCode::kInternal, "the daemon is already started");
  started_at_ = Clock::now();
  const RigConfig config = this->config();
  if (!dependencies_.make_pipeline) return fail(ErrorCode::kInternal, "no map pipeline factory");
  Result<std::unique_ptr<MapPipeline>> made = dependencies_.make_pipeline(config, options_.config_file);
  if (!made) return made.error();
  std::shared_ptr<MapPipeline> pipeline = std::move(made).value();
  if (Status s = prepare_files_outputs(config, options_.config_file); !s) return s;

  store_ = std::make_shared<StateStore>(StateStore::choose_dir(config.daemon.state_dir));
  // Before anything touches the folder: another daemon's unfinished save is not ours to clean.
  Result<StateLock> lock = StateLock::acquire(store_->dir());
  if (!lock) return lock.error();
  state_lock_ = std::move(lock).value();
  if (Status s = store_->prepare(); !s) return s;
  logger()->info("state folder {}", store_->dir().string());
  if (options_.load_state) load_state(*pipeline);

  compositor_ = std::make_unique<LiveCompositor>(viewport_queue_, maps_, composites_, notifier_, errors_,
                                             LiveCompositorOptions{options_.max_frames, std::chrono::milliseconds(100)});
  compositor_->set_on_finished([this] { finish(0); });
  builder_ = std::make_unique<MapBuilder>(static_cast<CaptureRig&>(*this), maps_, errors_, notifier_, builder_options(config));
  builder_->set_pipeline(pipeline);
  builder_->set_store(store_);
  if (options_.max_frames > 0) {
    // A bounded run cannot go on without a map: report and end it, with the status of
    // the failure's kind (2: an input file cannot be used, 1: a failure at run time).
    builder_->set_on_failure([this](const RebuildRecord& record) {
      if (!maps_.current()) finish(omnilux::exit_status(record.error_code), record.error);
    });
  }
  build_outputs(config, nullptr);

  if (Status s = start_http(config); !s) return s;

  {
    std::lock_guard lock(workers_mutex_);
    for (const CameraOptions& c : config.cameras) workers_[c.name] = make_worker(c);
  }
  for (const auto& w : workers()) w->start();
  compositor_->start();
  builder_->start();
  if (options_.startup_rebuild) builder_->request(MapBuilder::Job::kBuild, "startup");
  history_thread_ = std::jthread([this](const std::stop_token& stop) { sample_history(stop); });
  // Ready once it serves (HTTP up, workers running), not once a frame comes: a rig
  // whose viewport is unplugged must run and say so, not be restarted by systemd.
  notifier_.ready("started: waiting for the viewport's first frame");
  return {};
}

void Daemon::sample_history(const std::stop_token& stop) {
  std::mutex mutex;
  std::condition_variable_any wake;
  std::unique_lock lock(mutex);
  // Woken only by the stop: a second between samples however long one takes.
  while (!wake.wait_for(lock, stop, kHistoryInterval, [] { return false; }) && !stop.stop_requested()) {
    const StatusSnapshot s = snapshot();
    std::uint64_t dropped = s.compositor.input_dropped;
    for (const CameraWorkerStatus& c : s.cameras) dropped += c.counters.dropped;
    const LatencySummary& latency = s.compositor.latency;
    history_.record(s.unix_ms, 1e3 * latency.p50_s, 1e3 * latency.p99_s, latency.fps, dropped);
  }
}

void Daemon::finish(int status, const std::string& why) {
  {
    std::lock_guard lock(finished_mutex_);
    if (finished_.load()) return;
    exit_status_ = status;
    exit_reason_ = why;
    finished_ = true;
  }
  finished_cv_.notify_all();
}

bool Daemon::wait_finished(std::chrono::milliseconds timeout) const {
  std::unique_lock lock(finished_mutex_);
  return finished_cv_.wait_for(lock, timeout, [&] { return finished_.load(); });
}

bool Daemon::stop(std::chrono::milliseconds budget) {
  if (!started_.load() || stopped_.exchange(true)) return true;
  const auto deadline = Clock::now() + budget;
  notifier_.stopping();
  logger()->info("stopping");

  // Ask every thread first, so that they wind down together, then join in order.
  history_thread_.request_stop();
  if (history_thread_.joinable()) history_thread_.join();  // it reads what the others own
  if (builder_) builder_->request_stop();
  const auto cameras = workers();
  for (const auto& w : cameras) w->request_stop();
  if (compositor_) compositor_->request_stop();
  composites_.close();
  {
    std::unique_ptr<ControlServer> http;
    {
      std::lock_guard lock(outputs_mutex_);
      http = std::move(http_);
    }
    if (http) http->stop();
  }

  bool in_time = true;
  auto leave_behind = [&](auto& owner, const char* what) {
    in_time = false;
    logger()->error("{} did not stop within {} ms; leaving it behind", what, budget.count());
    owner.release();  // destroying it would wait for the thread
  };
  if (compositor_ && !compositor_->join_until(deadline)) leave_behind(compositor_, "the compositor");
  std::vector<std::shared_ptr<FilesOutput>> files;
  {
    std::lock_guard lock(outputs_mutex_);
    files = files_;
  }
  const auto last = composites_.latest();
  for (auto& f : files) f->finish(last);
  for (const auto& w : cameras) {
    if (!w->join_until(deadline)) {
      in_time = false;
      logger()->error("camera '{}' did not stop within {} ms; leaving it behind", w->options().name, budget.count());
      new std::shared_ptr<CameraWorker>(w);  // keeps it alive for good: destroying it would wait
    }
  }
  if (builder_ && !builder_->join_until(deadline)) leave_behind(builder_, "the map builder");
  {
    std::lock_guard lock(workers_mutex_);
    if (in_time) workers_.clear();
  }
  logger()->info("stopped");
  return in_time;
}

int Daemon::http_port() const {
  std::lock_guard lock(outputs_mutex_);
  return http_ ? http_->port() : 0;
}

void Daemon::reload_failed(const std::string& why) {
  {
    std::lock_guard lock(config_mutex_);
    ++reloads_failed_;
    last_reload_error_ = why;
  }
  errors_.report("config", "reload refused, the running configuration stays: " + why);
}

Status Daemon::reload(const RigConfig& next) {
  if (!started_.load() || stopped_.load()) return fail(ErrorCode::kRuntime, "the daemon is not running");
  const RigConfig old = config();
  if (next == old) {
    logger()->info("reload: the configuration did not change");
    std::lock_guard lock(config_mutex_);
    ++reloads_ok_;
    return {};
  }
  notifier_.reloading();
  const bool map_inputs = map_inputs_differ(old, next);
  const bool rendering = !(old.objects == next.objects) || !(old.render == next.render);

  // Everything that can fail comes first, so a failure changes nothing.
  std::shared_ptr<MapPipeline> pipeline;
  if (map_inputs || rendering) {
    Result<std::unique_ptr<MapPipeline>> made = dependencies_.make_pipeline(next, options_.config_file);
    if (!made) {
      reload_failed(made.error().message);
      notifier_.reloaded(status_line());
      return made.error();
    }
    pipeline = std::move(made).value();
  }
  if (Status s = prepare_files_outputs(next, options_.config_file); !s) {
    reload_failed(s.error().message);
    notifier_.reloaded(status_line());
    return s;
  }

  if (next.daemon.log_level != old.daemon.log_level) {
    if (auto level = parse_log_level(next.daemon.log_level)) spdlog::set_level(*level);
  }
  if (next.daemon.state_dir != old.daemon.state_dir) {
    auto store = std::make_shared<StateStore>(StateStore::choose_dir(next.daemon.state_dir));
    if (store->dir() != store_->dir()) {  // $STATE_DIRECTORY wins over both
      Result<StateLock> lock = StateLock::acquire(store->dir());
      const Status s = lock ? store->prepare() : Status(lock.error());
      if (!s) {
        errors_.report("state", s.error().message + "; keeping " + store_->dir().string());
      } else {
        state_lock_ = std::move(lock).value();
        store_ = store;
        builder_->set_store(store);
      }
    }
  }

  // Cameras: restart only those whose options changed; the viewport queue stays, so
  // the compositor shows the last frame until the new camera delivers.
  std::vector<std::string> restarted;
  {
    std::vector<std::shared_ptr<CameraWorker>> retired;
    std::vector<std::shared_ptr<CameraWorker>> fresh;
    {
      std::lock_guard lock(workers_mutex_);
      for (auto it = workers_.begin(); it != workers_.end();) {
        if (!next.find_camera(it->first) || !(*next.find_camera(it->first) == it->second->options())) {
          retired.push_back(it->second);
          it = workers_.erase(it);
        } else {
          ++it;
        }
      }
      for (const CameraOptions& c : next.cameras) {
        if (workers_.count(c.name)) continue;
        auto worker = make_worker(c);
        workers_[c.name] = worker;
        fresh.push_back(worker);
        restarted.push_back(c.name);
      }
    }
    for (auto& w : retired) w->request_stop();
    for (auto& w : retired) w->join();
    for (auto& w : fresh) w->start();
  }

  // Outputs.
  build_outputs(next, &old);
  const OutputOptions* old_http = find_output(old, OutputKind::kHttp);
  const OutputOptions* new_http = find_output(next, OutputKind::kHttp);
  const bool http_changed = old.daemon.http_listen != next.daemon.http_listen ||
                            old.daemon.http_token != next.daemon.http_token ||
                            old.daemon.web_dir != next.daemon.web_dir || (old_http == nullptr) != (new_http == nullptr) ||
                            (old_http && new_http && !(*old_http == *new_http));
  if (http_changed) {
    std::unique_ptr<ControlServer> previous;
    {
      std::lock_guard lock(outputs_mutex_);
      previous = std::move(http_);
    }
    if (previous) previous->stop();
    if (Status s = start_http(next); !s) {
      errors_.report("control API", s.error().message + "; trying the previous address again");
      if (Status back = start_http(old); !back) errors_.report("control API", back.error().message);
    }
  }

  {
    std::lock_guard lock(config_mutex_);
    config_ = next;
    config_loaded_unix_ms_ = unix_now_ms();
    ++reloads_ok_;
  }
  builder_->set_options(builder_options(next));
  if (pipeline) {
    builder_->set_pipeline(pipeline);
    builder_->request(map_inputs ? MapBuilder::Job::kBuild : MapBuilder::Job::kRerender, "config");
  }
  logger()->info("configuration reloaded: {} camera(s) restarted{}{}{}", restarted.size(),
                 restarted.empty() ? "" : " (" + fmt::format("{}", fmt::join(restarted, ", ")) + ")",
                 http_changed ? ", control API restarted" : "",
                 pipeline ? (map_inputs ? ", map rebuild queued" : ", map re-render queued") : "");
  notifier_.reloaded(status_line());
  return {};
}

// ---- CaptureRig ---------------------------------------------------------------------

std::vector<std::pair<CapturePosition, std::shared_ptr<CameraWorker>>> Daemon::capture_positions() const {
  std::vector<std::pair<CapturePosition, std::shared_ptr<CameraWorker>>> out;
  for (const auto& w : workers()) {
    if (w->options().role != CameraRole::kFisheye) continue;
    for (const CapturePosition& p : w->options().positions) out.emplace_back(p, w);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first.tag < b.first.tag; });
  return out;
}

Result<std::vector<FisheyeBracket>> Daemon::capture(const std::stop_token& stop, const ProgressFn& progress) {
  std::vector<FisheyeBracket> captures;
  const char* pair[] = {"C1", "C2"};
  for (std::size_t i = 0; i < 2; ++i) {
    progress(std::string("capturing the bracket at ") + pair[i], static_cast<double>(i) / 2);
    Result<FisheyeBracket> bracket = capture_position(pair[i], stop);
    if (!bracket) {
      if (bracket.error().code == ErrorCode::kNotFound) {
        return fail(ErrorCode::kInvalidInput, "the map needs fisheye captures at C1 and C2: " + bracket.error().message);
      }
      return bracket.error();
    }
    captures.push_back(std::move(bracket).value());
  }
  progress("brackets captured", 1.0);
  return captures;
}

std::vector<std::string> Daemon::extra_positions() {
  std::vector<std::string> tags;
  for (const auto& [position, worker] : capture_positions()) {
    if (position.tag != "C1" && position.tag != "C2") tags.push_back(position.tag);
  }
  return tags;
}

Result<FisheyeBracket> Daemon::capture_position(const std::string& tag, const std::stop_token& stop) {
  for (const auto& [position, worker] : capture_positions()) {
    if (position.tag != tag) continue;
    const std::string camera = worker->options().name;
    Result<BracketPlanning> planning = bracket_planning(worker->options(), config());
    if (!planning) return fail(planning.error().code, "bracket at " + tag + ": " + planning.error().message);
    auto future = worker->capture_bracket(tag, std::move(planning).value());
    Result<TakenBracket> taken = await(future, stop);
    if (!taken) return fail(taken.error().code, "bracket at " + tag + ": " + taken.error().message);
    logger()->info("camera '{}': {}", camera, describe_bracket(*taken, tag));
    if (!taken->frames.empty()) metering_exposure_us_[camera] = taken->frames[taken->frames.size() / 2].exposure_us;
    return FisheyeBracket{camera, position, std::move(taken->frames)};
  }
  return fail(ErrorCode::kNotFound, "no fisheye camera has a capture position " + tag);
}

Result<BracketPlanning> Daemon::bracket_planning(const CameraOptions& fisheye, const RigConfig& config) {
  BracketPlanning planning;
  planning.hdr = config.hdr;
  planning.first_exposure_us = fisheye.exposure_us;
  // Only a planned bracket needs the lens's field.
  if (!fisheye.exposures_us.empty() || fisheye.driver == DriverKind::kReplay) return planning;
  Result<RecordedIntrinsics> lens = fisheye_lens(fisheye);
  if (!lens) return lens.error();
  const double theta_max = config.map.theta_max_deg * std::numbers::pi / 180.0;
  const auto key = std::pair{lens->intrinsics, theta_max};
  auto it = std::find_if(field_masks_.begin(), field_masks_.end(), [&](const auto& m) { return m.first == key; });
  if (it == field_masks_.end()) {
    try {
      field_masks_.emplace_back(key, FisheyeCamera(lens->intrinsics).field_mask(theta_max));
    } catch (const Error& e) {
      return fail(e.code(), lens->source + ": " + e.what());
    }
    it = std::prev(field_masks_.end());
  }
  planning.roi = it->second;
  return planning;
}

std::optional<double> Daemon::meter(const std::stop_token& stop) {
  for (const auto& w : workers()) {
    const CameraOptions& o = w->options();
    if (o.role != CameraRole::kFisheye) continue;
    // The middle of the bracket: the configured one, else the last one taken.
    const auto last = metering_exposure_us_.find(o.name);
    const double exposure_us = !o.exposures_us.empty()      ? o.exposures_us[o.exposures_us.size() / 2]
                               : last != metering_exposure_us_.end() ? last->second
                                                                     : 0;
    if (!(exposure_us > 0)) continue;  // no bracket yet to read the light at
    auto future = w->metering_frame(exposure_us);
    Result<Frame> frame = await(future, stop);
    if (!frame) {
      logger()->debug("no metering frame: {}", frame.error().message);
      return std::nullopt;
    }
    Result<cv::Mat> bgr = to_bgr8(frame->image, frame->pixel_format);
    if (!bgr) return std::nullopt;
    return mean_log_radiance(*bgr, frame->exposure_us > 0 ? frame->exposure_us : exposure_us,
                             frame->gain > 0 ? frame->gain : 1.0);
  }
  return std::nullopt;
}

std::shared_ptr<const Frame> Daemon::viewport_frame() { return latest_viewport_.load(); }

Result<Frame> Daemon::board_frame(const std::stop_token& stop) {
  for (const auto& w : workers()) {
    if (w->options().role != CameraRole::kViewport) continue;
    auto future = w->auto_exposed_frame();
    Result<AutoExposedFrame> taken = await(future, stop);
    if (!taken) return taken.error();
    logger()->info("camera '{}': the board's frame auto-exposed at {:g} us in {} frames{}", w->options().name,
                   taken->frame.exposure_us, taken->tried_us.size(), taken->converged ? "" : " (not converged)");
    return std::move(taken->frame);
  }
  return fail(ErrorCode::kNotFound, "cameras: no viewport camera");
}

// ---- ControlHandler -----------------------------------------------------------------

nlohmann::json Daemon::request_rebuild() { return builder_->request(MapBuilder::Job::kBuild, "request"); }

Result<std::vector<std::string>> Daemon::save_composite() {
  const auto latest = composites_.latest();
  if (!latest) return fail(ErrorCode::kNotFound, "no composite yet");
  std::vector<std::shared_ptr<FilesOutput>> files;
  {
    std::lock_guard lock(outputs_mutex_);
    files = files_;
  }
  if (files.empty()) return fail(ErrorCode::kNotFound, "no [[outputs]] kind = \"files\" is configured");
  std::vector<std::string> written;
  for (auto& f : files) {
    Result<std::string> r = f->write(*latest);
    if (!r) return r.error();
    written.push_back(*r);
  }
  return written;
}

Result<MapImage> Daemon::map_image(MapView view) {
  const auto map = maps_.current();
  if (!map || !map->state) return fail(ErrorCode::kNotFound, "no map yet");
  cv::Mat image = map->state->view(view);
  if (image.empty()) {
    return fail(ErrorCode::kNotFound, fmt::format("map generation {} has no {} image", map->generation,
                                                  name_of(kMapViewNames, view)));
  }
  return MapImage{std::move(image), map->generation};
}

Result<MapProbe> Daemon::probe(double x, double y) {
  const auto map = maps_.current();
  if (!map || !map->state) return fail(ErrorCode::kNotFound, "no map yet");
  Result<ProbePreview> probe = map->state->probe_preview(x, y);
  if (!probe) return probe.error();
  return MapProbe{std::move(probe).value(), map->generation};
}

std::string Daemon::status_line() const {
  const auto map = maps_.current();
  const LiveCompositorStatus c = compositor_ ? compositor_->status() : LiveCompositorStatus{};
  std::string cams;
  for (const auto& s : camera_status()) {
    if (s.link != CameraLink::kLive || s.stale) cams += fmt::format(", camera {} {}", s.name, s.stale && s.link == CameraLink::kLive ? "stale" : camera_link_name(s.link));
  }
  return fmt::format("{}: {:.1f} fps, latency p50 {:.0f} ms, {}{}",
                     c.composites == 0 ? "starting" : "live", c.latency.fps, 1000 * c.latency.p50_s,
                     map ? fmt::format("map generation {}", map->generation) : std::string("no map yet"), cams);
}

StatusSnapshot Daemon::snapshot() {
  StatusSnapshot s;
  const RigConfig config = this->config();
  s.uptime_s = std::chrono::duration<double>(Clock::now() - started_at_).count();
  s.unix_ms = unix_now_ms();
  {
    std::lock_guard lock(config_mutex_);
    s.config_file = options_.config_file.string();
    s.config_loaded_unix_ms = config_loaded_unix_ms_;
    s.reloads_ok = reloads_ok_;
    s.reloads_failed = reloads_failed_;
    s.last_reload_error = last_reload_error_;
  }
  s.state_dir = store_ ? store_->dir().string() : "";
  s.light_change_threshold = config.map.light_change_threshold;
  s.rebuild_interval_s = config.map.rebuild_interval_s;
  s.cameras = camera_status();
  s.compositor = compositor_->status();
  s.latency = compositor_->latency().histogram();
  {
    std::lock_guard lock(outputs_mutex_);
    for (const auto& f : files_) s.files.push_back(f->status());
    if (http_) {
      s.http = StatusSnapshot::HttpOutput{http_->options().host + ":" + std::to_string(http_->port()),
                                          http_->options().images};
    }
  }
  for (const OutputOptions& o : config.outputs) {
    if (o.kind == OutputKind::kWindow) s.windows.push_back(o);
  }
  s.map = maps_.current();
  s.builder = builder_->status();
  s.errors_total = errors_.total();
  s.recent_errors = errors_.recent();
  return s;
}

nlohmann::json Daemon::status() { return status_json(snapshot()); }

std::string Daemon::metrics() { return status_prometheus(snapshot()); }

}  // namespace omnilux
