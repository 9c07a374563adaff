#include "core/json_file.h"

#include <cmath>
#include <fstream>
#include <limits>

namespace omnilux {

using nlohmann::json;

Result<json> read_json_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return fail(ErrorCode::kNotFound, path.string() + ": cannot be read");
  try {
    return json::parse(in);
  } catch (const json::parse_error& e) {
    return fail(ErrorCode::kInvalidInput, path.string() + ": not valid JSON at byte " + std::to_string(e.byte));
  } catch (const json::exception&) {
    // The parser's other refusal: a number too large for a double.
    return fail(ErrorCode::kInvalidInput, path.string() + ": not valid JSON (a number out of range)");
  }
}

std::string json_field(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

std::string json_index(const std::string& parent, std::size_t i) { return parent + "[" + std::to_string(i) + "]"; }

const json& json_object(const json& j, const std::string& field) {
  if (!j.is_object()) throw JsonFieldError{field.empty() ? "(top level)" : field, "must be an object"};
  return j;
}

const json* json_member(const json& j, const std::string& parent, const std::string& key) {
  const json& object = json_object(j, parent);
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

const json& json_required(const json& j, const std::string& parent, const std::string& key) {
  const json* v = json_member(j, parent, key);
  if (v == nullptr) throw JsonFieldError{json_field(parent, key), "missing"};
  return *v;
}

double json_number(const json& v, const std::string& field) {
  if (!v.is_number() || !std::isfinite(v.get<double>())) throw JsonFieldError{field, "must be a finite number"};
  return v.get<double>();
}

double json_number(const json& v, const std::string& field, const check::Range& range) {
  if (!v.is_number()) throw JsonFieldError{field, "must be a number in " + check::describe(range)};
  const double x = v.get<double>();
  if (auto why = check::violation(x, range)) throw JsonFieldError{field, std::move(*why)};
  return x;
}

std::int64_t json_integer(const json& v, const std::string& field, std::int64_t min, std::int64_t max) {
  const auto refuse = [&](std::int64_t shown) {
    return JsonFieldError{field, check::violation(shown, min, max).value_or("must be an integer")};
  };
  if (!v.is_number_integer()) {
    throw JsonFieldError{field, "must be an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]"};
  }
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    constexpr std::int64_t kLargest = std::numeric_limits<std::int64_t>::max();
    if (u > static_cast<std::uint64_t>(max < 0 ? 0 : max)) {
      throw refuse(u > static_cast<std::uint64_t>(kLargest) ? kLargest : static_cast<std::int64_t>(u));
    }
    return static_cast<std::int64_t>(u);
  }
  const std::int64_t i = v.get<std::int64_t>();
  if (i < min || i > max) throw refuse(i);
  return i;
}

std::string json_string(const json& v, const std::string& field) {
  if (!v.is_string()) throw JsonFieldError{field, "must be a string"};
  return v.get<std::string>();
}

std::vector<double> json_numbers(const json& v, const std::string& field, std::size_t count) {
  return json_numbers(v, field, kAnyFinite, count);
}

std::vector<double> json_numbers(const json& v, const std::string& field, const check::Range& range,
                                 std::size_t count) {
  const std::string what = count == 0 ? "must be an array of finite numbers"
                                      : "must be an array of " + std::to_string(count) + " finite numbers";
  if (!v.is_array() || (count != 0 && v.size() != count)) throw JsonFieldError{field, what};
  std::vector<double> out;
  out.reserve(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number()) throw JsonFieldError{field, what};
    const double x = v[i].get<double>();
    if (!std::isfinite(x)) throw JsonFieldError{field, what};
    if (auto why = check::violation(x, range)) throw JsonFieldError{json_index(field, i), std::move(*why)};
    out.push_back(x);
  }
  return out;
}

}  // namespace omnilux
