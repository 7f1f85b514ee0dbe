// InputError and InvalidSetting (error.h): every bad input named by its file, field and value,
// and the one line the commands print for it.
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

std::string SettingProblem::Text() const { return field + " = '" + value + "': " + problem; }

SettingProblem SettingProblem::Within(const std::string& prefix) const {
  return {prefix.empty() ? field : prefix + "." + field, value, problem};
}

InputError InvalidSetting(const std::string& file, const SettingProblem& p, const std::string& field_prefix) {
  const SettingProblem q = p.Within(field_prefix);
  return InputError(file, q.field.empty() ? "settings" : q.field, q.value, q.problem);
}

void CheckFailed(const char* expr, const char* file, int line, const std::string& msg) {
  std::fprintf(stderr, "reachcast: check failed at %s:%d: %s: %s\n", file, line, expr, msg.c_str());
  std::abort();
}

}  // namespace reachcast
