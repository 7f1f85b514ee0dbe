// Errors for bad input: a file, config or message that the code cannot accept.
// Every InputError names the file (or stream), the field and the offending value, so a user
// can find and fix the input. Programmer errors abort (RC_CHECK); numerical trouble is a
// status plus a warning, never an InputError.
#pragma once

#include <stdexcept>
#include <string>

namespace reachcast {

class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string field, std::string value, std::string problem);

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }
  const std::string& value() const { return value_; }
  const std::string& problem() const { return problem_; }

 private:
  std::string file_, field_, value_, problem_;
};

// A setting an options struct cannot accept, as its IsValid() reports it: the field (dotted
// where nested: "augment.stretch"), its value as text, and what is wrong with it.
struct SettingProblem {
  std::string field, value, problem;
  std::string Text() const;  // "field = 'value': problem"
  // The same problem one level down: field "prefix.field".
  SettingProblem Within(const std::string& prefix) const;
};

// The InputError of a failed IsValid(): the file (or command) the settings came from, and the
// problem's field (under field_prefix when given), value and problem.
InputError InvalidSetting(const std::string& file, const SettingProblem& p, const std::string& field_prefix = "");

[[noreturn]] void CheckFailed(const char* expr, const char* file, int line, const std::string& msg);

}  // namespace reachcast

// Aborts with a message on a violated invariant (programmer error, never bad input).
#define RC_CHECK(cond, msg)                                                \
  do {                                                                     \
    if (!(cond)) ::reachcast::CheckFailed(#cond, __FILE__, __LINE__, msg); \
  } while (0)
