#include "drivers/frame_queue.h"

#include <algorithm>

namespace omnilux {

FrameQueue::FrameQueue(std::size_t capacity) : capacity_(std::max<std::size_t>(capacity, 1)) {}

bool FrameQueue::push(Result<Frame> entry, const std::stop_token& stop) {
  std::unique_lock lock(mutex_);
  if (terminal_) return false;
  if (backpressure_) {
    changed_.wait(lock, stop, [&] { return entries_.size() < capacity_ || terminal_ || !backpressure_; });
    if (terminal_) return false;
    if (stop.stop_requested() && entries_.size() >= capacity_) return true;
  }
  while (entries_.size() >= capacity_) {
    entries_.pop_front();
    ++dropped_;
  }
  entries_.push_back(std::move(entry));
  lock.unlock();
  changed_.notify_all();
  return true;
}

std::optional<Result<Frame>> FrameQueue::pop(std::chrono::nanoseconds timeout) {
  std::unique_lock lock(mutex_);
  if (!changed_.wait_for(lock, timeout, [&] { return !entries_.empty() || terminal_; })) return std::nullopt;
  if (entries_.empty()) return Result<Frame>(*terminal_);
  Result<Frame> entry = std::move(entries_.front());
  entries_.pop_front();
  lock.unlock();
  changed_.notify_all();
  return entry;
}

void FrameQueue::close(Failure terminal) {
  {
    std::lock_guard lock(mutex_);
    if (!terminal_) terminal_ = std::move(terminal);
  }
  changed_.notify_all();
}

void FrameQueue::reset() {
  {
    std::lock_guard lock(mutex_);
    entries_.clear();
    terminal_.reset();
  }
  changed_.notify_all();
}

void FrameQueue::set_backpressure(bool on) {
  {
    std::lock_guard lock(mutex_);
    backpressure_ = on;
  }
  changed_.notify_all();
}

void FrameQueue::set_capacity(std::size_t capacity) {
  {
    std::lock_guard lock(mutex_);
    capacity_ = std::max<std::size_t>(capacity, 1);
    while (entries_.size() > capacity_) {
      entries_.pop_front();
      ++dropped_;
    }
  }
  changed_.notify_all();
}

std::size_t FrameQueue::capacity() const {
  std::lock_guard lock(mutex_);
  return capacity_;
}

std::size_t FrameQueue::size() const {
  std::lock_guard lock(mutex_);
  return entries_.size();
}

std::uint64_t FrameQueue::dropped() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}

}  // namespace omnilux
