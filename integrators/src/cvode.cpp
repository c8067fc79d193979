#include "integrators/cvode.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdlib>
#include <exception>
#include <iomanip>
#include <memory>
#include <vector>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "simulation_inputs.hpp"
#include "sundials_callbacks.hpp"

namespace integrators {
namespace {

using internal::CallbackData;

constexpr const char* kWhere = "CvodeIntegrator::Integrate";
static_assert(CV_WARNING == internal::kSundialsWarning);

// CVODE's name for a return flag, e.g. "CV_TOO_MUCH_WORK".
std::string FlagName(int flag) {
  return internal::ReturnFlagName(CVodeGetReturnFlagName, flag, "CV_UNKNOWN");
}

void CheckSetup(int flag, const char* call) {
  if (flag < 0) internal::CheckSetupFlag(flag, call, kWhere, FlagName(flag));
}

// ---- RAII owners of the CVODE-only SUNDIALS handles (context and vector: sundials_callbacks) ---

struct MatrixDeleter {
  void operator()(std::remove_pointer_t<SUNMatrix>* matrix) const { SUNMatDestroy(matrix); }
};
struct LinearSolverDeleter {
  void operator()(std::remove_pointer_t<SUNLinearSolver>* solver) const { SUNLinSolFree(solver); }
};
struct CvodeMemoryDeleter {
  void operator()(void* memory) const { CVodeFree(&memory); }
};

// ∂f/∂x for CVODE's dense linear solver, written in place into the column-major SUNMatrix.
// Same return convention as RhsCallback.
int JacobianCallback(sunrealtype t, N_Vector y, N_Vector /*fy*/, SUNMatrix jacobian,
                     void* user_data, N_Vector /*tmp1*/, N_Vector /*tmp2*/,
                     N_Vector /*tmp3*/) noexcept {
  auto& data = *static_cast<CallbackData*>(user_data);
  const Eigen::Map<const Eigen::VectorXd> x(NV_DATA_S(y), data.state_dim);
  Eigen::Map<Eigen::MatrixXd> dfdx(SM_DATA_D(jacobian), data.state_dim, data.state_dim);
  try {
    internal::UpdateControl(data, t);
    data.system->Jacobian(t, x, data.u, dfdx);
  } catch (...) {
    data.exception = std::current_exception();
    return -1;
  }
  return dfdx.allFinite() ? 0 : internal::NonFinite(data, t);
}

// One CVODE solver with its vector, matrix and linear solver, created once per Integrate() call.
// Members are destroyed in reverse order: the CVODE memory first, the context last.
class CvodeSession {
 public:
  CvodeSession(const CvodeOptions& options, bool use_jacobian, CallbackData& data, double t0,
               const Eigen::VectorXd& x0) {
    const auto n = static_cast<sunindextype>(x0.size());
    context_ = internal::MakeContext();
    if (!context_) CheckSetup(CV_MEM_FAIL, "SUNContext_Create");
    SUNContext context = context_.get();
    y_ = internal::MakeVector(x0, context);
    if (!y_) CheckSetup(CV_MEM_FAIL, "N_VNew_Serial");

    const int method = options.method == CvodeOptions::Method::kBdf ? CV_BDF : CV_ADAMS;
    memory_.reset(CVodeCreate(method, context));
    if (!memory_) CheckSetup(CV_MEM_FAIL, "CVodeCreate");
    void* memory = memory_.get();
    CheckSetup(CVodeSetErrHandlerFn(memory, internal::ErrorHandler, &data),
               "CVodeSetErrHandlerFn");
    CheckSetup(CVodeInit(memory, internal::RhsCallback, t0, y()), "CVodeInit");
    CheckSetup(CVodeSetUserData(memory, &data), "CVodeSetUserData");
    CheckSetup(CVodeSStolerances(memory, options.relative_tolerance, options.absolute_tolerance),
               "CVodeSStolerances");
    CheckSetup(CVodeSetMaxNumSteps(memory, options.max_steps_per_interval), "CVodeSetMaxNumSteps");
    if (options.max_step_size > 0.0) {
      CheckSetup(CVodeSetMaxStep(memory, options.max_step_size), "CVodeSetMaxStep");
    }

    // Newton iterations (both methods) solve with a dense LU of I − γ ∂f/∂x.
    matrix_.reset(SUNDenseMatrix(n, n, context));
    if (!matrix_) CheckSetup(CV_MEM_FAIL, "SUNDenseMatrix");
    linear_solver_.reset(SUNLinSol_Dense(y(), matrix_.get(), context));
    if (!linear_solver_) CheckSetup(CV_MEM_FAIL, "SUNLinSol_Dense");
    CheckSetup(CVodeSetLinearSolver(memory, linear_solver_.get(), matrix_.get()),
               "CVodeSetLinearSolver");
    if (use_jacobian) CheckSetup(CVodeSetJacFn(memory, JacobianCallback), "CVodeSetJacFn");
  }

