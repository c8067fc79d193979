#pragma once
// MuJoCo plumbing for the envs (private): RAII owners of mjModel / mjData, the process-wide error
// and warning handlers, and guarded calls that turn a MuJoCo error into a C++ exception without
// letting the exception cross MuJoCo's C frames.

#include <mujoco/mujoco.h>

#include <csetjmp>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>

namespace envs::internal {

struct ModelDeleter {
  void operator()(mjModel* model) const { mj_deleteModel(model); }
};
struct DataDeleter {
  void operator()(mjData* data) const { mj_deleteData(data); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

/// Replaces MuJoCo's error and warning handlers (once per process). The default error handler
/// waits for Enter and calls exit(1); the default warning handler prints and appends to
/// MUJOCO_LOG.TXT in the working directory. Ours record the text per thread; an error jumps back to
/// the innermost CallMujoco on this thread (or aborts with the message when there is none, which
/// would be a bug of ours).
void InstallMujocoHandlers();

/// The per-thread jump target of the innermost CallMujoco (null outside one).
std::jmp_buf*& ErrorJumpTarget();
/// The text of the last MuJoCo error on this thread.
const char* LastErrorText();
/// The text of the last MuJoCo warning on this thread, and clears it.
std::string TakeWarningText();

/// Runs `call` (which must only call MuJoCo's C functions and own no C++ objects with
/// destructors), and throws std::runtime_error "<what>: MuJoCo error: <text>" if MuJoCo raised an
/// error inside it. The jump skips only C frames and the trivial frame of `call`.
template <typename Call>
void CallMujoco(const char* what, Call&& call) {
  std::jmp_buf target;
  std::jmp_buf* const outer = ErrorJumpTarget();
  ErrorJumpTarget() = &target;
  if (setjmp(target) != 0) {
    ErrorJumpTarget() = outer;
    throw std::runtime_error(std::string(what) + ": MuJoCo error: " + LastErrorText());
  }
  call();
  ErrorJumpTarget() = outer;
}

/// Loads an MJCF file with an error buffer. Throws std::runtime_error "<path>: MuJoCo could not
/// load the model: <MuJoCo's message>", also when the library's version differs from the headers'.
ModelPtr LoadModel(const std::filesystem::path& path);
/// mj_makeData, guarded.
DataPtr MakeData(const mjModel* model);

}  // namespace envs::internal
