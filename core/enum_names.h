// An enumeration's names in one table beside the enumeration: the config and scene
// readers, the printers, the JSON writers and the status page all spell a value from
// it, so a name cannot differ between two of them.
//
//   enum class CameraRole { kViewport, kFisheye };
//   inline constexpr EnumNames<CameraRole, 2> kCameraRoleNames{{
//       {CameraRole::kViewport, "viewport"}, {CameraRole::kFisheye, "fisheye"}}};
//   name_of(kCameraRoleNames, role);          // "viewport"
//   value_of(kCameraRoleNames, "fisheye");    // CameraRole::kFisheye
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace omnilux {

template <class E>
struct EnumName {
  E value;
  std::string_view name;
};

template <class E, std::size_t N>
using EnumNames = std::array<EnumName<E>, N>;

// The name of `value`; "?" for a value the table lacks (a cast from a bad integer).
template <class E>
constexpr std::string_view name_of(std::span<const EnumName<E>> table, E value) {
  for (const EnumName<E>& e : table) {
    if (e.value == value) return e.name;
  }
  return "?";
}

template <class E, std::size_t N>
constexpr std::string_view name_of(const EnumNames<E, N>& table, E value) {
  return name_of(std::span<const EnumName<E>>(table), value);
}

template <class E, std::size_t N>
constexpr std::optional<E> value_of(const EnumNames<E, N>& table, std::string_view name) {
  for (const EnumName<E>& e : table) {
    if (e.name == name) return e.value;
  }
  return std::nullopt;
}

// The table as (name, value) pairs, in its order: what the schema's choice() takes.
template <class E, std::size_t N>
std::vector<std::pair<std::string, E>> name_choices(const EnumNames<E, N>& table) {
  std::vector<std::pair<std::string, E>> out;
  for (const EnumName<E>& e : table) out.emplace_back(std::string(e.name), e.value);
  return out;
}

// The table's names in its order, joined by ", ": for a message ("one of ...").
template <class E, std::size_t N>
std::string joined_names(const EnumNames<E, N>& table) {
  std::string out;
  for (const EnumName<E>& e : table) out += (out.empty() ? "" : ", ") + std::string(e.name);
  return out;
}

}  // namespace omnilux
