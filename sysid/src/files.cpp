#include "sysid/files.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <new>
#include <random>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "file_descriptor.hpp"
#include "file_text.hpp"
#include "sysid/csv.hpp"

namespace sysid {
namespace fs = std::filesystem;

namespace {

std::string Bytes(std::size_t bytes) {
  std::ostringstream text;
  if (bytes >= (std::size_t{1} << 30) && bytes % (std::size_t{1} << 30) == 0) {
    text << (bytes >> 30) << " GiB";
  } else if (bytes >= (std::size_t{1} << 20) && bytes % (std::size_t{1} << 20) == 0) {
    text << (bytes >> 20) << " MiB";
  } else {
    text << bytes << " bytes";
  }
  return text.str();
}

std::size_t LimitFromEnvironment(const char* name, std::size_t fallback) {
  const char* text = std::getenv(name);
  if (text == nullptr || *text == '\0') return fallback;
  std::size_t value = 0;
  const char* end = text + std::strlen(text);
  const auto result = std::from_chars(text, end, value);
  if (result.ec != std::errc() || result.ptr != end || value == 0) {
    throw std::invalid_argument(std::string(name) + "='" + text +
                                "': expected a positive whole number of bytes");
  }
  return value;
}

[[noreturn]] void ThrowFile(const fs::path& path, const std::string& what) {
  throw std::runtime_error(path.string() + ": " + what);
}

using Descriptor = internal::FileDescriptor;

bool ProcessRuns(long pid) {
  if (pid <= 0) return true;  // not ours to judge
  return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

// The PID in a temporary's name ".NAME.tmp.PID.N" (with `prefix` = ".NAME.tmp."), or -1.
long TemporaryPid(const std::string& entry, const std::string& prefix) {
  if (entry.size() <= prefix.size() || entry.compare(0, prefix.size(), prefix) != 0) return -1;
  const std::string rest = entry.substr(prefix.size());
  const std::size_t dot = rest.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == rest.size()) return -1;
  long pid = -1;
  const auto result = std::from_chars(rest.data(), rest.data() + dot, pid);
  if (result.ec != std::errc() || result.ptr != rest.data() + dot) return -1;
  for (std::size_t i = dot + 1; i < rest.size(); ++i) {
    if (rest[i] < '0' || rest[i] > '9') return -1;
  }
  return pid;
}

}  // namespace

void InputLimits::Validate() const {
  if (max_bytes == 0) throw std::invalid_argument("InputLimits::max_bytes: must be > 0");
  if (max_line_bytes == 0) throw std::invalid_argument("InputLimits::max_line_bytes: must be > 0");
}

const InputLimits& CurrentInputLimits() {
  static const InputLimits limits = [] {
    InputLimits l;
    l.max_bytes = LimitFromEnvironment("SINDY_MAX_INPUT_BYTES", l.max_bytes);
    l.max_line_bytes = LimitFromEnvironment("SINDY_MAX_LINE_BYTES", l.max_line_bytes);
    return l;
  }();
  return limits;
}

namespace {

// The 1-based number of the line that starts at `line_start` of `text`.
long LineNumberAt(const char* text, std::size_t line_start) {
  return 1 + static_cast<long>(std::count(text, text + line_start, '\n'));
}

[[noreturn]] void ThrowLineTooLong(const fs::path& path, long line, const InputLimits& limits) {
  ThrowFile(path, "line " + std::to_string(line) + " is longer than " +
                      Bytes(limits.max_line_bytes) +
                      " (not a text file? raise SINDY_MAX_LINE_BYTES to read it)");
}

// Opens `path` for reading and fstat()s it; refuses a directory and a regular file over the size
// limit before anything is read.
Descriptor OpenInput(const fs::path& path, const InputLimits& limits, struct stat& status) {
  limits.Validate();
  Descriptor file(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (file.get() < 0) ThrowFile(path, std::string("cannot open the file: ") + std::strerror(errno));
  if (::fstat(file.get(), &status) != 0) {
    ThrowFile(path, std::string("cannot read the file: ") + std::strerror(errno));
  }
  if (S_ISDIR(status.st_mode)) ThrowFile(path, "is a directory; expected a file");
  if (S_ISREG(status.st_mode) && static_cast<std::size_t>(status.st_size) > limits.max_bytes) {
    ThrowFile(path, "the file has " + std::to_string(status.st_size) + " bytes, more than the " +
                        Bytes(limits.max_bytes) +
                        " an input may have (raise SINDY_MAX_INPUT_BYTES to read it)");
  }
  return file;
}

// The rest of an opened input (see OpenInput), within `limits`.
std::string ReadOpenedInput(const Descriptor& file, const struct stat& status, const fs::path& path,
                            const InputLimits& limits) {
  const bool regular = S_ISREG(status.st_mode);
  std::string text;
  try {
    // A regular file in one allocation of its size; a pipe or device in growing chunks.
    std::size_t capacity = regular ? static_cast<std::size_t>(status.st_size) + 1 : 1 << 16;
    capacity = std::min(capacity, limits.max_bytes + 1);
    text.resize(capacity);
    std::size_t size = 0;
    std::size_t line_start = 0;  // offset of the current (unfinished) line
    while (true) {
      if (size == text.size()) text.resize(std::min(2 * text.size(), limits.max_bytes + 1));
      const ssize_t count = ::read(file.get(), text.data() + size, text.size() - size);
      if (count < 0) {
        if (errno == EINTR) continue;
        ThrowFile(path, std::string("cannot read the file: ") + std::strerror(errno));
      }
      if (count == 0) break;
      std::size_t at = size;
      size += static_cast<std::size_t>(count);
      const auto line_too_long = [&](std::size_t end) { return end - line_start > limits.max_line_bytes; };
      bool too_long = false;
      while (const void* newline = std::memchr(text.data() + at, '\n', size - at)) {
        const std::size_t end = static_cast<std::size_t>(static_cast<const char*>(newline) - text.data());
        if (line_too_long(end)) {
          too_long = true;
          break;
        }
        line_start = at = end + 1;
      }
      if (too_long || line_too_long(size)) {
        ThrowLineTooLong(path, LineNumberAt(text.data(), line_start), limits);
      }
      if (size > limits.max_bytes) {
        ThrowFile(path, "more than the " + Bytes(limits.max_bytes) +
                            " an input may have (an endless pipe or device? raise "
                            "SINDY_MAX_INPUT_BYTES to read it)");
      }
    }
    text.resize(size);
  } catch (const std::bad_alloc&) {
    ThrowFile(path, "not enough memory to read the file");
  } catch (const std::length_error&) {
    ThrowFile(path, "not enough memory to read the file");
  }
  return text;
}

}  // namespace

std::string ReadFileBounded(const fs::path& path, const InputLimits& limits) {
  struct stat status {};
  const Descriptor file = OpenInput(path, limits, status);
  return ReadOpenedInput(file, status, path, limits);
}

namespace internal {

FileText::FileText(const fs::path& path, const InputLimits& limits) {
  struct stat status {};
  Descriptor file = OpenInput(path, limits, status);
  if (!S_ISREG(status.st_mode) || status.st_size == 0) {
    copy_ = ReadOpenedInput(file, status, path, limits);
    view_ = copy_;
    return;
  }
  const std::size_t size = static_cast<std::size_t>(status.st_size);
  void* mapping = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, file.get(), 0);
  if (mapping == MAP_FAILED) {  // e.g. a file system without mmap: read it instead
    copy_ = ReadOpenedInput(file, status, path, limits);
    view_ = copy_;
    return;
  }
  mapping_ = mapping;
  mapped_bytes_ = size;
  const char* const text = static_cast<const char*>(mapping);
  view_ = std::string_view(text, size);
  // The line-length limit, as ReadFileBounded checks it (no line can break it in a file that is
  // not longer than the limit, the usual case: then there is nothing to scan).
  std::size_t line_start = size <= limits.max_line_bytes ? size : 0;
  while (line_start < size) {
    const void* newline = std::memchr(text + line_start, '\n', size - line_start);
    const std::size_t end =
        newline ? static_cast<std::size_t>(static_cast<const char*>(newline) - text) : size;
    if (end - line_start > limits.max_line_bytes) {
      const long line = LineNumberAt(text, line_start);
      ::munmap(mapping_, mapped_bytes_);
      mapping_ = nullptr;
      ThrowLineTooLong(path, line, limits);
    }
    line_start = end + 1;
  }
}

FileText::~FileText() {
  if (mapping_ != nullptr) ::munmap(mapping_, mapped_bytes_);
}

}  // namespace internal

void RefuseOutputOverInput(const fs::path& output, const std::vector<fs::path>& inputs,
                           std::string_view option) {
  if (output.empty() || output == "-") return;
  struct stat out {};
  if (::stat(output.c_str(), &out) != 0) return;  // a new file cannot be an input
  for (const fs::path& input : inputs) {
    if (input.empty()) continue;
    struct stat in {};
    if (::stat(input.c_str(), &in) != 0) continue;
    if (in.st_dev == out.st_dev && in.st_ino == out.st_ino) {
      throw std::invalid_argument(std::string(option) + " " + output.string() + ": is the input " +
                                  input.string() +
                                  " (the same file); choose another output path");
    }
  }
}

fs::path PartialOutputPath(const fs::path& path) {
  const fs::path extension = path.extension();
  fs::path partial = path;
  if (extension.empty()) {
    partial += ".partial";
  } else {
    partial.replace_extension(".partial" + extension.string());
  }
  return partial;
}

int RemoveStaleTemporaries(const fs::path& path) {
  const std::string name = path.filename().string();
  if (name.empty()) return 0;
  const fs::path directory = path.has_parent_path() ? path.parent_path() : fs::path(".");
  const std::string prefix = "." + name + ".tmp.";
  DIR* listing = ::opendir(directory.c_str());
  if (listing == nullptr) return 0;
  std::vector<std::string> stale;
  while (const dirent* entry = ::readdir(listing)) {
    const std::string entry_name = entry->d_name;
    const long pid = TemporaryPid(entry_name, prefix);
    if (pid > 0 && !ProcessRuns(pid)) stale.push_back(entry_name);
  }
  ::closedir(listing);
  int removed = 0;
  for (const std::string& entry : stale) {
    if (::unlink((directory / entry).c_str()) == 0) ++removed;
  }
  return removed;
}

// ---------------------------------------------------------------------------------------------
// ReportDirectory

namespace {

std::set<std::string> ReadMarker(const fs::path& marker) {
  std::set<std::string> names;
  std::istringstream lines(ReadFileBounded(marker));
  std::string line;
  std::getline(lines, line);  // "sindy report: KIND"
  while (std::getline(lines, line)) {
    if (!line.empty() && line.find('/') == std::string::npos && line != "." && line != "..") {
      names.insert(line);
    }
  }
  return names;
}

std::string MarkerText(const std::string& kind, const std::set<std::string>& names) {
  std::string text = "sindy report: " + kind + "\n";
  for (const std::string& name : names) text += name + "\n";
  return text;
}

}  // namespace

namespace {

// "out/" names the directory "out".
fs::path ReportPath(const fs::path& dir) {
  const fs::path path = dir.filename().empty() ? dir.parent_path() : dir;
  if (path.empty()) throw std::invalid_argument("--report: empty directory name");
  return path;
}

}  // namespace

namespace {

constexpr const char* kStagingPrefix = ".sindy-report-tmp.";

// Whether `dir` holds nothing but staging directories of ours (of this or an earlier run).
bool OnlyStaging(const fs::path& dir) {
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    if (entry.path().filename().string().rfind(kStagingPrefix, 0) != 0) return false;
  }
  return true;
}

// Removes the staging directories in `parent` named `prefix`PID.N whose PID no longer runs.
void RemoveStaleStaging(const fs::path& parent, const std::string& prefix) {
  std::error_code error;
  if (DIR* listing = ::opendir(parent.c_str())) {
    std::vector<std::string> stale;
    while (const dirent* entry = ::readdir(listing)) {
      const long pid = TemporaryPid(entry->d_name, prefix);
      if (pid > 0 && !ProcessRuns(pid)) stale.push_back(entry->d_name);
    }
    ::closedir(listing);
    for (const std::string& name : stale) fs::remove_all(parent / name, error);
  }
}

}  // namespace