  void* memory() const { return memory_.get(); }
  N_Vector y() const { return y_.get(); }
  // Internal steps since the last (re-)initialisation.
  long steps() const {
    long steps = 0;
    CVodeGetNumSteps(memory(), &steps);
    return steps;
  }
  // The first step of the run since the last (re-)initialisation, to start the next run with
  // (CVodeSetInitStep) instead of paying for CVODE's initial-step estimate (a few f evaluations
  // and norms) at every control change. 0, "estimate afresh", when the run had an error-test
  // failure: the reused step may have been too bold for the new control.
  sunrealtype ReusableInitialStep() const {
    long error_test_failures = 0;
    CVodeGetNumErrTestFails(memory(), &error_test_failures);
    sunrealtype initial_step = 0.0;
    if (error_test_failures == 0) CVodeGetActualInitStep(memory(), &initial_step);
    return initial_step;
  }

 private:
  internal::ContextOwner context_;
  internal::VectorOwner y_;
  std::unique_ptr<std::remove_pointer_t<SUNMatrix>, MatrixDeleter> matrix_;
  std::unique_ptr<std::remove_pointer_t<SUNLinearSolver>, LinearSolverDeleter> linear_solver_;
  std::unique_ptr<void, CvodeMemoryDeleter> memory_;
};

}  // namespace

void CvodeOptions::Validate() const {
  if (method != Method::kBdf && method != Method::kAdams) {
    internal::ThrowBadOption("CvodeOptions::method", static_cast<int>(method),
                             "must be Method::kBdf or Method::kAdams");
  }
  internal::ValidateStepControl("CvodeOptions", relative_tolerance, absolute_tolerance,
                                max_steps_per_interval, max_step_size, min_step_relative);
}

CvodeIntegrator::CvodeIntegrator(const CvodeOptions& options) : options_(options) {
  options_.Validate();
}

SimulationResult CvodeIntegrator::Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                                            const Eigen::VectorXd& times,
                                            const Eigen::MatrixXd& controls) const {
  internal::CheckSimulationInputs(kWhere, system, x0, times, controls);
  const Eigen::Index num_times = times.size();
  const int n = system.state_dim();

  SimulationResult result = internal::StartResult(ToString(options_.method), times, x0);
  if (num_times == 1) return result;

  CallbackData data;
  internal::InitCallbackData(data, system, times, controls, options_.control_hold);
  // A system with switching functions: CVODE integrates it in its current modes and locates the
  // events with its root finding (integrators/switching.hpp).
  internal::RunModes run_modes(data, system, times[0], x0);
  SwitchingModes* const modes = run_modes.get();
  const bool use_jacobian = options_.use_jacobian && system.has_jacobian();
  CvodeSession session(options_, use_jacobian, data, times[0], x0);
  std::vector<int> roots_found;
  std::vector<int> directions;  // the solver takes a mutable array: a copy, reused
  const auto set_directions = [&] {
    directions = modes->directions();
    CheckSetup(CVodeSetRootDirection(session.memory(), directions.data()),
               "CVodeSetRootDirection");
  };
  if (modes) {
    CheckSetup(CVodeRootInit(session.memory(), modes->num_event_functions(), internal::RootCallback),
               "CVodeRootInit");
    roots_found.assign(static_cast<std::size_t>(modes->num_event_functions()), 0);
    set_directions();
  }
  double min_step = 0.0;
  if (options_.min_step_relative > 0.0 && num_times > 1) {
    min_step = options_.min_step_relative * internal::ShortestInterval(times);
    CheckSetup(CVodeSetMinStep(session.memory(), min_step), "CVodeSetMinStep");
  }
  const Eigen::Map<const Eigen::VectorXd> y(NV_DATA_S(session.y()), n);
  long steps_before_reinit = 0;  // CVodeReInit resets CVODE's step counter

  // Ends the simulation with a failure at time t_failed, keeping the samples 0..reached-1.
  const auto fail = [&](SimulationStatus status, double t_failed, Eigen::Index reached,
                        const std::string& message) {
    result.status = status;
    result.message = message;
    result.time_reached = t_failed;
    result.times.conservativeResize(reached);
    result.states.conservativeResize(reached, n);
    result.rhs_evaluations = data.rhs_evaluations;
    result.steps = steps_before_reinit + session.steps();
    return result;
  };

  Eigen::Index k = 0;  // the solver stands at times[k] with the state of row k
  while (k + 1 < num_times) {
    // Intervals k .. end-1 hold the same control row: one run, stopped exactly at times[end].
    // A continuous control (linear hold) makes one run of the whole grid.
    const Eigen::Index end = internal::RunEnd(controls, data.linear, k, num_times);
    if (k > 0) {
      // The control jumps at times[k]: restart the multistep history from the state there, so no
      // step or interpolant mixes the two controls.
      steps_before_reinit += session.steps();
      const sunrealtype initial_step = session.ReusableInitialStep();
      internal::CopyControlRow(controls, k, data.u);
      if (modes) {
        run_modes.AtControlChange(data, times[k], session.y());
        set_directions();
      }
      CheckSetup(CVodeReInit(session.memory(), times[k], session.y()), "CVodeReInit");
      CheckSetup(CVodeSetInitStep(session.memory(), initial_step), "CVodeSetInitStep");
    }
    CheckSetup(CVodeSetStopTime(session.memory(), times[end]), "CVodeSetStopTime");

    // Inside the run CVODE steps freely and interpolates its own solution at each sample time.
    for (Eigen::Index i = k + 1; i <= end; ++i) {
      sunrealtype t_returned = times[i - 1];
      data.non_finite_evaluations = 0;
      int flag = CVode(session.memory(), times[i], session.y(), &t_returned, CV_NORMAL);
      if (data.exception) std::rethrow_exception(data.exception);
      // Events: change the modes at the located time and restart there, until times[i].
      long events = 0;
      while (flag == CV_ROOT_RETURN) {
        if (++events > SwitchingModes::kMaxEventsPerInterval) {
          return fail(SimulationStatus::kSolverFailure, t_returned, i,
                      internal::TooManyEventsMessage("CV_TOO_MANY_EVENTS", times[i - 1], times[i],
                                                     *modes));
        }
        CheckSetup(CVodeGetRootInfo(session.memory(), roots_found.data()), "CVodeGetRootInfo");
        if (internal::HandleEvent(data, t_returned, times[i], session.y(), roots_found.data())) {
          flag = CV_SUCCESS;
          break;
        }
        steps_before_reinit += session.steps();
        CheckSetup(CVodeReInit(session.memory(), t_returned, session.y()), "CVodeReInit");
        set_directions();
        CheckSetup(CVodeSetStopTime(session.memory(), times[end]), "CVodeSetStopTime");
        flag = CVode(session.memory(), times[i], session.y(), &t_returned, CV_NORMAL);
        if (data.exception) std::rethrow_exception(data.exception);
      }
      if (flag < 0) {
        // Non-finite evaluations in the failed interval are what drove CVODE to give up, whichever
        // flag it ends with (repeated failures, convergence failures, or too much work).
        const bool not_finite = data.non_finite_evaluations > 0;
        std::ostringstream message;
        message << FlagName(flag) << ": "
                << (data.solver_message.empty() ? "CVODE failed" : data.solver_message);
        if (not_finite) {
          message << std::setprecision(10) << " [non-finite: the right-hand side or its Jacobian "
                  << "returned NaN or Inf " << data.non_finite_evaluations
                  << " times in this interval, the last at t = " << data.non_finite_time << "]";
        } else if (min_step > 0.0 && (flag == CV_ERR_FAILURE || flag == CV_CONV_FAILURE)) {
          sunrealtype last_step = 0.0;
          CVodeGetCurrentStep(session.memory(), &last_step);
          if (std::abs(last_step) <= 1.0001 * min_step) {
            message << std::setprecision(6) << " [the step size fell to its lower bound "
                    << min_step << " s (CvodeOptions::min_step_relative): a finite-time "
                    << "singularity, or a discontinuity the solver cannot step across]";
          }
        }
        return fail(not_finite ? SimulationStatus::kNonFinite : SimulationStatus::kSolverFailure,
                    t_returned, i, message.str());
      }
      if (!y.allFinite()) {
        std::ostringstream message;
        message << kWhere << ": the state is not finite at t = " << times[i];
        return fail(SimulationStatus::kNonFinite, times[i - 1], i, message.str());
      }
      result.states.row(i) = y.transpose();
    }
    k = end;
  }
  result.time_reached = times[num_times - 1];
  result.rhs_evaluations = data.rhs_evaluations;
  result.steps = steps_before_reinit + session.steps();
  return result;
}

const char* ToString(CvodeOptions::Method method) {
  return method == CvodeOptions::Method::kBdf ? "bdf" : "adams";
}

CvodeOptions::Method ParseCvodeMethod(std::string_view text) {
  if (text == "bdf") return CvodeOptions::Method::kBdf;
  if (text == "adams") return CvodeOptions::Method::kAdams;
  throw std::invalid_argument("'" + std::string(text) + "': expected bdf or adams");
}

}  // namespace integrators
