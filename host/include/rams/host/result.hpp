#pragma once
// The error convention of host code (CONTRIBUTING.md): a function that can fail on input or on the outside world
// returns Result<T>, a value or an Error whose message is one sentence naming what was wrong ("option
// '--baud': 7 is not in 50..4000000"). Exceptions are for programming errors and are caught only at a program's
// edge (main, a session's top), which turns them into an exit status or a closed connection.
#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace rams::host {

struct Error {
  std::string message;
};

template <class T = void>
class [[nodiscard]] Result {
 public:
  Result(T value) : state_(std::move(value)) {}  // NOLINT(google-explicit-constructor): return value;
  Result(Error error) : state_(std::move(error)) {}  // NOLINT(google-explicit-constructor): return Error{...};

  bool ok() const { return state_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() { assert(ok()); return std::get<0>(state_); }
  const T& value() const { assert(ok()); return std::get<0>(state_); }
  T& operator*() { return value(); }
  const T& operator*() const { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  /// The sentence; only when !ok().
  const std::string& error() const { assert(!ok()); return std::get<1>(state_).message; }

 private:
  std::variant<T, Error> state_;
};

template <>
class [[nodiscard]] Result<void> {
 public:
  Result() = default;
  Result(Error error) : error_(std::move(error.message)), failed_(true) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return !failed_; }
  explicit operator bool() const { return ok(); }
  const std::string& error() const { assert(failed_); return error_; }

 private:
  std::string error_;
  bool failed_ = false;
};

}  // namespace rams::host
