// Outputs that appear only on success, and never over something unasked.
//
// StagedDir: a command's output folder. prepare() refuses a folder that
// already exists unless `force` (then commit() replaces it); the command
// writes into work() (a hidden sibling, ".NAME.partial-PID", on the same
// file system) and commit() renames it into place. Destroyed without
// commit() (an error, an exception), the work folder is removed: a failed
// run leaves nothing behind.
//
// StagedFile: the same for one file (work() is "NAME.partial-PID" beside it).
// Not thread safe; one per output.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <optional>
#include <string>
#include <system_error>

namespace seamtrack::cli {

class StagedDir {
 public:
  // Empty optional with *why when `final_dir` exists (and !force) or the
  // work folder cannot be made. `option` names the flag in messages.
  static std::optional<StagedDir> prepare(const std::filesystem::path& final_dir, bool force,
                                          const std::string& option, std::string* why) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path target = fs::weakly_canonical(fs::absolute(final_dir, ec), ec);
    if (ec || target.filename().empty() || target == target.root_path()) {
      *why = option + ": '" + final_dir.string() + "' is not a folder name";
      return std::nullopt;
    }
    // Never the working folder or one above it (--force replaces the folder).
    const fs::path cwd = fs::current_path(ec);
    const auto rel = cwd.lexically_relative(target);
    if (!rel.empty() && !rel.native().starts_with("..")) {
      *why = option + ": '" + final_dir.string() + "' holds the working folder; give a new folder";
      return std::nullopt;
    }
    if (fs::exists(fs::symlink_status(target, ec))) {
      if (!force) {
        *why = option + ": '" + final_dir.string() +
               "' already exists (give --force to replace it, or another folder)";
        return std::nullopt;
      }
      if (!fs::is_directory(target, ec)) {
        *why = option + ": '" + final_dir.string() + "' exists and is not a folder";
        return std::nullopt;
      }
    }
    StagedDir d;
    d.final_ = target;
    d.work_ = target.parent_path() /
              ("." + target.filename().string() + ".partial-" + std::to_string(::getpid()));
    fs::remove_all(d.work_, ec);
    if (!fs::create_directories(d.work_, ec) || ec) {
      *why = option + ": cannot create a folder beside '" + final_dir.string() +
             "': " + (ec ? ec.message() : std::string("failed"));
      return std::nullopt;
    }
    return d;
  }

  StagedDir(StagedDir&& o) noexcept
      : final_(std::move(o.final_)), work_(std::move(o.work_)), done_(o.done_) {
    o.done_ = true;
  }
  StagedDir& operator=(StagedDir&& o) noexcept {
    if (this != &o) {
      discard();
      final_ = std::move(o.final_);
      work_ = std::move(o.work_);
      done_ = o.done_;
      o.done_ = true;
    }
    return *this;
  }
  StagedDir(const StagedDir&) = delete;
  ~StagedDir() { discard(); }

  const std::filesystem::path& work() const { return work_; }
  const std::filesystem::path& final_dir() const { return final_; }
  // A path under work() as it will be named after commit().
  std::filesystem::path shown(const std::filesystem::path& p) const {
    const auto rel = p.lexically_relative(work_);
    return rel.empty() || rel.native().starts_with("..") ? p : final_ / rel;
  }

  // Moves the work folder into place (replacing an existing final folder
  // when prepare() was forced). False with *why if it cannot.
  bool commit(std::string* why) {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (fs::exists(final_, ec)) fs::remove_all(final_, ec);
    fs::rename(work_, final_, ec);
    if (ec) {
      *why = "cannot move the output into " + final_.string() + ": " + ec.message();
      return false;
    }
    done_ = true;
    return true;
  }

 private:
  StagedDir() = default;
  void discard() {
    if (!done_) {
      std::error_code ec;
      std::filesystem::remove_all(work_, ec);
      done_ = true;
    }
  }
  std::filesystem::path final_, work_;
  bool done_ = false;
};

class StagedFile {
 public:
  // Empty optional with *why when `final_file` exists (and !force) or is a folder.
  static std::optional<StagedFile> prepare(const std::filesystem::path& final_file, bool force,
                                           const std::string& option, std::string* why) {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (fs::is_directory(final_file, ec)) {
      *why = option + ": '" + final_file.string() + "' is a folder, not a file";
      return std::nullopt;
    }
    if (fs::exists(final_file, ec) && !force) {
      *why = option + ": '" + final_file.string() +
             "' already exists (give --force to replace it, or another name)";
      return std::nullopt;
    }
    const fs::path parent =
        final_file.parent_path().empty() ? fs::path(".") : final_file.parent_path();
    if (!fs::is_directory(parent, ec)) {
      *why = option + ": the folder '" + parent.string() + "' does not exist";
      return std::nullopt;
    }
    StagedFile f;
    f.final_ = final_file;
    f.work_ = parent / (final_file.filename().string() + ".partial-" + std::to_string(::getpid()));
    return f;
  }
  StagedFile(StagedFile&& o) noexcept
      : final_(std::move(o.final_)), work_(std::move(o.work_)), done_(o.done_) {
    o.done_ = true;
  }
  StagedFile& operator=(StagedFile&& o) noexcept {
    if (this != &o) {
      discard();
      final_ = std::move(o.final_);
      work_ = std::move(o.work_);
      done_ = o.done_;
      o.done_ = true;
    }
    return *this;
  }
  StagedFile(const StagedFile&) = delete;
  ~StagedFile() { discard(); }
  const std::filesystem::path& work() const { return work_; }
  const std::filesystem::path& final_file() const { return final_; }
  bool commit(std::string* why) {
    std::error_code ec;
    std::filesystem::rename(work_, final_, ec);
    if (ec) {
      *why = "cannot move the output into " + final_.string() + ": " + ec.message();
      return false;
    }
    done_ = true;
    return true;
  }

 private:
  StagedFile() = default;
  void discard() {
    if (!done_) {
      std::error_code ec;
      std::filesystem::remove(work_, ec);
      done_ = true;
    }
  }
  std::filesystem::path final_, work_;
  bool done_ = false;
};

}  // namespace seamtrack::cli
