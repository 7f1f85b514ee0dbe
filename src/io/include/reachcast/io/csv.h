// A minimal reader of the project's plain CSV files (no quoting: fields never contain commas):
// the header, then rows, with blank lines skipped, '\r' dropped and spaces around fields trimmed.
#pragma once

#include <fstream>
#include <string>
#include <vector>

namespace reachcast {

std::vector<std::string> SplitCsvLine(const std::string& line);

class CsvReader {
 public:
  // InputError when the file cannot be opened or has no header line.
  explicit CsvReader(const std::string& path);
  const std::vector<std::string>& header() const { return header_; }
  const std::string& header_line() const { return header_line_; }
  // The next non-blank row; false at the end. line() is its 1-based line number.
  bool Next(std::vector<std::string>* fields);
  int line() const { return line_; }
  const std::string& text() const { return text_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::ifstream in_;
  std::vector<std::string> header_;
  std::string header_line_, text_;
  int line_ = 1;
};

}  // namespace reachcast
