// SPDX-License-Identifier: Apache-2.0
// Errors as values for core, hal and net: a failing call returns an Error that names what failed
// (file, field, packet), never throws. Exceptions are for start-up code in firmware/ and tools/.
#pragma once

#include <string>
#include <utility>
#include <variant>

namespace skincap {

enum class Errc {
    invalid_argument,  // caller passed something unusable
    not_found,         // file, device, key or frame absent
    io_error,          // read/write failed
    parse_error,       // malformed content (names the field)
    not_supported,     // optional ability the backend lacks
    timeout,
    unavailable,  // resource busy or stopped
    internal,
};

const char* errc_name(Errc code);

struct Error {
    Errc code = Errc::internal;
    std::string message;
    // A module's own finer kind, for callers that act on it (e.g. core::RestFailure); 0: none.
    int detail = 0;
};

inline Error make_error(Errc code, std::string message, int detail = 0) {
    return Error{code, std::move(message), detail};
}

// Reading the value of an Error, or the Error of a value, is a bug in the caller, not a runtime
// fault: it is asserted in every build (the message on stderr, then abort), never thrown.
[[noreturn]] void result_misuse(const char* what);

// A value or an Error. Deliberately small: the standard's std::expected needs C++23.
template <class T>
class [[nodiscard]] Result {
  public:
    Result(T value) : v_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
    Result(Error error) : v_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

    bool ok() const { return v_.index() == 0; }
    explicit operator bool() const { return ok(); }

    T& value() & { return *value_ptr(); }
    const T& value() const& { return *value_ptr(); }
    T&& value() && { return std::move(*value_ptr()); }
    T& operator*() & { return value(); }
    const T& operator*() const& { return value(); }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }

    const Error& error() const {
        const Error* e = std::get_if<1>(&v_);
        if (e == nullptr)
            result_misuse("Result::error() of a value");
        return *e;
    }

  private:
    T* value_ptr() {
        T* v = std::get_if<0>(&v_);
        if (v == nullptr)
            result_misuse("Result::value() of an error");
        return v;
    }
    const T* value_ptr() const { return const_cast<Result*>(this)->value_ptr(); }

    std::variant<T, Error> v_;
};

template <>
class [[nodiscard]] Result<void> {
  public:
    Result() = default;
    Result(Error error)
        : err_(std::move(error)), ok_(false) {}  // NOLINT(google-explicit-constructor)

    bool ok() const { return ok_; }
    explicit operator bool() const { return ok_; }
    const Error& error() const { return err_; }  // of a success: an empty internal Error

  private:
    Error err_;
    bool ok_ = true;
};

using Status = Result<void>;

}  // namespace skincap
