// The map state in use, swapped atomically: the map builder publishes, the compositor
// (and /status) read the current one without waiting. Readers keep a state alive for as
// long as they hold it, so a swap never pulls one out from under a frame.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "app/map_pipeline.h"

namespace omnilux {

struct PublishedMap {
  std::shared_ptr<const MapState> state;
  std::uint64_t generation = 0;    // 1, 2, ... within this run
  std::int64_t built_unix_ms = 0;  // when it was built (a loaded state: when it was saved)
  std::string origin;              // "build", "relight" (an interim state), "rerender" or "loaded"
  std::string trigger;             // what asked for it
  nlohmann::json summary;          // state->summary(), taken once
  // When the compositor first emitted a composite with it (steady clock, ns; 0: not
  // yet): set once by the compositor, read by the builder for its latency. A cell of its
  // own so that the builder can keep it without keeping the state.
  std::shared_ptr<std::atomic<std::int64_t>> shown_ns = std::make_shared<std::atomic<std::int64_t>>(0);
};

// Whether a published state's layers were relit (its summary's layers.relit) and their
// estimated relative error (null when not relit).
bool summary_relit(const nlohmann::json& summary);
nlohmann::json summary_relit_error(const nlohmann::json& summary);

class MapSlot {
 public:
  // Null before anything was published.
  std::shared_ptr<const PublishedMap> current() const { return current_.load(std::memory_order_acquire); }

  // Publishes `state` as the next generation and returns what was published.
  std::shared_ptr<const PublishedMap> publish(std::shared_ptr<const MapState> state, std::string origin,
                                              std::string trigger, std::int64_t built_unix_ms);

 private:
  std::atomic<std::shared_ptr<const PublishedMap>> current_;
  std::atomic<std::uint64_t> generations_{0};
};

}  // namespace omnilux
