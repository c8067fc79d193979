#include "sundials_callbacks.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "simulation_inputs.hpp"

namespace integrators::internal {

ContextOwner MakeContext() {
  SUNContext context = nullptr;
  if (SUNContext_Create(nullptr, &context) != 0) return ContextOwner();
  return ContextOwner(context);
}

VectorOwner MakeVector(const Eigen::VectorXd& x, SUNContext context) {
  const auto n = static_cast<sunindextype>(x.size());
  VectorOwner vector(N_VNew_Serial(n, context));
  if (vector) Eigen::Map<Eigen::VectorXd>(NV_DATA_S(vector.get()), n) = x;
  return vector;
}

void InitCallbackData(CallbackData& data, const OdeSystem& system, const Eigen::VectorXd& times,
                      const Eigen::MatrixXd& controls, ControlHold hold) {
  data.system = &system;
  data.state_dim = system.state_dim();
  data.u.resize(system.control_dim());
  CopyControlRow(controls, 0, data.u);
  data.linear = hold == ControlHold::kLinear && system.control_dim() > 0;
  data.times = &times;
  data.controls = &controls;
}

int NonFinite(CallbackData& data, sunrealtype t) {
  data.non_finite_time = t;
  return ++data.non_finite_evaluations < kMaxNonFiniteRetries ? 1 : -1;
}

void UpdateControl(CallbackData& data, sunrealtype t) {
  if (data.linear) {
    InterpolateControl(ControlHold::kLinear, *data.times, *data.controls, t, data.cursor, data.u);
  }
}

RunModes::RunModes(CallbackData& data, const OdeSystem& system, double t0,
                   const Eigen::VectorXd& x0) {
  if (system.switch_dim() == 0) return;
  modes_.emplace(system);
  UpdateControl(data, t0);
  modes_->Reset(t0, x0, data.u);
  modal_.emplace(system, *modes_);
  data.system = &*modal_;
  data.modes = &*modes_;
}

void RunModes::AtControlChange(CallbackData& data, double t, N_Vector y) {
  if (!modes_) return;
  Eigen::Map<Eigen::VectorXd> state(NV_DATA_S(y), data.state_dim);
  modes_->Update(t, state, data.u);
  modes_->ProjectOntoSurfaces(t, state, data.u);
}

std::string TooManyEventsMessage(const char* flag, double t0, double t1,
                                 const SwitchingModes& modes) {
  std::ostringstream message;
  message << std::setprecision(10) << flag << ": more than "
          << SwitchingModes::kMaxEventsPerInterval << " switching events between t = " << t0
          << " and t = " << t1 << " (the model chatters across a switching surface; last: "
          << modes.last_event() << ")";
  return message.str();
}

bool HandleEvent(CallbackData& data, double t_root, double t_sample, N_Vector y,
                 const int* fired) {
  Eigen::Map<Eigen::VectorXd> state(NV_DATA_S(y), data.state_dim);
  UpdateControl(data, t_root);
  data.modes->OnEvent(t_root, state, data.u, fired);
  data.modes->ProjectOntoSurfaces(t_root, state, data.u);
  const double gap = t_sample - t_root;
  return gap <= 8.0 * std::numeric_limits<double>::epsilon() *
                    std::max({std::abs(t_sample), std::abs(t_root), 1.0});
}

int RootCallback(sunrealtype t, N_Vector y, sunrealtype* gout, void* user_data) noexcept {
  auto& data = *static_cast<CallbackData*>(user_data);
  const Eigen::Map<const Eigen::VectorXd> x(NV_DATA_S(y), data.state_dim);
  try {
    UpdateControl(data, t);
    data.modes->EventFunctions(t, x, data.u, gout);
  } catch (...) {
    data.exception = std::current_exception();
    return -1;
  }
  return 0;
}

int RhsCallback(sunrealtype t, N_Vector y, N_Vector ydot, void* user_data) noexcept {
  auto& data = *static_cast<CallbackData*>(user_data);
  ++data.rhs_evaluations;
  const Eigen::Map<const Eigen::VectorXd> x(NV_DATA_S(y), data.state_dim);
  Eigen::Map<Eigen::VectorXd> dxdt(NV_DATA_S(ydot), data.state_dim);
  if (x.allFinite()) {
    try {
      UpdateControl(data, t);
      data.system->Rhs(t, x, data.u, dxdt);
    } catch (...) {
      data.exception = std::current_exception();
      return -1;
    }
    if (dxdt.allFinite()) return 0;
  }
  return NonFinite(data, t);
}

void ErrorHandler(int error_code, const char* /*module*/, const char* /*function*/, char* message,
                  void* user_data) noexcept {
  if (error_code == kSundialsWarning) return;
  auto& data = *static_cast<CallbackData*>(user_data);
  try {
    data.solver_message = message != nullptr ? message : "";
  } catch (...) {  // out of memory while copying a message: keep the previous one
  }
}

std::string ReturnFlagName(char* (*name_of)(long int), int flag, const char* unknown) {
  char* name = name_of(flag);
  std::string text = name != nullptr ? name : unknown;
  std::free(name);
  return text;
}

void CheckSetupFlag(int flag, const char* call, const char* where, const std::string& flag_name) {
  if (flag >= 0) return;
  std::ostringstream message;
  message << where << ": " << call << " failed with " << flag_name;
  throw std::runtime_error(message.str());
}

}  // namespace integrators::internal
