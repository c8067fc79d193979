// sindy._core.diagnose: where a model fails and which physical effect is missing:
// validation::Diagnose, the pipeline of `sindy diagnose`, and the content of its --json.

#include <cmath>
#include <cstdint>
#include <utility>
#include <stdexcept>

#include "common.hpp"
#include "sysid/csv.hpp"
#include "sysid/fit.hpp"
#include "validation/diagnose.hpp"
#include "validation/stick_slip.hpp"

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

namespace sindy_python {

namespace {

std::string Diagnose(const ModelHandle& handle, py::handle xs, py::handle ts, py::handle us,
                     int bins, int max_lag, int max_delay, std::vector<std::string> terms,
                     const std::string& criterion, const std::string& residual,
                     const std::string& hold, const std::string& derivative,
                     const std::vector<std::pair<std::string, std::string>>& roles,
                     int confirm_top, int confirm_horizon) {
  const sysid::SparseModel& model = handle.model;
  validation::DiagnoseOptions options;
  options.residuals.num_bins = bins;
  options.residuals.max_lag = max_lag;
  options.effects.max_delay = max_delay;
  options.effects.user_terms = terms;
  for (const auto& [name, role] : roles) {
    try {
      options.effects.roles.emplace_back(name, validation::ParseVariableRole(role));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("roles['" + name + "']: " + e.what());
    }
  }
  options.confirm_top = confirm_top;
  options.confirm_horizon = confirm_horizon;
  try {
    options.effects.criterion = validation::ParseInformationCriterion(criterion);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("criterion ") + e.what());
  }
  try {
    options.residual = validation::ParseResidualKind(residual);
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("residual '" + residual +
                                "': expected auto, derivative or one-step");
  }
  options.prediction.control_hold = ParseHold(hold, "hold");
  options.derivative = sysid::ParseDerivativeSpec(derivative);
  options.Validate();
  const sysid::Trajectory data = ModelTrajectory(model, xs, ts, us, "x");
  py::gil_scoped_release release;
  // The diagnosis of `sindy diagnose` (validation::Diagnose), with the keys of its --json.
  const validation::Diagnosis d = validation::Diagnose(model, data, options);
  return validation::DiagnosisJson(d);
}

}  // namespace

void BindDiagnose(py::module_& m) {
  m.def("diagnose", &Diagnose, py::arg("model"), py::arg("x"), py::arg("t"), py::arg("u"),
        py::arg("bins"), py::arg("max_lag"), py::arg("max_delay"), py::arg("terms"),
        py::arg("criterion"), py::arg("residual"), py::arg("hold"), py::arg("derivative"),
        py::arg("roles"), py::arg("confirm_top"), py::arg("confirm_horizon"));
  m.def(
      "stick_slip_data",
      [](std::uint64_t seed, double duration) {
        validation::StickSlipOptions options;
        options.seed = seed;
        options.duration = duration;
        Eigen::MatrixXd exact;
        const sysid::Trajectory data = validation::SimulateStickSlip(options, &exact);
        const sysid::Episode& e = data.episodes.front();
        return py::make_tuple(Eigen::VectorXd(e.t), Eigen::VectorXd(e.x.col(0)),
                              Eigen::VectorXd(e.u.col(0)), exact);
      },
      py::arg("seed"), py::arg("duration"),
      "validation::SimulateStickSlip: (t, measured x, force F, exact [x, v]).");
}

}  // namespace sindy_python
