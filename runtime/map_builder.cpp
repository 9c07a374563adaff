#include "runtime/map_builder.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>

#include <fmt/format.h>

#include "core/log.h"

namespace omnilux {

namespace {

using Clock = std::chrono::steady_clock;

std::shared_ptr<spdlog::logger> logger() {
  static const auto log = module_logger("daemon");
  return log;
}

// Progress of a part of the job, mapped onto [lo, hi] of the whole.
ProgressFn scaled(const ProgressFn& whole, double lo, double hi) {
  return [whole, lo, hi](const std::string& phase, double fraction) {
    whole(phase, lo + (hi - lo) * std::clamp(fraction, 0.0, 1.0));
  };
}

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count();
}

// From `from_ns` to the time in `shown` (steady clock), once it is set.
std::optional<double> latency_s(std::int64_t from_ns, const std::shared_ptr<const std::atomic<std::int64_t>>& shown) {
  if (from_ns <= 0 || !shown) return std::nullopt;
  const std::int64_t at = shown->load(std::memory_order_acquire);
  if (at <= 0) return std::nullopt;
  return 1e-9 * static_cast<double>(at - from_ns);
}

void fill_latencies(RebuildRecord& r) {
  r.relight_latency_s = latency_s(r.capture_end_ns, r.interim_shown_ns);
  r.full_latency_s = latency_s(r.capture_end_ns, r.full_shown_ns);
}

// summary.layers[key] when it is a number.
std::optional<double> layers_number(const nlohmann::json& summary, const char* key) {
  if (!summary.is_object() || !summary.contains("layers") || !summary["layers"].is_object()) return std::nullopt;
  const nlohmann::json& v = summary["layers"].value(key, nlohmann::json());
  return v.is_number() ? std::optional<double>(v.get<double>()) : std::nullopt;
}

}  // namespace

MapBuilder::MapBuilder(CaptureRig& rig, MapSlot& maps, ErrorLog& errors, ServiceNotifier& notifier,
                       MapBuilderOptions options)
    : rig_(rig),
      maps_(maps),
      errors_(errors),
      notifier_(notifier),
      options_(options),
      detector_(options.light_change_threshold, options.light_confirmations) {}

MapBuilder::~MapBuilder() {
  request_stop();
  join();
}

void MapBuilder::set_pipeline(std::shared_ptr<MapPipeline> pipeline) {
  std::lock_guard lock(mutex_);
  pipeline_ = std::move(pipeline);
}

void MapBuilder::set_store(std::shared_ptr<StateStore> store) {
  std::lock_guard lock(mutex_);
  store_ = std::move(store);
}

void MapBuilder::set_options(MapBuilderOptions options) {
  {
    std::lock_guard lock(mutex_);
    options_ = options;
    options_changed_ = true;
  }
  wake_.notify_all();
}

void MapBuilder::set_on_failure(std::function<void(const RebuildRecord&)> on_failure) {
  std::lock_guard lock(mutex_);
  on_failure_ = std::move(on_failure);
}

void MapBuilder::start() {
  if (thread_.running()) return;
  thread_.start([this](const std::stop_token& stop) {
    // The builder and the threads it starts (the render's, which inherit this) yield
    // the cores to the live feed: the compositor's latency must not depend on a rebuild.
    if (::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), kBuilderNice) != 0) {
      module_logger("daemon")->debug("map builder: cannot lower its priority (errno {})", errno);
    }
    run(stop);
  });
}

void MapBuilder::request_stop() {
  thread_.request_stop();
  wake_.notify_all();
}

void MapBuilder::join() {
  thread_.join();
}

nlohmann::json MapBuilder::request(Job job, const std::string& trigger) {
  nlohmann::json answer;
  {
    std::lock_guard lock(mutex_);
    bool joined = false;
    if (!queued_ || (job == Job::kBuild && queued_->first == Job::kRerender)) {
      queued_ = {job, trigger};
    } else {
      joined = true;  // the queued job does what was asked, or more
    }
    status_.queued = true;
    answer = {{"accepted", true},
              {"queued", queued_->first == Job::kBuild ? "build" : "rerender"},
              {"joined_queued", joined},
              {"running", status_.running},
              {"trigger", trigger}};
  }
  wake_.notify_all();
  logger()->info("map {} requested ({})", job == Job::kBuild ? "rebuild" : "re-render", trigger);
  return answer;
}

MapBuilderStatus MapBuilder::status() const {
  std::lock_guard lock(mutex_);
  MapBuilderStatus s = status_;
  if (s.running) s.elapsed_s = std::chrono::duration<double>(Clock::now() - job_started_).count();
  if (s.last) fill_latencies(*s.last);
  if (s.last_ok) fill_latencies(*s.last_ok);
  return s;
}

void MapBuilder::progress(const std::string& phase, double fraction) {
  bool changed = false;
  {
    std::lock_guard lock(mutex_);
    changed = phase != status_.phase;
    status_.phase = phase;
    status_.fraction = fraction;
  }
  if (changed) {
    const int percent = static_cast<int>(std::lround(100 * fraction));
    logger()->info("map build: {} ({}%)", phase, percent);
    notifier_.status(fmt::format("rebuilding the map: {} ({}%)", phase, percent));
  }
}

