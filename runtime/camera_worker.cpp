#include "runtime/camera_worker.h"

#include <algorithm>

#include "core/log.h"

namespace omnilux {

namespace {

std::shared_ptr<spdlog::logger> logger() {
  static const auto log = module_logger("daemon");
  return log;
}

CameraStats sum(const CameraStats& a, const CameraStats& b) {
  return {a.delivered + b.delivered, a.dropped + b.dropped, a.lost + b.lost, a.invalid + b.invalid,
          a.discarded + b.discarded};
}

// Failures of a request rather than of the device: the camera stays open.
bool is_request_failure(ErrorCode code) {
  return code == ErrorCode::kInvalidArgument || code == ErrorCode::kUnsupported || code == ErrorCode::kNotFound ||
         code == ErrorCode::kInvalidFrame || code == ErrorCode::kCancelled;
}

}  // namespace

std::string_view camera_link_name(CameraLink link) {
  switch (link) {
    case CameraLink::kStarting:
      return "starting";
    case CameraLink::kLive:
      return "live";
    case CameraLink::kReconnecting:
      return "reconnecting";
    case CameraLink::kStopped:
      return "stopped";
  }
  return "unknown";
}

CameraWorker::CameraWorker(CameraOptions options, CameraFactory factory, CameraWorkerOptions worker_options,
                           FrameHandler on_frame, ErrorLog& errors)
    : options_(std::move(options)),
      factory_(std::move(factory)),
      worker_options_(worker_options),
      on_frame_(std::move(on_frame)),
      errors_(errors),
      backoff_(worker_options.backoff_initial) {
  status_.name = options_.name;
  status_.role = options_.role;
  status_.driver = options_.driver;
  status_.stale = options_.role == CameraRole::kViewport;
}

CameraWorker::~CameraWorker() {
  request_stop();
  join();
}

void CameraWorker::start() {
  if (thread_.running()) return;
  thread_.start([this](const std::stop_token& stop) { run(stop); });
}

void CameraWorker::request_stop() {
  thread_.request_stop();
  wake_.notify_all();
}

void CameraWorker::join() {
  thread_.join();
}

std::chrono::milliseconds CameraWorker::stale_after() const {
  if (worker_options_.stale_after.count() > 0) return worker_options_.stale_after;
  // Five frame periods; a rate of 0 (invalid, but guarded) counts as 1 Hz.
  const double period_s = options_.frame_rate_hz > 0 ? 1.0 / options_.frame_rate_hz : 1.0;
  const auto five = std::chrono::milliseconds(static_cast<long>(5000 * period_s));
  return std::max(five, std::chrono::milliseconds(500));
}

CameraWorkerStatus CameraWorker::status() const {
  std::lock_guard lock(mutex_);
  CameraWorkerStatus s = status_;
  if (any_frame_) {
    s.last_frame_age_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - last_frame_).count();
  }
  if (options_.role == CameraRole::kViewport) {
    s.stale = s.link != CameraLink::kLive || !any_frame_ ||
              s.last_frame_age_s > std::chrono::duration<double>(stale_after()).count();
  } else {
    s.stale = false;
  }
  return s;
}

void CameraWorker::post(Task task) {
  {
    std::lock_guard lock(mutex_);
    if (status_.link != CameraLink::kStopped) {
      tasks_.push_back(std::move(task));
      task = nullptr;
    }
  }
  if (task) {
    task(nullptr);  // the worker is gone: answer at once
    return;
  }
  wake_.notify_all();
}

void CameraWorker::run_tasks(Camera* camera) {
  for (;;) {
    Task task;
    {
      std::lock_guard lock(mutex_);
      if (tasks_.empty()) return;
      task = std::move(tasks_.front());
      tasks_.pop_front();
    }
    task(camera);
    if (camera) {
      std::lock_guard lock(mutex_);
      status_.counters = sum(retired_stats_, camera->stats());
    }
  }
}

void CameraWorker::after_task_failure(const Failure& failure) {
  if (is_request_failure(failure.code)) return;
  pending_disconnect_ = failure;
}

Failure CameraWorker::unavailable() const {
  std::lock_guard lock(mutex_);
  return fail(status_.link == CameraLink::kStopped ? ErrorCode::kCancelled : ErrorCode::kDisconnected,
              "camera '" + options_.name + "' is " + std::string(camera_link_name(status_.link)) +
                  (status_.last_error.empty() ? "" : ": " + status_.last_error));
}

std::future<Result<TakenBracket>> CameraWorker::capture_bracket(const std::string& tag, BracketPlanning planning) {
  auto promise = std::make_shared<std::promise<Result<TakenBracket>>>();
  auto future = promise->get_future();
  post([this, promise, tag, planning = std::move(planning)](Camera* camera) {
    if (!camera) {
      promise->set_value(unavailable());
      return;
    }
    Result<TakenBracket> taken = take_bracket(*camera, tag, planning, bracket_);
    if (!taken) {
      after_task_failure(taken.error());
    } else {
      std::lock_guard lock(mutex_);
      status_.frames += taken->frames.size() + (taken->plan ? taken->plan->metered_us.size() : 0);
      status_.position = tag;
    }
    promise->set_value(std::move(taken));
  });
  return future;
}

std::future<Result<AutoExposedFrame>> CameraWorker::auto_exposed_frame() {
  auto promise = std::make_shared<std::promise<Result<AutoExposedFrame>>>();
  auto future = promise->get_future();
  post([this, promise](Camera* camera) {
    if (!camera) {
      promise->set_value(unavailable());
      return;
    }
    Result<AutoExposedFrame> taken = take_auto_exposed_frame(*camera, bracket_);
    if (!taken) after_task_failure(taken.error());
    promise->set_value(std::move(taken));
  });
  return future;
}

