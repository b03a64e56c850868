// JSON text for files and messages. nlohmann::json::dump throws type_error.316 on a string that is
// not UTF-8 (e.g. a file name with raw bytes), which would lose a whole summary after the work is
// done; json_text writes such bytes as U+FFFD instead and never throws.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace genudc {

// indent < 0: one line (as dump()); otherwise pretty-printed with `indent` spaces.
inline std::string json_text(const nlohmann::json& j, int indent = -1) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace genudc
