#include "integrators/arkode.hpp"

#include <arkode/arkode_erkstep.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <cmath>
#include <cstdlib>
#include <vector>
#include <exception>
#include <iomanip>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include "erk_run.hpp"
#include "integrators/switching.hpp"
#include "simulation_inputs.hpp"
#include "sundials_callbacks.hpp"

namespace integrators {
namespace {

using internal::CallbackData;

constexpr const char* kWhere = "ErkIntegrator::Integrate";
static_assert(ARK_WARNING == internal::kSundialsWarning);

// After a non-finite evaluation the step is retried from the last accepted state with this
// fraction of the step that failed (CVODE's own factor for a recoverable failure).
constexpr double kNonFiniteStepCut = 0.25;

// ARKODE's name for a return flag, e.g. "ARK_TOO_MUCH_WORK".
std::string FlagName(int flag) {
  return internal::ReturnFlagName(ERKStepGetReturnFlagName, flag, "ARK_UNKNOWN");
}

void CheckSetup(int flag, const char* call) {
  if (flag < 0) internal::CheckSetupFlag(flag, call, kWhere, FlagName(flag));
}

struct ErkMemoryDeleter {
  void operator()(void* memory) const { ERKStepFree(&memory); }
};

// One ERKStep solver, created once per Integrate() call. Members are destroyed in reverse order:
// the ERKStep memory first, the context last.
class ErkSession {
 public:
  ErkSession(const ErkOptions& options, CallbackData& data, double t0, const Eigen::VectorXd& x0) {
    context_ = internal::MakeContext();
    if (!context_) CheckSetup(ARK_MEM_FAIL, "SUNContext_Create");
    y_ = internal::MakeVector(x0, context_.get());
    if (!y_) CheckSetup(ARK_MEM_FAIL, "N_VNew_Serial");
    memory_.reset(ERKStepCreate(internal::RhsCallback, t0, y_.get(), context_.get()));
    if (!memory_) CheckSetup(ARK_MEM_FAIL, "ERKStepCreate");
    void* memory = memory_.get();
    CheckSetup(ERKStepSetErrHandlerFn(memory, internal::ErrorHandler, &data),
               "ERKStepSetErrHandlerFn");
    CheckSetup(ERKStepSetUserData(memory, &data), "ERKStepSetUserData");
    // The Dormand–Prince 5(4) pair (why: ErkIntegrator in arkode.hpp).
    CheckSetup(ERKStepSetTableNum(memory, ARKODE_DORMAND_PRINCE_7_4_5), "ERKStepSetTableNum");
    CheckSetup(ERKStepSStolerances(memory, options.relative_tolerance, options.absolute_tolerance),
               "ERKStepSStolerances");
    CheckSetup(ERKStepSetMaxNumSteps(memory, options.max_steps_per_interval),
               "ERKStepSetMaxNumSteps");
    if (options.max_step_size > 0.0) {
      CheckSetup(ERKStepSetMaxStep(memory, options.max_step_size), "ERKStepSetMaxStep");
    }
  }

  void* memory() const { return memory_.get(); }
  // The state the last Evolve() returned: the solution at its output time; after a failure, the
  // last accepted state.
  N_Vector y() const { return y_.get(); }
  // The step the controller proposes next, not clipped to a stop time in ARK_NORMAL mode (after a
  // failure: the step that failed) [s].
  double current_step() const {
    sunrealtype step = 0.0;
    ERKStepGetCurrentStep(memory(), &step);
    return step;
  }
  // Accepted steps since the solver was created (ERKStepReset does not reset the count).
  long steps() const {
    long steps = 0;
    ERKStepGetNumSteps(memory(), &steps);
    return steps;
  }
  // The time of the last accepted step (or restart) [s].
  double accepted_time() const { return accepted_time_; }

  // Integrates to `target` (at most the stop time), the solution there in y(). The flag of
  // ERKStepEvolve: >= 0 reached, < 0 failed. After a failure ARKODE returns the time it stands
  // at: that of the last accepted step (ARK_TOO_MUCH_WORK), within the minimum step of it
  // (ARK_ERR_FAILURE), but the time of the failing stage after a right-hand-side error, which is
  // no time the solution reached; accepted_time() then stays where it was.
  int Evolve(double target, int mode) {
    sunrealtype t_returned = accepted_time_;
    const int flag = ERKStepEvolve(memory(), target, y(), &t_returned, mode);
    const bool stage_time = flag == ARK_UNREC_RHSFUNC_ERR || flag == ARK_RHSFUNC_FAIL ||
                            flag == ARK_FIRST_RHSFUNC_ERR || flag == ARK_REPTD_RHSFUNC_ERR;
    if (!stage_time) accepted_time_ = t_returned;
    return flag;
  }

