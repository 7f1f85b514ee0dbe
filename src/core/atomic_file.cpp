// Atomic outputs (atomic_file.h): files and folders built under NAME.partial, flushed and
// renamed into place whole, so that nothing cut short ever looks complete.
#include "reachcast/core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "reachcast/core/error.h"

namespace fs = std::filesystem;

namespace reachcast {

namespace {

std::string Reason(int err) { return err != 0 ? std::strerror(err) : "unknown error"; }

[[noreturn]] void Fail(const std::string& path, const std::string& step, int err) {
  throw InputError(path, step, Reason(err),
                   "cannot write the output (disk full, read-only or not permitted?); nothing was left behind");
}

// fsync of a file or folder by path (a folder's entry list, after a rename into it).
bool SyncPath(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) return false;
  const bool ok = ::fsync(fd) == 0 || errno == EINVAL;  // some filesystems cannot sync folders
  const int err = errno;
  ::close(fd);
  errno = err;
  return ok;
}

void SyncTree(const std::string& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) {
    if (!SyncPath(path, false)) Fail(path, "fsync", errno);
    return;
  }
  for (const auto& e : fs::recursive_directory_iterator(path, ec)) {
    if (e.is_regular_file(ec) && !SyncPath(e.path().string(), false)) Fail(e.path().string(), "fsync", errno);
  }
  SyncPath(path, true);
}

std::string Parent(const std::string& path) {
  const fs::path p = fs::path(path).parent_path();
  return p.empty() ? "." : p.string();
}

}  // namespace

std::string PartialPath(const std::string& path) { return path + ".partial"; }

void WriteFileAtomic(const std::string& path, const std::function<void(std::ostream&)>& write) {
  const std::string tmp = PartialPath(path);
  std::error_code ec;
  try {
    std::ofstream out;
    errno = 0;
    out.open(tmp, std::ios::binary | std::ios::trunc);
    if (!out) Fail(path, "create", errno);
    write(out);
    errno = 0;
    out.flush();
    if (!out) Fail(path, "write", errno);
    out.close();
    if (!out) Fail(path, "close", errno);
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  CommitAtomic(tmp, path);
}

void WriteFileAtomic(const std::string& path, const std::string& content) {
  WriteFileAtomic(path,
                  [&](std::ostream& o) { o.write(content.data(), static_cast<std::streamsize>(content.size())); });
}

void CommitAtomic(const std::string& temporary, const std::string& path) {
  std::error_code ec;
  try {
    SyncTree(temporary);
    const bool folder = fs::is_directory(temporary, ec);
    const std::string old = path + ".old";
    bool moved_aside = false;
    if (folder && fs::exists(path, ec)) {
      fs::remove_all(old, ec);
      fs::rename(path, old, ec);
      if (ec) Fail(path, "rename", ec.value());
      moved_aside = true;
    }
    fs::rename(temporary, path, ec);
    if (ec) {
      const int err = ec.value();
      if (moved_aside) fs::rename(old, path, ec);
      Fail(path, "rename", err);
    }
    SyncPath(Parent(path), true);
    if (moved_aside) fs::remove_all(old, ec);
  } catch (...) {
    fs::remove_all(temporary, ec);
    throw;
  }
}

AtomicDirectory::AtomicDirectory(std::string path, const std::function<bool(const std::string&)>& replaceable)
    : path_(std::move(path)), staging_(PartialPath(path_)) {
  std::error_code ec;
  if (fs::exists(path_, ec)) {
    if (!fs::is_directory(path_, ec)) {
      throw InputError(path_, "output", "a file", "exists and is not a folder; refusing to replace it");
    }
    if (!fs::is_empty(path_, ec) && !(replaceable && replaceable(path_))) {
      throw InputError(
          path_, "output", "a folder with other contents",
          "exists and is not an earlier output of this kind; refusing to replace it (choose another path)");
    }
  }
  fs::remove_all(staging_, ec);  // left by a killed run
  errno = 0;
  if (!fs::create_directories(staging_, ec) || ec) Fail(path_, "mkdir", ec ? ec.value() : errno);
}

AtomicDirectory::~AtomicDirectory() {
  if (committed_) return;
  std::error_code ec;
  fs::remove_all(staging_, ec);
}

std::string AtomicDirectory::operator/(const std::string& name) const { return (fs::path(staging_) / name).string(); }

void AtomicDirectory::Commit() {
  if (committed_) return;
  CommitAtomic(staging_, path_);
  committed_ = true;
}

OutputFolder::OutputFolder(std::string path) : path_(std::move(path)) {
  std::error_code ec;
  created_ = !fs::exists(path_, ec);
  errno = 0;
  fs::create_directories(path_, ec);
  if (ec || !fs::is_directory(path_, ec)) Fail(path_, "mkdir", ec ? ec.value() : errno);
}

OutputFolder::~OutputFolder() {
  if (keep_ || !created_) return;
  std::error_code ec;
  if (fs::is_empty(path_, ec)) fs::remove(path_, ec);
}

}  // namespace reachcast
