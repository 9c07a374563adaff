// A std::jthread that can also be waited for with a deadline, for the daemon's bounded
// shutdown: a thread stuck in a driver or a library call past the deadline is left
// behind (the process is about to exit) instead of holding the exit up.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <stop_token>
#include <thread>

namespace omnilux {

class WorkerThread {
 public:
  WorkerThread() = default;
  // A thread still running when this is destroyed is stopped and joined.
  ~WorkerThread() = default;
  WorkerThread(const WorkerThread&) = delete;
  WorkerThread& operator=(const WorkerThread&) = delete;

  void start(std::function<void(const std::stop_token&)> body) {
    {
      std::lock_guard lock(mutex_);
      done_ = false;
    }
    thread_ = std::jthread([this, body = std::move(body)](std::stop_token stop) {
      body(stop);
      std::lock_guard lock(mutex_);
      done_ = true;
      finished_.notify_all();
    });
  }

  bool running() const { return thread_.joinable(); }
  void request_stop() {
    if (thread_.joinable()) thread_.request_stop();
  }
  void join() {
    if (thread_.joinable()) thread_.join();
  }
  // Joins if the thread ends by `deadline`; false (still running) otherwise.
  bool join_until(std::chrono::steady_clock::time_point deadline) {
    if (!thread_.joinable()) return true;
    {
      std::unique_lock lock(mutex_);
      if (!finished_.wait_until(lock, deadline, [&] { return done_; })) return false;
    }
    thread_.join();
    return true;
  }

 private:
  std::mutex mutex_;
  std::condition_variable finished_;
  bool done_ = true;
  std::jthread thread_;  // last: destroyed (joined) before the members it uses
};

}  // namespace omnilux
