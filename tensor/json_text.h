// JSON text in and out, safe on hostile input.
//   json_text: nlohmann::json::dump throws type_error.316 on a string that is not UTF-8 (e.g. a file
//     name with raw bytes), which would lose a whole summary after the work is done; json_text writes
//     such bytes as U+FFFD instead. It refuses (std::invalid_argument) a NaN or infinite number, which
//     dump would silently write as null: no output file holds a non-finite metric.
//   json_excerpt: a value for an error message, one line, at most ~80 characters.
//   parse_json_bounded: nlohmann::json::parse with nesting limited to kMaxJsonDepth, so a small
//     hostile file (10^5 nested '[') is a clear error instead of a stack overflow in later recursive
//     code (dump, copies, comparisons). Throws std::invalid_argument with nlohmann's message.
#pragma once
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace genudc {

constexpr int kMaxJsonDepth = 64;

namespace detail {
// The JSON pointer of the first NaN/inf number in `j` ("" if none); `at` is the pointer of `j`.
inline bool find_non_finite(const nlohmann::json& j, const std::string& at, std::string& where) {
  if (j.is_number_float() && !std::isfinite(j.get<double>())) {
    where = at.empty() ? "/" : at;
    return true;
  }
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it)
      if (find_non_finite(it.value(), at + "/" + it.key(), where)) return true;
  } else if (j.is_array()) {
    for (size_t i = 0; i < j.size(); ++i)
      if (find_non_finite(j[i], at + "/" + std::to_string(i), where)) return true;
  }
  return false;
}
}  // namespace detail

// indent < 0: one line (as dump()); otherwise pretty-printed with `indent` spaces.
inline std::string json_text(const nlohmann::json& j, int indent = -1) {
  std::string where;
  if (detail::find_non_finite(j, "", where))
    throw std::invalid_argument("refusing to write a NaN or infinite number (at JSON " + where + ")");
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

// A metric that may be undefined (NaN, e.g. the edge Chamfer of an output without edge samples):
// the number, or null, so the summary is written instead of refused.
inline nlohmann::json json_number_or_null(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
}

inline std::string json_excerpt(const nlohmann::json& j) {
  std::string s = j.dump(-1, ' ', true, nlohmann::json::error_handler_t::replace);  // ASCII: no raw bytes
  return s.size() > 80 ? s.substr(0, 77) + "..." : s;
}

template <class It>
nlohmann::json parse_json_bounded(It begin, It end) {
  const nlohmann::json::parser_callback_t limit = [](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
    if (depth > kMaxJsonDepth)
      throw std::invalid_argument("JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    return true;
  };
  try {
    return nlohmann::json::parse(begin, end, limit);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(e.what());
  }
}
inline nlohmann::json parse_json_bounded(const std::string& text) { return parse_json_bounded(text.begin(), text.end()); }

}  // namespace genudc