void MapBuilder::take_metering(const std::stop_token& stop, bool rebase) {
  const std::optional<double> reading = rig_.meter(stop);
  if (!reading) return;
  logger()->debug("metering: mean log-radiance {:.3f} (baseline {})", *reading,
                  detector_.baseline() ? fmt::format("{:.3f}", *detector_.baseline()) : std::string("none"));
  bool changed = false;
  if (rebase) {
    detector_.rebase(*reading);
  } else {
    const std::optional<double> baseline = detector_.baseline();
    changed = detector_.update(*reading);
    if (changed) {
      logger()->info("the light changed: mean log-radiance {:.3f} -> {:.3f} (threshold {})", baseline.value_or(0),
                     *reading, detector_.threshold());
    }
  }
  {
    std::lock_guard lock(mutex_);
    status_.light_baseline = detector_.baseline();
    status_.light_last = detector_.last();
  }
  if (changed) request(Job::kBuild, "light");
}

void MapBuilder::publish_interim(std::shared_ptr<const MapState> state, RebuildRecord& record) {
  if (!state) return;
  const auto published = maps_.publish(std::move(state), "relight", record.trigger, unix_now_ms());
  record.interim_generation = published->generation;
  record.interim_shown_ns = published->shown_ns;
  record.relight_ms = layers_number(published->summary, "relight_ms");
  record.relight_estimated_rel_error = layers_number(published->summary, "estimated_rel_error");
  {
    std::lock_guard lock(mutex_);
    ++status_.relit;
    status_.interim_generation = published->generation;
  }
  logger()->info("map generation {} published (relit after {}, estimated error {:.1f} %, {:.0f} ms after the capture); "
                 "the full render goes on",
                 published->generation, record.trigger, 100 * record.relight_estimated_rel_error.value_or(0),
                 record.capture_end_ns > 0 ? 1e-6 * static_cast<double>(steady_ns() - record.capture_end_ns) : 0.0);
  notifier_.status(fmt::format("live: map generation {} (relit), rendering in full", published->generation));
}

