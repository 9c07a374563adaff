#include "runtime/map_slot.h"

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

namespace {

const nlohmann::json* layers_section(const nlohmann::json& summary) {
  if (!summary.is_object()) return nullptr;
  const auto it = summary.find("layers");
  return it != summary.end() && it->is_object() ? &*it : nullptr;
}

}  // namespace

bool summary_relit(const nlohmann::json& summary) {
  const nlohmann::json* layers = layers_section(summary);
  if (layers == nullptr) return false;
  const auto it = layers->find("relit");
  return it != layers->end() && it->is_boolean() && it->get<bool>();
}

nlohmann::json summary_relit_error(const nlohmann::json& summary) {
  if (!summary_relit(summary)) return nullptr;
  const nlohmann::json* layers = layers_section(summary);
  const auto it = layers->find("estimated_rel_error");
  return it != layers->end() && it->is_number() ? *it : nlohmann::json();
}

}  // namespace omnilux
