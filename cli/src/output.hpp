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
// Both share StagedPath (the move, the commit, the clean-up). Not thread
// safe; one per output.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <optional>
#include <string>
#include <system_error>
#include <utility>

namespace seamtrack::cli {

// What StagedDir and StagedFile share: a work path that commit() moves onto
// the final path and that is removed when destroyed without commit().
class StagedPath {
 public:
  StagedPath(StagedPath&& o) noexcept
      : final_(std::move(o.final_)), work_(std::move(o.work_)), done_(o.done_) {
    o.done_ = true;
  }
  StagedPath& operator=(StagedPath&& o) noexcept {
    if (this != &o) {
      discard();
      final_ = std::move(o.final_);
      work_ = std::move(o.work_);
      done_ = o.done_;
      o.done_ = true;
    }
    return *this;
  }
  StagedPath(const StagedPath&) = delete;
  StagedPath& operator=(const StagedPath&) = delete;
  ~StagedPath() { discard(); }

  const std::filesystem::path& work() const { return work_; }

  // Moves the work path into place. A work folder replaces an existing
  // final folder whole (prepare() allowed that only when forced); a work
  // file replaces the final file in one rename. False with *why if it cannot.
  bool commit(std::string* why) {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (fs::is_directory(work_, ec) && fs::exists(final_, ec)) fs::remove_all(final_, ec);
    fs::rename(work_, final_, ec);
    if (ec) {
      *why = "cannot move the output into " + final_.string() + ": " + ec.message();
      return false;
    }
    done_ = true;
    return true;
  }

 protected:
  StagedPath(std::filesystem::path final_path, std::filesystem::path work_path)
      : final_(std::move(final_path)), work_(std::move(work_path)) {}
  std::filesystem::path final_, work_;

 private:
  void discard() {
    if (!done_) {
      std::error_code ec;
      std::filesystem::remove_all(work_, ec);
      done_ = true;
    }
  }
  bool done_ = false;
};

class StagedDir : public StagedPath {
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
    StagedDir d(target, target.parent_path() / ("." + target.filename().string() + ".partial-" +
                                                std::to_string(::getpid())));
    fs::remove_all(d.work_, ec);
    if (!fs::create_directories(d.work_, ec) || ec) {
      *why = option + ": cannot create a folder beside '" + final_dir.string() +
             "': " + (ec ? ec.message() : std::string("failed"));
      return std::nullopt;
    }
    return d;
  }

  const std::filesystem::path& final_dir() const { return final_; }
  // A path under work() as it will be named after commit().
  std::filesystem::path shown(const std::filesystem::path& p) const {
    const auto rel = p.lexically_relative(work_);
    return rel.empty() || rel.native().starts_with("..") ? p : final_ / rel;
  }

 private:
  StagedDir(std::filesystem::path final_path, std::filesystem::path work_path)
      : StagedPath(std::move(final_path), std::move(work_path)) {}
};

class StagedFile : public StagedPath {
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
    return StagedFile(final_file, parent / (final_file.filename().string() + ".partial-" +
                                            std::to_string(::getpid())));
  }

  const std::filesystem::path& final_file() const { return final_; }

 private:
  StagedFile(std::filesystem::path final_path, std::filesystem::path work_path)
      : StagedPath(std::move(final_path), std::move(work_path)) {}
};

}  // namespace seamtrack::cli