void ReportDirectory::Check(const fs::path& requested) {
  const fs::path dir = ReportPath(requested);
  std::error_code error;
  const fs::file_status status = fs::status(dir, error);
  if (!fs::exists(status)) return;
  if (!fs::is_directory(status)) {
    throw std::invalid_argument("--report " + dir.string() +
                                ": exists and is not a directory; the report needs a directory");
  }
  const fs::file_status marker = fs::symlink_status(dir / kMarker, error);
  if (fs::exists(marker)) {
    if (!fs::is_regular_file(marker)) {
      throw std::invalid_argument("--report " + dir.string() + ": its " + kMarker +
                                  " is not a regular file; refusing to trust it");
    }
    return;
  }
  bool only_ours = false;
  try {
    only_ours = OnlyStaging(dir);
  } catch (const fs::filesystem_error& e) {
    throw std::invalid_argument("--report " + dir.string() + ": cannot list the directory: " +
                                e.code().message());
  }
  if (!only_ours) {
    throw std::invalid_argument(
        "--report " + dir.string() + ": the directory holds files that are not a sindy report (no " +
        kMarker +
        " marker); the tool never deletes or replaces files it did not write: give a new or "
        "empty directory");
  }
}

ReportDirectory::ReportDirectory(fs::path dir, std::string kind) : kind_(std::move(kind)) {
  Check(dir);
  dir_ = ReportPath(dir);
  std::error_code error;
  if (fs::exists(fs::symlink_status(dir_ / kMarker, error))) previous_ = ReadMarker(dir_ / kMarker);
  // The staging directory is on the report's own file system, so that every move in is a
  // rename: inside DIR when it exists (DIR may be a mount point), else beside it.
  const bool exists = fs::is_directory(dir_, error);
  const fs::path parent =
      exists ? dir_ : (dir_.has_parent_path() ? dir_.parent_path() : fs::path("."));
  // (Appended: GCC 12 reports a false -Wrestrict overlap for "." + std::string&&.)
  std::string prefix = kStagingPrefix;
  if (!exists) {
    prefix.append(dir_.filename().string());
    prefix.push_back('.');
    fs::create_directories(parent, error);
  }
  RemoveStaleStaging(parent, prefix);  // of earlier runs that were killed
  std::random_device device;
  for (int attempt = 0; attempt < 100 && staging_.empty(); ++attempt) {
    std::ostringstream name;
    name << prefix << ::getpid() << '.' << (device() & 0xffffffu);
    const fs::path candidate = parent / name.str();
    if (fs::create_directory(candidate, error)) staging_ = candidate;
    if (error) {
      throw std::runtime_error("--report " + dir_.string() + ": cannot write the report (making " +
                               candidate.string() + "): " + error.message());
    }
  }
  if (staging_.empty()) throw std::runtime_error(dir_.string() + ": no free temporary name");
}

