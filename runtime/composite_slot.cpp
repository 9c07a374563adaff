#include "runtime/composite_slot.h"

namespace omnilux {

void CompositeSlot::publish(std::shared_ptr<const Composite> composite) {
  {
    std::lock_guard lock(mutex_);
    latest_ = std::move(composite);
  }
  changed_.notify_all();
}

std::shared_ptr<const Composite> CompositeSlot::latest() const {
  std::lock_guard lock(mutex_);
  return latest_;
}

std::shared_ptr<const Composite> CompositeSlot::wait_newer(std::uint64_t after_index,
                                                           std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mutex_);
  const bool ready =
      changed_.wait_for(lock, timeout, [&] { return closed_ || (latest_ && latest_->index > after_index); });
  if (!ready || closed_) return nullptr;
  return latest_;
}

void CompositeSlot::close() {
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
  }
  changed_.notify_all();
}

}  // namespace omnilux
