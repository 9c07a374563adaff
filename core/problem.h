// Problems found by an Options::validate(): every one at once, each naming its field,
// as Ceres' Solver::Options::IsValid does. config/ adds the file location.
#pragma once

#include <string>
#include <vector>

namespace omnilux {

struct Problem {
  std::string field;    // key path relative to the validated struct, e.g. "exposures_us"
  std::string message;  // what is wrong, e.g. "must be strictly increasing"

  bool operator==(const Problem&) const = default;
};

using Problems = std::vector<Problem>;

// Prefixes every field of `inner` with `prefix` ("cameras[1]" + "gain") and appends them.
void append_problems(Problems& out, const std::string& prefix, const Problems& inner);

}  // namespace omnilux
