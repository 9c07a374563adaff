// Result<T>: a value or an error, after std::expected (C++23), for code that must not
// throw: drivers, the daemon, and loaders whose callers keep running on bad input.
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>
#include <variant>

#include "core/error.h"

namespace omnilux {

struct Failure {
  ErrorCode code = ErrorCode::kRuntime;
  std::string message;

  [[noreturn]] void raise() const { throw Error(code, message); }
};

inline Failure fail(ErrorCode code, std::string message) { return Failure{code, std::move(message)}; }

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : state_(std::in_place_index<0>, std::move(value)) {}  // NOLINT: implicit by design
  Result(Failure failure) : state_(std::in_place_index<1>, std::move(failure)) {}  // NOLINT

  bool ok() const { return state_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & {
    if (!ok()) error().raise();
    return std::get<0>(state_);
  }
  const T& value() const& {
    if (!ok()) error().raise();
    return std::get<0>(state_);
  }
  T&& value() && {
    if (!ok()) error().raise();
    return std::get<0>(std::move(state_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  const Failure& error() const {
    assert(!ok());
    return std::get<1>(state_);
  }

 private:
  std::variant<T, Failure> state_;
};

template <>
class [[nodiscard]] Result<void> {
 public:
  Result() = default;
  Result(Failure failure) : failure_(std::move(failure)) {}  // NOLINT: implicit by design

  bool ok() const { return !failure_.has_value(); }
  explicit operator bool() const { return ok(); }
  void value() const {
    if (!ok()) failure_->raise();
  }
  const Failure& error() const {
    assert(!ok());
    return *failure_;
  }

 private:
  std::optional<Failure> failure_;
};

using Status = Result<void>;

}  // namespace omnilux