  // Restarts from (t, x) with a first step `initial_step` (0: ARKODE estimates one), stopping
  // exactly at stop_time. The stages and the interpolant of the old control are discarded. x is any
  // vector expression of n values (a row of the result, y() itself); nothing allocates.
  template <typename Derived>
  void Restart(double t, const Eigen::MatrixBase<Derived>& x, double initial_step,
               double stop_time) {
    Eigen::Map<Eigen::VectorXd> y_values(NV_DATA_S(y()), x.size());
    if (x.derived().data() != y_values.data()) y_values = x;
    CheckSetup(ERKStepReset(memory(), t, y()), "ERKStepReset");
    CheckSetup(ERKStepSetInitStep(memory(), initial_step), "ERKStepSetInitStep");
    CheckSetup(ERKStepSetStopTime(memory(), stop_time), "ERKStepSetStopTime");
    accepted_time_ = t;
  }

 private:
  internal::ContextOwner context_;
  internal::VectorOwner y_;
  std::unique_ptr<void, ErkMemoryDeleter> memory_;
  double accepted_time_ = 0.0;
};

// The message of a failed step: ARKODE's flag name and text, and what we know of the cause.
std::string FailureMessage(int flag, const CallbackData& data, const ErkSession& session,
                           double min_step) {
  std::ostringstream message;
  message << FlagName(flag) << ": "
          << (data.solver_message.empty() ? "ERKStep failed" : data.solver_message);
  if (data.non_finite_evaluations > 0) {
    message << std::setprecision(10) << " [non-finite: the right-hand side returned NaN or Inf "
            << data.non_finite_evaluations << " times in this interval, the last at t = "
            << data.non_finite_time << "]";
  } else if (min_step > 0.0 && flag == ARK_ERR_FAILURE &&
             std::abs(session.current_step()) <= 1.0001 * min_step) {
    message << std::setprecision(6) << " [the step size fell to its lower bound " << min_step
            << " s (ErkOptions::min_step_relative): a finite-time singularity, or a "
            << "discontinuity the solver cannot step across]";
  }
  return message.str();
}

// After a non-finite evaluation: ERKStep gives up at once (ARK_UNREC_RHSFUNC_ERR) and reports
// neither the time of its last accepted step nor a way to retry, so the interval is repeated from
// its first sample (t_start, x_start) one step at a time (ARK_ONE_STEP returns each accepted
// (t_n, y_n)), each non-finite evaluation restarting from the last accepted state with a quarter
// of the failed step, until CallbackData's bound makes the callback fatal. Returns ARK_SUCCESS
// with the solution at `target` in y(), or the failure flag.
int CreepTo(ErkSession& session, CallbackData& data, double t_start,
            const Eigen::VectorXd& x_start, double target, double stop_time, long max_steps,
            long steps_before) {
  session.Restart(t_start, x_start, kNonFiniteStepCut * session.current_step(), stop_time);
  const Eigen::Map<const Eigen::VectorXd> y(NV_DATA_S(session.y()), x_start.size());
  Eigen::VectorXd accepted = x_start;
  while (true) {
    if (session.steps() - steps_before >= max_steps) {
      std::ostringstream message;
      message << std::setprecision(10) << "At t = " << session.accepted_time() << ", mxstep steps"
              << " taken before reaching tout (" << max_steps << " steps in this interval)";
      data.solver_message = message.str();
      return ARK_TOO_MUCH_WORK;
    }
    const double t_before = session.accepted_time();
    const int flag = session.Evolve(target, ARK_ONE_STEP);
    if (data.exception) std::rethrow_exception(data.exception);
    if (flag == ARK_ROOT_RETURN) return flag;  // an event: the caller changes the modes
    if (flag >= 0 && session.accepted_time() >= target) {
      // At the stop time (ARK_TSTOP_RETURN) or at target, y() is the solution there; past an
      // output inside the run, the dense output gives it.
      if (session.accepted_time() > target) {
        CheckSetup(ERKStepGetDky(session.memory(), target, 0, session.y()), "ERKStepGetDky");
      }
      return ARK_SUCCESS;
    }
    if (flag >= 0) {
      accepted = y;
      continue;
    }
    const bool retry = flag == ARK_UNREC_RHSFUNC_ERR && data.non_finite_evaluations > 0 &&
                       data.non_finite_evaluations < internal::kMaxNonFiniteRetries;
    if (!retry) return flag;
    session.Restart(t_before, accepted, kNonFiniteStepCut * session.current_step(), stop_time);
  }
}

// True when some output lies inside a run, between two stops (IntegrateErk's runs: identical
// held control rows; every sample is a stop under a linear hold), so that ERKStep's dense output
// is evaluated there.
bool OutputsInsideRuns(const Eigen::MatrixXd& controls, bool linear, Eigen::Index num_times) {
  if (linear) return false;
  for (Eigen::Index k = 0; k + 2 < num_times; ++k) {
    if (internal::ControlRowsEqual(controls, k, k + 1)) return true;
  }
  return false;
}

// Integrates from (t_previous, previous), sample i − 1 or an event since, to sample i of the run
// ending at `end`: inside
// the run ERKStep steps freely and returns its dense output at times[i]; at the run's end it stops
// there exactly. A non-finite evaluation repeats the interval creeping (CreepTo). Returns the flag,
// the state at times[i] in session.y() on success.
int ReachSample(ErkSession& session, CallbackData& data, const Eigen::VectorXd& times,
                Eigen::Index i, Eigen::Index end, double t_previous,
                const Eigen::VectorXd& previous, long max_steps) {
  const long steps_before = session.steps();
  data.non_finite_evaluations = 0;
  const int flag = session.Evolve(times[i], ARK_NORMAL);
  if (data.exception) std::rethrow_exception(data.exception);
  const bool retry = flag == ARK_UNREC_RHSFUNC_ERR && data.non_finite_evaluations > 0 &&
                     data.non_finite_evaluations < internal::kMaxNonFiniteRetries;
  if (!retry) return flag;
  return CreepTo(session, data, t_previous, previous, times[i], times[end], max_steps,
                 steps_before);
}

}  // namespace

void ErkOptions::Validate() const {
  internal::ValidateStepControl("ErkOptions", relative_tolerance, absolute_tolerance,
                                max_steps_per_interval, max_step_size, min_step_relative);
}

ErkIntegrator::ErkIntegrator(const ErkOptions& options) : options_(options) {
  options_.Validate();
}

SimulationResult ErkIntegrator::Integrate(const OdeSystem& system, const Eigen::VectorXd& x0,
                                          const Eigen::VectorXd& times,
                                          const Eigen::MatrixXd& controls) const {
  internal::CheckSimulationInputs(kWhere, system, x0, times, controls);
  return internal::IntegrateErk(system, x0, times, controls, options_, nullptr).result;
}

namespace internal {

ErkRun IntegrateErk(const OdeSystem& system, const Eigen::VectorXd& x0,
                    const Eigen::VectorXd& times, const Eigen::MatrixXd& controls,
                    const ErkOptions& options, const SampleMonitor* monitor) {
  const Eigen::Index num_times = times.size();
  const int n = system.state_dim();
  ErkRun run;
  SimulationResult& result = run.result;
  result = StartResult("erk", times, x0);
  if (num_times == 1) return run;

  CallbackData data;
  InitCallbackData(data, system, times, controls, options.control_hold);
  // A system with switching functions: ERKStep integrates it in its current modes and locates
  // the events with its root finding, as CVODE does (integrators/switching.hpp).
  RunModes run_modes(data, system, times[0], x0);
  SwitchingModes* const modes = run_modes.get();
  ErkSession session(options, data, times[0], x0);
  std::vector<int> roots_found;
  std::vector<int> directions;  // the solver takes a mutable array: a copy, reused
  const auto set_directions = [&] {
    directions = modes->directions();
    CheckSetup(ERKStepSetRootDirection(session.memory(), directions.data()),
               "ERKStepSetRootDirection");
  };
  if (modes) {
    CheckSetup(ERKStepRootInit(session.memory(), modes->num_event_functions(), RootCallback),
               "ERKStepRootInit");
    roots_found.assign(static_cast<std::size_t>(modes->num_event_functions()), 0);
    set_directions();
  }
  const double min_step = options.min_step_relative * ShortestInterval(times);
  if (min_step > 0.0) CheckSetup(ERKStepSetMinStep(session.memory(), min_step), "ERKStepSetMinStep");
  const Eigen::Map<const Eigen::VectorXd> y(NV_DATA_S(session.y()), n);
  Eigen::VectorXd previous = x0;  // the state at the sample before the one being computed

  // Ends the run after samples 0..reached-1: a failure at the last accepted time, or (status
  // kSuccess) the monitor's stop.
  const auto finish = [&](SimulationStatus status, Eigen::Index reached, std::string message) {
    result.status = status;
    result.message = std::move(message);
    result.time_reached = status == SimulationStatus::kSuccess ? times[reached - 1]
                                                               : session.accepted_time();
    result.times.conservativeResize(reached);
    result.states.conservativeResize(reached, n);
    result.rhs_evaluations = data.rhs_evaluations;
    result.steps = session.steps();
    return run;
  };

  if (!OutputsInsideRuns(controls, data.linear, num_times)) {
    // Every output is a stop time, where any interpolant returns the step's end: the cubic Hermite
    // one needs no f evaluation of its own (ARKODE's default degree for order 5 costs one more
    // evaluation per output).
    CheckSetup(ERKStepSetInterpolantDegree(session.memory(), 3), "ERKStepSetInterpolantDegree");
  }

  Eigen::Index k = 0;  // the solver stands at times[k] with the state of row k
  while (k + 1 < num_times) {
    // A held control: the run of identical rows ends where it jumps. An interpolated one is
    // continuous, but its slope changes at every sample: a kink in f(t) that breaks the order of a
    // step across it, unseen by the error estimate (across the kinks of a linearly interpolated
    // random input DP5 came out 300x above its tolerance). So ERK stops at every sample there.
    const Eigen::Index end = data.linear ? k + 1 : RunEnd(controls, false, k, num_times);
    if (k == 0 || data.linear) {
      // f is continuous at times[k] (or this is the start): no restart, the last stage holds.
      CheckSetup(ERKStepSetStopTime(session.memory(), times[end]), "ERKStepSetStopTime");
    } else {
      // The control jumps at times[k]: restart from the state there (still in y()) with the new
      // control, keeping the step the controller proposed.
      CopyControlRow(controls, k, data.u);
      run_modes.AtControlChange(data, times[k], session.y());
      session.Restart(times[k], y, session.current_step(), times[end]);
      if (modes) set_directions();
    }
    for (Eigen::Index i = k + 1; i <= end; ++i) {
      const long steps_before = session.steps();
      int flag = ReachSample(session, data, times, i, end, times[i - 1], previous,
                             options.max_steps_per_interval);
      // Events: change the modes at the located time and restart there, until times[i].
      long events = 0;
      while (flag == ARK_ROOT_RETURN) {
        const double t_root = session.accepted_time();
        if (++events > SwitchingModes::kMaxEventsPerInterval) {
          return finish(SimulationStatus::kSolverFailure, i,
                        TooManyEventsMessage("ARK_TOO_MANY_EVENTS", times[i - 1], times[i], *modes));
        }
        CheckSetup(ERKStepGetRootInfo(session.memory(), roots_found.data()), "ERKStepGetRootInfo");
        if (HandleEvent(data, t_root, times[i], session.y(), roots_found.data())) {
          flag = ARK_SUCCESS;
          break;
        }
        const Eigen::VectorXd at_root = y;
        session.Restart(t_root, at_root, session.current_step(), times[end]);
        set_directions();
        flag = ReachSample(session, data, times, i, end, t_root, at_root,
                           options.max_steps_per_interval);
      }
      if (flag < 0) {
        const bool not_finite = data.non_finite_evaluations > 0;
        return finish(not_finite ? SimulationStatus::kNonFinite : SimulationStatus::kSolverFailure,
                      i, FailureMessage(flag, data, session, min_step));
      }
      if (!y.allFinite()) {
        std::ostringstream message;
        message << kWhere << ": the state is not finite at t = " << times[i];
        return finish(SimulationStatus::kNonFinite, i, message.str());
      }
      result.states.row(i) = y.transpose();
      previous = y;
      if (monitor && (*monitor)(i, session.steps() - steps_before, previous)) {
        run.stopped = i + 1 < num_times;
        if (run.stopped) return finish(SimulationStatus::kSuccess, i + 1, "");
      }
    }
    k = end;
  }
  result.time_reached = times[num_times - 1];
  result.rhs_evaluations = data.rhs_evaluations;
  result.steps = session.steps();
  return run;
}

}  // namespace internal

}  // namespace integrators
