#include "bench/stages.h"

namespace omnilux::bench {

const std::vector<Stage>& stages() {
  static const std::vector<Stage> table = {
      {"map", "Radiance map build: time per stage, match precision/recall, lamp-corner, room-size and table-irradiance errors", run_map_bench},
  };
  return table;
}

}  // namespace omnilux::bench