ReportDirectory::~ReportDirectory() {
  if (!staging_.empty() && !keep_staging_) {
    std::error_code ignored;
    fs::remove_all(staging_, ignored);  // only files this object made
  }
}

void ReportDirectory::Write(const std::string& name, std::string_view contents) {
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == ".." ||
      name == kMarker) {
    throw std::invalid_argument("ReportDirectory::Write: '" + name + "' is not a report file name");
  }
  WriteFileAtomically(staging_ / name, contents);
}

std::vector<std::string> ReportDirectory::Commit() {
  if (committed_) throw std::logic_error("ReportDirectory::Commit: called twice");
  std::vector<std::string> names;
  for (const fs::directory_entry& entry : fs::directory_iterator(staging_)) {
    const std::string name = entry.path().filename().string();
    // Hidden files are temporaries of a plot or a write that did not finish.
    if (entry.is_regular_file() && !name.empty() && name[0] != '.') names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  const std::set<std::string> now(names.begin(), names.end());
  // On any failure from here on the staging directory is kept, and the message says where: the
  // report is never half lost.
  const auto kept = [this](const std::string& what) {
    keep_staging_ = true;
    return "--report " + dir_.string() + ": " + what + "; the new report is kept in " +
           staging_.string();
  };
  std::error_code error;
  if (!fs::exists(fs::symlink_status(dir_, error))) {
    // A new directory: the whole report appears at once.
    WriteFileAtomically(staging_ / kMarker, MarkerText(kind_, now));
    for (const fs::directory_entry& entry : fs::directory_iterator(staging_)) {
      const std::string name = entry.path().filename().string();
      if (name != kMarker && now.count(name) == 0) fs::remove_all(entry.path(), error);
    }
    fs::rename(staging_, dir_, error);
    if (error) throw std::runtime_error(kept("cannot move the report in (" + error.message() + ")"));
    staging_.clear();
    committed_ = true;
    return names;
  }
  // The directory again, as it is now (minutes may have passed since the constructor).
  try {
    Check(dir_);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(kept(e.what()));
  }
  std::set<std::string> listed;
  if (fs::exists(fs::symlink_status(dir_ / kMarker, error))) listed = ReadMarker(dir_ / kMarker);
  // A name of the new report that exists there but is not ours (the user saved a file of that
  // name meanwhile), or any name that is not a regular file, is never replaced.
  for (const std::string& name : names) {
    const fs::file_status target = fs::symlink_status(dir_ / name, error);
    if (!fs::exists(target)) continue;
    if (listed.count(name) == 0 || !fs::is_regular_file(target)) {
      throw std::invalid_argument(kept((dir_ / name).string() +
                                       " exists and is not a file of an earlier report of ours"));
    }
  }
  // List every name first (an interruption leaves all of ours listed), then move.
  std::set<std::string> all = listed;
  all.insert(now.begin(), now.end());
  WriteFileAtomically(dir_ / kMarker, MarkerText(kind_, all));
  for (const std::string& name : names) {
    fs::rename(staging_ / name, dir_ / name, error);
    if (error) throw std::runtime_error(kept("cannot move " + name + " in (" + error.message() + ")"));
  }
  for (const std::string& name : listed) {
    if (now.count(name) == 0) {
      const fs::path old = dir_ / name;
      if (fs::is_regular_file(fs::symlink_status(old, error))) fs::remove(old, error);
    }
  }
  WriteFileAtomically(dir_ / kMarker, MarkerText(kind_, now));
  fs::remove_all(staging_, error);
  staging_.clear();
  committed_ = true;
  return names;
}

namespace {
// `text` in single quotes for a POSIX shell (a ' inside becomes '\'').
std::string GnuplotShellQuote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}
}  // namespace

