// Every output of reachcast goes through these: a file or a folder is built under a temporary
// sibling name (PATH.partial), flushed to disk, and renamed over PATH only when whole. A crash,
// a kill or a full disk never leaves an output that looks complete, and an earlier output of
// the same name stays untouched until the new one replaces it. On any failure the temporary
// is removed and an InputError names the path, the step that failed and the system's reason.
#pragma once

#include <functional>
#include <iosfwd>
#include <string>

namespace reachcast {

// The temporary sibling an atomic output of PATH is built under.
std::string PartialPath(const std::string& path);

// Writes content (text or binary) to PATH atomically.
void WriteFileAtomic(const std::string& path, const std::string& content);
// Writes what `write` puts on the stream to PATH atomically; an exception from `write` removes
// the temporary and propagates.
void WriteFileAtomic(const std::string& path, const std::function<void(std::ostream&)>& write);

// Flushes a finished temporary file or folder to disk and renames it over PATH (a folder
// replaces an earlier one whole: the old one is moved aside first and removed once the new one
// is in place). On failure the temporary is removed and PATH is left as it was.
void CommitAtomic(const std::string& temporary, const std::string& path);

// A folder output: built under PATH.partial (a stale one from a killed run is removed first),
// moved into place by Commit(), removed by the destructor when never committed. An existing
// PATH is only ever replaced when it is empty or `replaceable(PATH)` says it is an earlier
// output of the same kind: anything else is an InputError before any work is done, so a
// mistyped --out never deletes a user's folder.
class AtomicDirectory {
 public:
  AtomicDirectory(std::string path, const std::function<bool(const std::string&)>& replaceable);
  ~AtomicDirectory();
  AtomicDirectory(const AtomicDirectory&) = delete;
  AtomicDirectory& operator=(const AtomicDirectory&) = delete;

  const std::string& path() const { return path_; }
  const std::string& staging() const { return staging_; }
  std::string operator/(const std::string& name) const;  // a path inside the staging folder
  void Commit();
  bool committed() const { return committed_; }

 private:
  std::string path_, staging_;
  bool committed_ = false;
};

// A folder that outputs are written into one by one (each atomically), with what must survive
// a failure inside it (a run's checkpoints): created if missing; when the work fails before
// Keep(), a folder this object created is removed again if it is still empty, so a failed
// command leaves nothing behind.
class OutputFolder {
 public:
  explicit OutputFolder(std::string path);  // InputError naming the path when it cannot be made
  ~OutputFolder();
  OutputFolder(const OutputFolder&) = delete;
  OutputFolder& operator=(const OutputFolder&) = delete;
  void Keep() { keep_ = true; }

 private:
  std::string path_;
  bool created_ = false, keep_ = false;
};

}  // namespace reachcast
