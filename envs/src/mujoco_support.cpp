#include "mujoco_support.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <sstream>

namespace envs::internal {

namespace {

constexpr std::size_t kTextSize = 1024;
thread_local std::jmp_buf* t_error_target = nullptr;
thread_local char t_error_text[kTextSize] = "";
thread_local char t_warning_text[kTextSize] = "";

void CopyText(char* destination, const char* source) {
  std::strncpy(destination, source ? source : "", kTextSize - 1);
  destination[kTextSize - 1] = '\0';
}

// Called by mju_error from C code: no exception may leave it, and it must not return.
void HandleError(const char* message) {
  CopyText(t_error_text, message);
  if (t_error_target != nullptr) std::longjmp(*t_error_target, 1);
  std::fprintf(stderr, "MuJoCo error outside a guarded call (a bug in envs): %s\n", t_error_text);
  std::abort();
}

// Called by mju_warning: keep the text, print nothing, write no log file.
void HandleWarning(const char* message) { CopyText(t_warning_text, message); }

}  // namespace

void InstallMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = HandleError;
    mju_user_warning = HandleWarning;
  });
}

std::jmp_buf*& ErrorJumpTarget() { return t_error_target; }

const char* LastErrorText() { return t_error_text; }

std::string TakeWarningText() {
  std::string text = t_warning_text;
  t_warning_text[0] = '\0';
  return text;
}

ModelPtr LoadModel(const std::filesystem::path& path) {
  InstallMujocoHandlers();
  if (mj_version() != mjVERSION_HEADER) {
    std::ostringstream message;
    message << path.string() << ": MuJoCo library version " << mj_version()
            << " differs from the headers' " << mjVERSION_HEADER;
    throw std::runtime_error(message.str());
  }
  // The XML compiler reports its errors in this buffer (it catches its own failures).
  char error[1000] = "";
  mjModel* model = nullptr;
  const std::string file = path.string();
  CallMujoco("mj_loadXML", [&] { model = mj_loadXML(file.c_str(), nullptr, error, sizeof error); });
  if (model == nullptr) {
    throw std::runtime_error(file + ": MuJoCo could not load the model: " + error);
  }
  return ModelPtr(model);
}

DataPtr MakeData(const mjModel* model) {
  mjData* data = nullptr;
  CallMujoco("mj_makeData", [&] { data = mj_makeData(model); });
  return DataPtr(data);
}

}  // namespace envs::internal
