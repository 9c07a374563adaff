#include "core/json_file.h"

#include <cmath>
#include <fstream>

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

std::int64_t json_integer(const json& v, const std::string& field, std::int64_t min, std::int64_t max) {
  const std::string range = "must be an integer from " + std::to_string(min) + " to " + std::to_string(max);
  if (!v.is_number_integer()) throw JsonFieldError{field, range};
  if (v.is_number_unsigned()) {
    if (v.get<std::uint64_t>() > static_cast<std::uint64_t>(max < 0 ? 0 : max)) throw JsonFieldError{field, range};
    return static_cast<std::int64_t>(v.get<std::uint64_t>());
  }
  const std::int64_t i = v.get<std::int64_t>();
  if (i < min || i > max) throw JsonFieldError{field, range};
  return i;
}

std::string json_string(const json& v, const std::string& field) {
  if (!v.is_string()) throw JsonFieldError{field, "must be a string"};
  return v.get<std::string>();
}

std::vector<double> json_numbers(const json& v, const std::string& field, std::size_t count) {
  const std::string what = count == 0 ? "must be an array of finite numbers"
                                      : "must be an array of " + std::to_string(count) + " finite numbers";
  if (!v.is_array() || (count != 0 && v.size() != count)) throw JsonFieldError{field, what};
  std::vector<double> out;
  out.reserve(v.size());
  for (const json& x : v) {
    if (!x.is_number() || !std::isfinite(x.get<double>())) throw JsonFieldError{field, what};
    out.push_back(x.get<double>());
  }
  return out;
}

}  // namespace omnilux
