// reachnet.ts.in's template directives (its header says what they are and why the network
// needs them), applied for one configuration.
#include "definition.h"

#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/model/networks.h"

namespace reachcast::model {
namespace {

bool StartsWith(const std::string& s, const std::string& prefix) { return s.compare(0, prefix.size(), prefix) == 0; }

// A line of nothing but a comment (any indentation).
bool IsComment(const std::string& line) {
  const size_t at = line.find_first_not_of(' ');
  return at != std::string::npos && line[at] == '#';
}

class Expander {
 public:
  Expander(const ModelConfig& c, const std::string& text) : c_(c) {
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) lines_.push_back(line);
  }

  std::string Run() {
    std::string out = Block(true, {}, "");
    RC_CHECK(i_ == lines_.size(), "reachnet.ts.in line " + std::to_string(i_) + ": a directive closes nothing");
    return out;
  }

 private:
  using Names = std::map<std::string, std::string>;

  bool Flag(const std::string& name) const {
    if (name == "face") return c_.face;
    if (name == "imu") return c_.imu;
    if (name == "depth") return c_.depth;
    if (name == "face_relative") return c_.face && c_.face_relative;
    if (name == "face_per_frame") return c_.face && c_.face_per_frame;
    if (name == "depth_relative") return c_.depth && c_.depth_relative;
    RC_CHECK(false, "reachnet.ts.in line " + std::to_string(i_) + ": unknown #if flag '" + name + "'");
    return false;
  }

  std::vector<std::string> List(const std::string& name) const {
    std::vector<std::string> items;
    if (name == "sequence_branches") {
      if (c_.face) items.push_back("face");
      if (c_.imu) items.push_back("imu");
    } else if (name == "classifier_hidden") {
      for (size_t k = 0; k < c_.classifier_hidden.size(); ++k) items.push_back(std::to_string(k));
    } else {
      RC_CHECK(false, "reachnet.ts.in line " + std::to_string(i_) + ": unknown #for list '" + name + "'");
    }
    return items;
  }

  static std::string Substitute(std::string line, const Names& names) {
    for (const auto& [key, value] : names) {
      const std::string token = "{" + key + "}";
      for (size_t at = line.find(token); at != std::string::npos; at = line.find(token, at + value.size())) {
        line.replace(at, token.size(), value);
      }
    }
    return line;
  }

  // Lines up to the directive `until` closes ("" at the top: the end of the text).
  std::string Block(bool emit, const Names& names, const std::string& until) {
    std::string out;
    while (i_ < lines_.size()) {
      const std::string& line = lines_[i_++];
      if (line == "#endif" || line == "#end") {
        RC_CHECK(line == until, "reachnet.ts.in line " + std::to_string(i_) + ": " + line + " where " +
                                    (until.empty() ? std::string("nothing is open") : until + " was expected"));
        return out;
      }
      if (StartsWith(line, "#if ")) {
        std::string flag = line.substr(4);
        const bool negated = StartsWith(flag, "not ");
        if (negated) flag = flag.substr(4);
        out += Block(emit && Flag(flag) != negated, names, "#endif");
      } else if (StartsWith(line, "#for ")) {
        std::istringstream words(line.substr(5));
        std::string var, in, list;
        words >> var >> in >> list;
        RC_CHECK(in == "in" && !list.empty(),
                 "reachnet.ts.in line " + std::to_string(i_) + ": expected #for NAME in LIST");
        const size_t body = i_;
        const std::vector<std::string> items = List(list);
        if (items.empty()) Block(false, names, "#end");
        for (const std::string& item : items) {
          i_ = body;
          Names inner = names;
          inner[var] = item;
          out += Block(emit, inner, "#end");
        }
      } else if (emit && IsComment(line)) {
        continue;  // for the reader of reachnet.ts.in, not for the compiler
      } else if (emit) {
        out += Substitute(line, names) + "\n";
      }
    }
    RC_CHECK(until.empty(), "reachnet.ts.in: " + until + " missing at the end");
    return out;
  }

  const ModelConfig& c_;
  std::vector<std::string> lines_;
  size_t i_ = 0;
};

}  // namespace

std::string TorchScriptSource(const ModelConfig& c) { return Expander(c, kReachNetSource).Run(); }

}  // namespace reachcast::model
