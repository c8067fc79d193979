#pragma once
// What CVODE (cvode.cpp) and ARKODE's ERKStep (arkode.cpp) share: owners of the SUNDIALS context
// and serial vector, the data their C callbacks see through the user_data pointer, the
// right-hand-side callback and the error handler. Private to the integrators library; no header
// in include/ sees SUNDIALS.

#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <Eigen/Core>
#include <exception>
#include <memory>
#include <optional>
#include <string>
#include <type_traits>

#include "integrators/ode.hpp"
#include "integrators/switching.hpp"

namespace integrators::internal {

// After this many non-finite evaluations within one output interval the callbacks stop returning
// "recoverable" and return "fatal". Each recoverable failure cuts the step by 4 (CVODE does it
// itself; the ERK integrator does it by restarting from the last accepted step), so by then the
// step has long fallen to roundoff: without the cap the solver would only creep towards the point
// where f breaks down until max_steps_per_interval runs out.
inline constexpr long kMaxNonFiniteRetries = 100;

// Both solvers report warnings with this code (CV_WARNING and ARK_WARNING are both 99; each .cpp
// checks its own with a static_assert). Warnings do not stop the solver.
inline constexpr int kSundialsWarning = 99;

struct ContextDeleter {
  void operator()(std::remove_pointer_t<SUNContext>* context) const { SUNContext_Free(&context); }
};
struct VectorDeleter {
  void operator()(std::remove_pointer_t<N_Vector>* vector) const { N_VDestroy(vector); }
};
using ContextOwner = std::unique_ptr<std::remove_pointer_t<SUNContext>, ContextDeleter>;
using VectorOwner = std::unique_ptr<std::remove_pointer_t<N_Vector>, VectorDeleter>;

/// A new SUNDIALS context, or nullptr when SUNContext_Create fails.
ContextOwner MakeContext();
/// A serial vector holding x, or nullptr when the allocation fails.
VectorOwner MakeVector(const Eigen::VectorXd& x, SUNContext context);

/// A solver's name for one of its return flags, e.g. "CV_TOO_MUCH_WORK" from
/// CVodeGetReturnFlagName or "ARK_TOO_MUCH_WORK" from ERKStepGetReturnFlagName (both return a
/// malloc'ed string, freed here); `unknown` when there is none.
std::string ReturnFlagName(char* (*name_of)(long int), int flag, const char* unknown);

/// Throws std::runtime_error "<where>: <call> failed with <flag name>" when a setup call returned
/// a negative flag. Setup only fails for lack of memory or a bug of ours (the options and sizes
/// were checked), never because of the dynamics.
void CheckSetupFlag(int flag, const char* call, const char* where, const std::string& flag_name);

/// What the C callbacks see through the solver's user_data pointer.
struct CallbackData {
  const OdeSystem* system = nullptr;
  sunindextype state_dim = 0;
  // The control held over the current interval: a contiguous copy of one row of `controls`.
  Eigen::VectorXd u;
  // With linear interpolation the control is recomputed at every evaluation from these.
  bool linear = false;
  const Eigen::VectorXd* times = nullptr;
  const Eigen::MatrixXd* controls = nullptr;
  Eigen::Index cursor = 0;
  long rhs_evaluations = 0;
  // Callbacks that saw a non-finite x, f or ∂f/∂x during the current output interval, and the time
  // of the last one [s].
  long non_finite_evaluations = 0;
  double non_finite_time = 0.0;
  // The first exception thrown by the system; rethrown once the solver has returned.
  std::exception_ptr exception;
  // The solver's explanation of its last error, from the error handler.
  std::string solver_message;
  // The modes of a system with switching functions (the solvers' root function evaluates its
  // event functions); null for a smooth system.
  SwitchingModes* modes = nullptr;
};

/// Points `data` at the system, the grid and the controls, with the control of row 0 held (or,
/// for a controlled system under ControlHold::kLinear, interpolated at every evaluation).
void InitCallbackData(CallbackData& data, const OdeSystem& system, const Eigen::VectorXd& times,
                      const Eigen::MatrixXd& controls, ControlHold hold);

/// Records a non-finite evaluation at t and returns 1 (recoverable: retry with a smaller step), or
/// -1 (fatal) once kMaxNonFiniteRetries is reached.
int NonFinite(CallbackData& data, sunrealtype t);

/// Sets data.u to the control at t when it is interpolated linearly (a held control is set by the
/// integrator at each restart instead).
void UpdateControl(CallbackData& data, sunrealtype t);

/// f(t, y) for CVODE and ERKStep (CVRhsFn and ARKRhsFn have this signature). Returns 0 on success,
/// NonFinite() when x or f is not finite, and -1 (fatal) when the system throws; the exception is
/// kept in data.exception, never allowed to unwind through the solver's C frames.
int RhsCallback(sunrealtype t, N_Vector y, N_Vector ydot, void* user_data) noexcept;

/// The event functions of data.modes (SwitchingModes::EventFunctions) for the solvers' root
/// finding (CVRootFn and ARKRootFn have this signature). Same return convention as RhsCallback.
int RootCallback(sunrealtype t, N_Vector y, sunrealtype* gout, void* user_data) noexcept;

/// The modes of one run of a system with switching functions, which both solvers integrate the
/// same way (integrators/switching.hpp): decided at the start (t0, x0, the control there), with
/// data.system pointed at the modal system (smooth between events) and data.modes at the modes.
/// For a smooth system it holds nothing and get() is null. Neither copied nor moved: data points
/// into it.
class RunModes {
 public:
  RunModes(CallbackData& data, const OdeSystem& system, double t0, const Eigen::VectorXd& x0);
  RunModes(const RunModes&) = delete;
  RunModes& operator=(const RunModes&) = delete;
  SwitchingModes* get() { return modes_ ? &*modes_ : nullptr; }
  /// At a control jump to data.u at time t: the modes are decided again for the new control
  /// (SwitchingModes::Update) and the state y, in place, is put onto its sliding surfaces.
  void AtControlChange(CallbackData& data, double t, N_Vector y);

 private:
  std::optional<SwitchingModes> modes_;
  std::optional<ModalSystem> modal_;
};

/// The message of a run stopped by more than SwitchingModes::kMaxEventsPerInterval events between
/// samples t0 and t1: "<flag>: more than 1000 switching events between t = ... (the model
/// chatters ...; last: <the last event>)".
std::string TooManyEventsMessage(const char* flag, double t0, double t1,
                                 const SwitchingModes& modes);

/// A located event at t_root on the way to the sample time t_sample: the modes of data.modes
/// change (SwitchingModes::OnEvent, `fired` the solver's root info), and the state y, in place,
/// is put onto its sliding surfaces. Returns true when the root is the sample itself (within 8
/// ulps), where the solver cannot restart to reach it.
bool HandleEvent(CallbackData& data, double t_root, double t_sample, N_Vector y, const int* fired);

/// Keeps the solver's error text in data.solver_message instead of printing it to stderr; drops
/// warnings (e.g. "t + h = t on the next step"). CVErrHandlerFn / ARKErrHandlerFn.
void ErrorHandler(int error_code, const char* module, const char* function, char* message,
                  void* user_data) noexcept;

}  // namespace integrators::internal
