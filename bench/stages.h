// The benchmark stages, one function each in bench/<stage>_bench.cpp.
#pragma once

#include "bench/bench.h"

namespace omnilux::bench {

}  // namespace omnilux::bench
