// Strict reading of one JSON object for the config files (model presets, run configs): a key's
// value must have the field's type (integers in range), and finish() rejects keys nobody read.
// Errors are std::invalid_argument "<where>.<key>: <problem>", e.g.
// "model.resolution: expected an integer, got 32.5".
#pragma once
#include <cstdint>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "json_text.h"

namespace genudc {

class StrictJsonReader {
 public:
  using json = nlohmann::json;

  StrictJsonReader(const json& j, std::string where) : j_(j), where_(std::move(where)) {
    if (!j.is_object()) fail(where_, "expected a JSON object, got " + json_excerpt(j));
  }

  // Leaves `out` as it is when the key is absent. T: bool, an integer type, a floating type,
  // std::string or std::vector<int>.
  template <class T>
  void read(const char* key, T& out) {
    const json* v = child(key);
    if (!v) return;
    if constexpr (std::is_same_v<T, bool>) {
      if (!v->is_boolean()) fail(at(key), "expected true or false, got " + json_excerpt(*v));
      out = v->get<bool>();
    } else if constexpr (std::is_integral_v<T>) {
      out = integer<T>(*v, at(key));
    } else if constexpr (std::is_floating_point_v<T>) {
      if (!v->is_number()) fail(at(key), "expected a number, got " + json_excerpt(*v));
      out = v->get<T>();
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!v->is_string()) fail(at(key), "expected a string, got " + json_excerpt(*v));
      out = v->get<std::string>();
    } else {
      static_assert(std::is_same_v<T, std::vector<int>>, "StrictJsonReader::read: unsupported type");
      out = integers<int>(*v, at(key));
    }
  }

  // The value of a key (marked as read), or nullptr when absent.
  const json* child(const char* key) {
    seen_.insert(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }

  // Throws for the first key that was never read.
  void finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!seen_.count(it.key())) fail(at(it.key()), "unknown key");
  }

  std::string at(const std::string& key) const { return where_.empty() ? key : where_ + "." + key; }

  [[noreturn]] static void fail(const std::string& where, const std::string& problem) {
    throw std::invalid_argument(where + ": " + problem);
  }

  // v as an integer of type T, in range; a float, or anything else, is an error (nlohmann's own
  // conversion of a float out of T's range is undefined behaviour).
  template <class T>
  static T integer(const json& v, const std::string& where) {
    if (!v.is_number_integer()) fail(where, "expected an integer, got " + json_excerpt(v));
    const bool fits = v.is_number_unsigned() ? v.get<uint64_t>() <= uint64_t(std::numeric_limits<T>::max())
                                             : v.get<int64_t>() >= int64_t(std::numeric_limits<T>::min()) &&
                                                   (v.get<int64_t>() < 0 ||
                                                    uint64_t(v.get<int64_t>()) <= uint64_t(std::numeric_limits<T>::max()));
    if (!fits) fail(where, "out of range: " + json_excerpt(v));
    return v.is_number_unsigned() ? T(v.get<uint64_t>()) : T(v.get<int64_t>());
  }

  // v as an array of such integers.
  template <class T>
  static std::vector<T> integers(const json& v, const std::string& where) {
    if (!v.is_array()) fail(where, "expected an array of integers, got " + json_excerpt(v));
    std::vector<T> out;
    for (const json& e : v) out.push_back(integer<T>(e, where));
    return out;
  }

 private:
  const json& j_;
  std::string where_;
  std::set<std::string> seen_;
};

}  // namespace genudc
