#include "reachcast/core/error.h"

#include <cstdio>
#include <cstdlib>

namespace reachcast {

namespace {
std::string Compose(const std::string& file, const std::string& field, const std::string& value,
                    const std::string& problem) {
  std::string s = file.empty() ? std::string("<input>") : file;
  if (!field.empty()) s += ": " + field;
  if (!value.empty()) s += " = '" + value + "'";
  s += ": " + problem;
  return s;
}
}  // namespace

InputError::InputError(std::string file, std::string field, std::string value, std::string problem)
    : std::runtime_error(Compose(file, field, value, problem)),
      file_(std::move(file)),
      field_(std::move(field)),
      value_(std::move(value)),
      problem_(std::move(problem)) {}

InputError InvalidSetting(const std::string& file, const std::string& message, const std::string& field_prefix) {
  const size_t eq = message.find(" = '");
  const size_t end = eq == std::string::npos ? std::string::npos : message.find("': ", eq + 4);
  if (eq == std::string::npos || end == std::string::npos) {
    return InputError(file, field_prefix.empty() ? "settings" : field_prefix, "", message);
  }
  const std::string field = message.substr(0, eq);
  return InputError(file, field_prefix.empty() ? field : field_prefix + "." + field, message.substr(eq + 4, end - eq - 4),
                    message.substr(end + 3));
}

void CheckFailed(const char* expr, const char* file, int line, const std::string& msg) {
  std::fprintf(stderr, "reachcast: check failed at %s:%d: %s: %s\n", file, line, expr, msg.c_str());
  std::abort();
}

}  // namespace reachcast
