#include "core/problem.h"

namespace omnilux {

void append_problems(Problems& out, const std::string& prefix, const Problems& inner) {
  for (const Problem& p : inner) {
    std::string field = prefix;
    if (!p.field.empty()) {
      if (!field.empty() && p.field.front() != '[') field += '.';
      field += p.field;
    }
    out.push_back({std::move(field), p.message});
  }
}

}  // namespace omnilux