std::future<Result<Frame>> CameraWorker::metering_frame(double exposure_us) {
  auto promise = std::make_shared<std::promise<Result<Frame>>>();
  auto future = promise->get_future();
  post([this, promise, exposure_us](Camera* camera) {
    if (!camera) {
      promise->set_value(unavailable());
      return;
    }
    Result<std::vector<Frame>> frames = camera->capture_bracket({exposure_us}, bracket_);
    if (!frames) {
      after_task_failure(frames.error());
      promise->set_value(frames.error());
      return;
    }
    {
      std::lock_guard lock(mutex_);
      ++status_.frames;
    }
    promise->set_value(std::move(frames->front()));
  });
  return future;
}

bool CameraWorker::connect(const std::stop_token& stop) {
  if (stop.stop_requested()) return false;
  auto report = [&](const Failure& failure) {
    {
      std::lock_guard lock(mutex_);
      status_.last_error = failure.message;
      if (status_.link == CameraLink::kLive) status_.link = CameraLink::kReconnecting;
    }
    // Every distinct failure is reported once; repeats while retrying are only logged.
    if (failure.message != reported_error_) {
      reported_error_ = failure.message;
      errors_.report("camera " + options_.name, failure.message + "; retrying with backoff");
    } else {
      logger()->debug("camera '{}': still failing, next try in {} ms: {}", options_.name, backoff_.count(),
                      failure.message);
    }
  };

  Result<std::unique_ptr<Camera>> made = factory_(options_);
  if (!made) {
    report(made.error());
    return false;
  }
  std::unique_ptr<Camera> camera = std::move(made).value();
  Status s = camera->open_and_configure();
  if (s && options_.role == CameraRole::kViewport) s = camera->start();
  if (!s) {
    camera->close();
    report(s.error());
    return false;
  }
  camera_ = std::move(camera);
  backoff_ = worker_options_.backoff_initial;
  reported_error_.clear();
  bool reconnected = false;
  {
    std::lock_guard lock(mutex_);
    reconnected = status_.link != CameraLink::kStarting;
    if (reconnected) ++status_.reconnects;
    status_.link = CameraLink::kLive;
    status_.last_error.clear();
  }
  logger()->info("camera '{}' {}: {}", options_.name, reconnected ? "reconnected" : "open", camera_->describe());
  return true;
}

void CameraWorker::disconnect(const Failure& why) {
  reported_error_ = why.message;
  errors_.report("camera " + options_.name, why.message + "; reconnecting");
  {
    std::lock_guard lock(mutex_);
    if (camera_) retired_stats_ = sum(retired_stats_, camera_->stats());
    status_.counters = retired_stats_;
    status_.link = CameraLink::kReconnecting;
    status_.last_error = why.message;
  }
  if (camera_) camera_->close();
  camera_.reset();
}

void CameraWorker::wait_backoff(const std::stop_token& stop) {
  const auto until = std::chrono::steady_clock::now() + backoff_;
  backoff_ = std::min(backoff_ * 2, worker_options_.backoff_max);
  while (!stop.stop_requested() && std::chrono::steady_clock::now() < until) {
    {
      std::unique_lock lock(mutex_);
      wake_.wait_until(lock, stop, until, [&] { return !tasks_.empty(); });
    }
    run_tasks(nullptr);  // requests while disconnected fail at once
  }
}

void CameraWorker::run(const std::stop_token& stop) {
  bracket_ = worker_options_.bracket;
  bracket_.stop = stop;
  std::uint64_t invalid_reported = 0;
  while (!stop.stop_requested()) {
    if (!camera_) {
      if (!connect(stop)) {
        wait_backoff(stop);
        continue;
      }
    }
    run_tasks(camera_.get());
    if (pending_disconnect_) {
      disconnect(*pending_disconnect_);
      pending_disconnect_.reset();
      wait_backoff(stop);
      continue;
    }
    if (options_.role != CameraRole::kViewport) {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, stop, [&] { return !tasks_.empty(); });
      continue;
    }
    Result<Frame> frame = camera_->next_frame(worker_options_.frame_poll);
    if (frame.ok()) {
      {
        std::lock_guard lock(mutex_);
        ++status_.frames;
        any_frame_ = true;
        last_frame_ = std::chrono::steady_clock::now();
        status_.counters = sum(retired_stats_, camera_->stats());
      }
      on_frame_(std::move(frame).value());
      continue;
    }
    switch (frame.error().code) {
      case ErrorCode::kTimeout:
        break;
      case ErrorCode::kInvalidFrame: {
        std::uint64_t invalid = 0;
        {
          std::lock_guard lock(mutex_);
          invalid = ++status_.invalid;
        }
        // The first, then every hundredth: a flaky link must not flood the log.
        if (invalid == 1 || invalid >= invalid_reported + 100) {
          invalid_reported = invalid;
          errors_.report("camera " + options_.name,
                         frame.error().message + " (" + std::to_string(invalid) + " invalid so far)", true);
        }
        break;
      }
      default:
        disconnect(frame.error());
        wait_backoff(stop);
        break;
    }
  }

  {
    std::lock_guard lock(mutex_);
    status_.link = CameraLink::kStopped;
  }
  run_tasks(nullptr);  // pending requests: cancelled
  if (camera_) {
    {
      std::lock_guard lock(mutex_);
      retired_stats_ = sum(retired_stats_, camera_->stats());
      status_.counters = retired_stats_;
    }
    camera_->close();
    camera_.reset();
  }
  logger()->debug("camera '{}' worker stopped", options_.name);
}

}  // namespace omnilux
