// The project's plain CSV reader (csv.h): a header and rows, without quoting.
#include "reachcast/io/csv.h"

#include <cerrno>
#include <cstring>

#include "reachcast/core/error.h"

namespace reachcast {

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur.push_back(c);
    }
  }
  out.push_back(cur);
  for (auto& f : out) {
    while (!f.empty() && f.front() == ' ') f.erase(f.begin());
    while (!f.empty() && f.back() == ' ') f.pop_back();
  }
  return out;
}

CsvReader::CsvReader(const std::string& path) : path_(path), in_(path) {
  if (!in_) throw InputError(path, "file", errno ? std::strerror(errno) : "unreadable", "cannot open the file");
  if (!std::getline(in_, header_line_)) throw InputError(path, "header", "", "empty file");
  if (!header_line_.empty() && header_line_.back() == '\r') header_line_.pop_back();
  header_ = SplitCsvLine(header_line_);
}

bool CsvReader::Next(std::vector<std::string>* fields) {
  while (std::getline(in_, text_)) {
    ++line_;
    if (!text_.empty() && text_.back() == '\r') text_.pop_back();
    if (text_.empty()) continue;
    *fields = SplitCsvLine(text_);
    return true;
  }
  return false;
}

}  // namespace reachcast
