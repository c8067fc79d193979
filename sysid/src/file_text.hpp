#pragma once
// The bytes of an input file without copying them (internal to sysid's .cpp files).

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

#include "sysid/files.hpp"

namespace sysid::internal {

/// A whole input file within `limits`, with the same checks and messages as ReadFileBounded.
/// A regular file is mapped read-only (mmap with MAP_POPULATE: the page cache's pages are mapped
/// in one call, with no zero-filled buffer and no copy into fresh memory, whose every first touch
/// traps on a virtual machine). A pipe, a device or an empty file is read by ReadFileBounded. The view is valid while
/// the object lives. Another process truncating the file while it is mapped would fault the
/// reader (SIGBUS), as for any memory-mapped reader; files are read once, right after mapping.
class FileText {
 public:
  FileText(const std::filesystem::path& path, const InputLimits& limits);
  ~FileText();
  FileText(const FileText&) = delete;
  FileText& operator=(const FileText&) = delete;
  std::string_view view() const { return view_; }

 private:
  void* mapping_ = nullptr;
  std::size_t mapped_bytes_ = 0;
  std::string copy_;  // the text when it was read, not mapped
  std::string_view view_;
};

}  // namespace sysid::internal
