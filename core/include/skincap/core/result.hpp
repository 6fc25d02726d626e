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

// A value or an Error. Deliberately small: the standard's std::expected needs C++23.
template <class T>
class [[nodiscard]] Result {
  public:
    Result(T value) : v_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
    Result(Error error) : v_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

    bool ok() const { return v_.index() == 0; }
    explicit operator bool() const { return ok(); }

    T& value() & { return std::get<0>(v_); }
    const T& value() const& { return std::get<0>(v_); }
    T&& value() && { return std::get<0>(std::move(v_)); }
    T& operator*() & { return value(); }
    const T& operator*() const& { return value(); }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }

    const Error& error() const { return std::get<1>(v_); }

  private:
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
    const Error& error() const { return err_; }

  private:
    Error err_;
    bool ok_ = true;
};

using Status = Result<void>;

}  // namespace skincap