bool RunGnuplot(const std::filesystem::path& dir, const std::string& script,
                const std::string& png) {
  namespace fs = std::filesystem;
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) return false;
  std::ifstream in(dir / script);
  std::stringstream text;
  text << in.rdbuf();
  std::string body = text.str();
  const std::string line = "set output '" + png + "'";
  const std::size_t at = body.find(line);
  if (!in || at == std::string::npos) return false;
  const std::string staged_png = "." + png + ".tmp";
  const std::string staged_script = "." + script + ".tmp";
  body.replace(at, line.size(), "set output '" + staged_png + "'");
  {
    std::ofstream out(dir / staged_script);
    out << body;
    if (!out) return false;
  }
  const std::string command =
      "cd " + GnuplotShellQuote(dir.string()) + " && gnuplot " + GnuplotShellQuote(staged_script) +
      " >/dev/null 2>&1";
  std::error_code error;
  const bool ok = std::system(command.c_str()) == 0 && fs::exists(dir / staged_png, error);
  std::error_code ignored;
  fs::remove(dir / staged_script, ignored);
  if (ok) fs::rename(dir / staged_png, dir / png, error);
  if (!ok || error) {
    fs::remove(dir / staged_png, ignored);
    return false;
  }
  return true;
}

}  // namespace sysid