void MapBuilder::execute(Job job, const std::string& trigger, const std::stop_token& stop) {
  std::shared_ptr<MapPipeline> pipeline;
  std::shared_ptr<StateStore> store;
  std::function<void(const RebuildRecord&)> on_failure;
  {
    std::lock_guard lock(mutex_);
    pipeline = pipeline_;
    store = store_;
    on_failure = on_failure_;
    status_.running = true;
    status_.trigger = trigger;
    status_.phase.clear();
    status_.fraction = 0;
    status_.interim_generation = 0;
    job_started_ = Clock::now();
  }
  const auto started = Clock::now();
  RebuildRecord record;
  record.trigger = trigger;
  record.started_unix_ms = unix_now_ms();
  const std::shared_ptr<const PublishedMap> previous = maps_.current();
  const ProgressFn report = [this](const std::string& phase, double fraction) { progress(phase, fraction); };

  Result<std::shared_ptr<const MapState>> built = fail(ErrorCode::kInternal, "no map pipeline is set");
  try {
    if (pipeline && job == Job::kRerender) {
      if (previous && previous->state) {
        built = pipeline->rerender(*previous->state, report, stop);
        if (!built && built.error().code == ErrorCode::kUnsupported) {
          logger()->info("the change needs a full map build: {}", built.error().message);
          job = Job::kBuild;
        }
      } else {
        job = Job::kBuild;  // nothing to re-render yet
      }
    }
    {
      std::lock_guard lock(mutex_);
      status_.kind = job == Job::kBuild ? "build" : "rerender";
    }
    if (pipeline && job == Job::kBuild) {
      const auto capture_start = Clock::now();
      Result<std::vector<FisheyeBracket>> captures = rig_.capture(stop, scaled(report, 0.0, 0.3));
      record.capture_end_ns = steady_ns();
      if (!captures) {
        built = captures.error();
      } else {
        BuildInput input;
        input.captures = std::move(captures).value();
        input.viewport_frame = rig_.viewport_frame();
        input.trigger = trigger;
        input.board_frame = [this, &stop] { return rig_.board_frame(stop); };
        input.extra_positions = rig_.extra_positions();
        // A further bracket moves the capture's end: the latency runs from the last one.
        input.capture_extra = [this, &stop, &record](const std::string& tag) {
          Result<FisheyeBracket> bracket = rig_.capture_position(tag, stop);
          if (bracket) record.capture_end_ns = steady_ns();
          return bracket;
        };
        input.capture_ms = std::chrono::duration<double, std::milli>(Clock::now() - capture_start).count();
        input.publish_interim = [this, &record](std::shared_ptr<const MapState> state) {
          publish_interim(std::move(state), record);
        };
        built = pipeline->build(input, previous ? previous->state.get() : nullptr, scaled(report, 0.3, 1.0), stop);
      }
    }
  } catch (const std::exception& e) {
    built = fail(ErrorCode::kInternal, std::string("the map pipeline threw: ") + e.what());
  } catch (...) {
    built = fail(ErrorCode::kInternal, "the map pipeline threw an unknown exception");
  }
  record.kind = job == Job::kBuild ? "build" : "rerender";
  record.duration_s = std::chrono::duration<double>(Clock::now() - started).count();

  const bool cancelled = !built && built.error().code == ErrorCode::kCancelled && stop.stop_requested();
  if (built) {
    const std::shared_ptr<const MapState> state = std::move(built).value();
    const auto published = maps_.publish(state, record.kind, trigger, unix_now_ms());
    record.ok = true;
    record.generation = published->generation;
    record.summary = published->summary;
    record.full_shown_ns = published->shown_ns;
    logger()->info("map generation {} published ({} after {}, {:.1f} s)", published->generation, record.kind, trigger,
                   record.duration_s);
    if (store) {
      const nlohmann::json meta = {{"kind", record.kind}, {"trigger", trigger}, {"summary", record.summary}};
      Result<StateGeneration> saved = fail(ErrorCode::kInternal, "not saved");
      try {
        saved = store->save([&](const std::filesystem::path& dir) { return state->save(dir); }, meta);
      } catch (const std::exception& e) {
        saved = fail(ErrorCode::kInternal, std::string("saving threw: ") + e.what());
      }
      if (saved) {
        record.saved_generation = saved->number;
        logger()->info("state saved to {}", saved->dir.string());
      } else {
        errors_.report("state", "the new map is in use but could not be saved: " + saved.error().message);
      }
    }
    if (record.kind == "build") take_metering(stop, true);  // the light this map was built under
    notifier_.status(fmt::format("live: map generation {}", published->generation));
  } else if (cancelled) {
    record.error = "cancelled";
    logger()->info("map {} cancelled by shutdown{}", record.kind,
                   record.interim_generation > 0 ? fmt::format(" (the relit generation {} stays in use, unsaved)",
                                                               record.interim_generation)
                                                 : std::string());
  } else {
    record.error = built.error().message;
    record.error_code = built.error().code;
    // The map in use: the previous one, or the interim state this job published.
    const std::shared_ptr<const PublishedMap> in_use = maps_.current();
    const std::string kept = in_use ? fmt::format("keeping map generation {}{}", in_use->generation,
                                                  in_use->origin == "relight" ? " (relit)" : "")
                                    : std::string("no map to keep");
    errors_.report("rebuild", fmt::format("map {} ({}) failed after {:.1f} s, {}: {}", record.kind, trigger,
                                          record.duration_s, kept, record.error));
    notifier_.status(fmt::format("map {} failed, {}", record.kind, kept));
  }

  {
    std::lock_guard lock(mutex_);
    status_.running = false;
    status_.phase.clear();
    status_.fraction = 0;
    status_.interim_generation = 0;
    if (!cancelled) {
      if (record.ok) {
        ++status_.builds_ok;
        status_.last_ok = record;
      } else {
        ++status_.builds_failed;
      }
      status_.last = record;
    }
  }
  if (!record.ok && !cancelled && on_failure) on_failure(record);
}

void MapBuilder::run(const std::stop_token& stop) {
  MapBuilderOptions options;
  {
    std::lock_guard lock(mutex_);
    options = options_;
  }
  auto next_interval = Clock::now() + seconds(options.rebuild_interval_s);
  auto next_meter = Clock::now();
  auto reschedule = [&] {
    next_interval = Clock::now() + seconds(options.rebuild_interval_s);
    next_meter = Clock::now() + options.metering_interval;
  };

  while (!stop.stop_requested()) {
    std::optional<std::pair<Job, std::string>> job;
    {
      std::unique_lock lock(mutex_);
      const bool periodic = options.rebuild_interval_s > 0;
      const bool metering = options.light_change_threshold > 0;
      auto deadline = Clock::now() + std::chrono::hours(1);
      if (periodic) deadline = std::min(deadline, next_interval);
      if (metering) deadline = std::min(deadline, next_meter);
      wake_.wait_until(lock, stop, deadline, [&] { return queued_.has_value() || options_changed_; });
      if (stop.stop_requested()) break;
      if (options_changed_) {
        options_changed_ = false;
        options = options_;
        const std::optional<double> baseline = detector_.baseline();
        detector_ = LightChangeDetector(options.light_change_threshold, options.light_confirmations);
        if (baseline) detector_.rebase(*baseline);
        lock.unlock();
        reschedule();
        continue;
      }
      if (queued_) {
        job = std::move(queued_);
        queued_.reset();
        status_.queued = false;
      }
    }
    if (job) {
      execute(job->first, job->second, stop);
      reschedule();
      continue;
    }
    const auto now = Clock::now();
    if (options.rebuild_interval_s > 0 && now >= next_interval) {
      next_interval = now + seconds(options.rebuild_interval_s);
      request(Job::kBuild, "interval");
      continue;
    }
    if (options.light_change_threshold > 0 && now >= next_meter) {
      take_metering(stop, false);
      next_meter = Clock::now() + options.metering_interval;
    }
  }
}

}  // namespace omnilux
