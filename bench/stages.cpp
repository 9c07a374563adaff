#include "bench/stages.h"

namespace omnilux::bench {

const std::vector<Stage>& stages() {
  static const std::vector<Stage> table = {
  };
  return table;
}

}  // namespace omnilux::bench
