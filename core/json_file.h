// Reading a JSON file with the error a user can act on: the file and what is wrong.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/checks.h"
#include "core/result.h"

namespace omnilux {

// kNotFound when the file cannot be opened, kInvalidInput ("FILE: not valid JSON at
// byte N") when it is not JSON.
Result<nlohmann::json> read_json_file(const std::filesystem::path& path);

// The fields of a JSON document, read with failures that name the field
// ("lamps[2].normal: must be an array of 3 finite numbers") instead of the JSON
// library's text, which names neither the file nor the field. The readers throw
// JsonFieldError; the caller adds the file's name. It is a std::exception, so one that a
// reader failed to catch still ends as an error message, not in std::terminate.
struct JsonFieldError : std::exception {
  JsonFieldError(std::string field_name, std::string reason)
      : field(std::move(field_name)), message(std::move(reason)), text_(field + ": " + message) {}
  const char* what() const noexcept override { return text_.c_str(); }
  const std::string& text() const { return text_; }

  std::string field;
  std::string message;

 private:
  std::string text_;
};

// "parent.key" ("key" at the top), "parent[i]".
std::string json_field(const std::string& parent, const std::string& key);
std::string json_index(const std::string& parent, std::size_t i);

// `j` as an object (field `field`); throws unless it is one.
const nlohmann::json& json_object(const nlohmann::json& j, const std::string& field);
// Member `key` of object `j` (field `parent`), or nullptr when it is absent.
const nlohmann::json* json_member(const nlohmann::json& j, const std::string& parent, const std::string& key);
// Member `key` of object `j`; throws when it is absent.
const nlohmann::json& json_required(const nlohmann::json& j, const std::string& parent, const std::string& key);

// The value `v` of field `field` as a finite number (in `range`, checked and described as
// check:: does for every input), an integer in [min, max], a string, or an array of finite
// numbers in `range` (of exactly `count` of them when count is not 0).
double json_number(const nlohmann::json& v, const std::string& field);
double json_number(const nlohmann::json& v, const std::string& field, const check::Range& range);
std::int64_t json_integer(const nlohmann::json& v, const std::string& field, std::int64_t min, std::int64_t max);
std::string json_string(const nlohmann::json& v, const std::string& field);
std::vector<double> json_numbers(const nlohmann::json& v, const std::string& field, std::size_t count = 0);
std::vector<double> json_numbers(const nlohmann::json& v, const std::string& field, const check::Range& range,
                                 std::size_t count = 0);

// Any finite number: what json_numbers checks when no range is given.
inline constexpr check::Range kAnyFinite{-HUGE_VAL, HUGE_VAL, ""};

template <std::size_t N>
std::array<double, N> json_numbers_n(const nlohmann::json& v, const std::string& field,
                                     const check::Range& range = kAnyFinite) {
  const std::vector<double> values = json_numbers(v, field, range, N);
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) out[i] = values[i];
  return out;
}

}  // namespace omnilux
