#include "daemon/runtime/map_slot.h"

namespace omnilux {

std::shared_ptr<const PublishedMap> MapSlot::publish(std::shared_ptr<const MapState> state, std::string origin,
                                                     std::string trigger, std::int64_t built_unix_ms) {
  auto published = std::make_shared<PublishedMap>();
  published->summary = state ? state->summary() : nlohmann::json::object();
  published->state = std::move(state);
  published->generation = ++generations_;
  published->built_unix_ms = built_unix_ms;
  published->origin = std::move(origin);
  published->trigger = std::move(trigger);
  std::shared_ptr<const PublishedMap> out = published;
  current_.store(out, std::memory_order_release);
  return out;
}

}  // namespace omnilux
