// sindy._core.Model: a sparse model dx/dt = Θ(x;u)Ξ or x[k+1] = Θ(x[k];u[k])Ξ with its equations,
// its right-hand side, its free-run simulation (adaptive ERK or CVODE, or iteration) and its model
// file.

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "common.hpp"
#include "integrators/adaptive.hpp"
#include "sysid/csv.hpp"
#include "sysid/library.hpp"

namespace sindy_python {

namespace {

// The model of given terms and coefficients (states × terms, Ξᵀ).
ModelHandle MakeModel(const std::vector<std::string>& terms, py::handle coefficients,
                      const std::vector<std::string>& state_names,
                      const std::vector<std::string>& control_names, bool discrete, double dt) {
  const long n = static_cast<long>(state_names.size());
  if (n == 0) throw std::invalid_argument("state_names: a model needs at least one state");
  Eigen::MatrixXd xi_t =
      ToMatrix(coefficients, "coefficients", OneD::kRow, static_cast<long>(terms.size()));
  if (xi_t.rows() != n) {
    throw std::invalid_argument("coefficients: has " + std::to_string(xi_t.rows()) +
                                " row(s); expected " + std::to_string(n) +
                                " (one per state, one column per term)");
  }
  if (!std::isfinite(dt) || dt < 0.0 || (discrete && dt == 0.0)) {
    throw std::invalid_argument("dt = " + sysid::FormatDouble(dt) +
                                ": the sampling interval must be finite and > 0 for a discrete "
                                "model (>= 0 for a continuous one) [s]");
  }
  for (const std::string& name : state_names) sysid::RequireValidVariableName(name, "state_names");
  for (const std::string& name : control_names) {
    sysid::RequireValidVariableName(name, "control_names");
  }
  return ModelHandle(sysid::SparseModel(
      discrete ? sysid::TimeKind::kDiscrete : sysid::TimeKind::kContinuous, dt, state_names,
      control_names, sysid::Library::FromStrings(terms), xi_t.transpose()));
}

std::vector<std::string> EquationLines(const sysid::SparseModel& model, int digits) {
  if (digits < 1 || digits > 17) {
    throw std::invalid_argument("precision " + std::to_string(digits) + ": expected 1..17 digits");
  }
  std::vector<std::string> lines;
  std::istringstream text(model.Equations(digits));
  for (std::string line; std::getline(text, line);) lines.push_back(line);
  return lines;
}

// Rows × m controls for `rows` points: None is accepted only for a model without controls.
Eigen::MatrixXd ControlsFor(const sysid::SparseModel& model, py::handle u, Eigen::Index rows,
                            const std::string& what) {
  const long m = model.control_dim();
  if (u.is_none()) {
    if (m > 0) {
      throw std::invalid_argument(what + ": required: the model has " + std::to_string(m) +
                                  " control(s), one column each");
    }
    return Eigen::MatrixXd(rows, 0);
  }
  Eigen::MatrixXd controls = ToMatrix(u, what, OneD::kColumn);
  if (m == 0 && controls.size() == 0) return Eigen::MatrixXd(rows, 0);
  if (controls.cols() != m) {
    throw std::invalid_argument(what + ": has " + std::to_string(controls.cols()) +
                                " column(s); the model has " + std::to_string(m) + " control(s)");
  }
  return controls;
}

py::array_t<double> Predict(const ModelHandle& handle, py::handle x, py::handle u) {
  const sysid::SparseModel& model = handle.model;
  const Eigen::MatrixXd states = ToMatrix(x, "x", OneD::kColumn, model.state_dim());
  const Eigen::MatrixXd controls = ControlsFor(model, u, states.rows(), "u");
  if (controls.rows() != states.rows()) {
    throw std::invalid_argument("u: has " + std::to_string(controls.rows()) + " rows, x has " +
                                std::to_string(states.rows()));
  }
  Eigen::MatrixXd out;
  {
    py::gil_scoped_release release;
    out = model.EvaluateRows(states, controls);
  }
  return ToNumpy(out);
}

// Free run: returns (times, states, status, message, time_reached, method, method_reason, steps,
// rhs_evaluations). A failure is a result here; the Python layer raises SimulationError (a
// RuntimeError) carrying the samples computed.
py::tuple Simulate(const ModelHandle& handle, py::handle x0, py::handle t, py::handle u,
                   double rtol, double atol, const std::string& method, const std::string& hold,
                   long max_steps) {
  const sysid::SparseModel& model = handle.model;
  const Eigen::VectorXd initial = ToVector(x0, "x0", model.state_dim());
  const Eigen::VectorXd times = ToVector(t, "t");
  if (times.size() < 1) throw std::invalid_argument("t: needs at least one time (that of x0)");
  for (Eigen::Index k = 1; k < times.size(); ++k) {
    if (!(times[k] > times[k - 1])) {
      throw std::invalid_argument("t: t[" + std::to_string(k) +
                                  "] = " + sysid::FormatDouble(times[k]) + " is not after t[" +
                                  std::to_string(k - 1) + "]; times must increase strictly");
    }
  }
  const bool discrete = model.time() == sysid::TimeKind::kDiscrete;
  if (discrete && times.size() > 1) {
    // The map steps dt: times at another spacing would be labels that lie.
    const double step =
        (times[times.size() - 1] - times[0]) / static_cast<double>(times.size() - 1);
    for (Eigen::Index k = 1; k < times.size(); ++k) {
      const double h = times[k] - times[k - 1];
      if (std::abs(h - model.dt()) > 1e-6 * model.dt()) {
        throw std::invalid_argument(
            "t: sampled every " + sysid::FormatDouble(step) + " s (from t[" +
            std::to_string(k - 1) + "] to t[" + std::to_string(k) + "]: " + sysid::FormatDouble(h) +
            " s), but the discrete model steps " + sysid::FormatDouble(model.dt()) + " s");
      }
    }
  }
  Eigen::MatrixXd controls = ControlsFor(model, u, times.size(), "u");
  const Eigen::Index needed = std::max<Eigen::Index>(times.size() - 1, 0);
  if (model.control_dim() > 0 && controls.rows() < needed) {
    throw std::invalid_argument("u: has " + std::to_string(controls.rows()) + " rows; " +
                                std::to_string(times.size()) + " times need at least " +
                                std::to_string(needed) + " (row k acts over [t_k, t_k+1))");
  }
  integrators::AdaptiveOptions options;
  options.relative_tolerance = rtol;
  options.absolute_tolerance = atol;
  options.max_steps_per_interval = max_steps;
  try {
    options.method = integrators::ParseAdaptiveMethod(method);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("method ") + e.what());
  }
  options.control_hold = ParseHold(hold, "hold");
  options.Validate();
  integrators::SimulationResult result;
  {
    py::gil_scoped_release release;
    result = model.Simulate(initial, times, controls, options);
  }
  return py::make_tuple(ToNumpy(result.times), ToNumpy(result.states),
                        std::string(integrators::ToString(result.status)), result.message,
                        result.time_reached, result.method, result.method_reason, result.steps,
                        result.rhs_evaluations);
}

}  // namespace


void BindModel(py::module_& m) {
  py::class_<ModelHandle>(m, "Model",
                          "A sparse model dx/dt = Theta(x;u) Xi (continuous) or x[k+1] = "
                          "Theta(x[k];u[k]) Xi (discrete); use sindy.Model, which wraps it.")
      .def(py::init(&MakeModel), py::arg("terms"), py::arg("coefficients"), py::arg("state_names"),
           py::arg("control_names"), py::arg("discrete"), py::arg("dt"))
      .def_property_readonly("terms",
                             [](const ModelHandle& h) { return h.model.library().names(); })
      .def_property_readonly(
          "coefficients",
          [](const ModelHandle& h) {
            return ToNumpy(Eigen::MatrixXd(h.model.coefficients().transpose()));
          },
          "Xi transposed: states x terms")
      .def_property_readonly("state_names",
                             [](const ModelHandle& h) { return h.model.state_names(); })
      .def_property_readonly("control_names",
                             [](const ModelHandle& h) { return h.model.control_names(); })
      .def_property_readonly(
          "discrete",
          [](const ModelHandle& h) { return h.model.time() == sysid::TimeKind::kDiscrete; })
      .def_property_readonly("dt", [](const ModelHandle& h) { return h.model.dt(); })
      .def_property_readonly("num_nonzero",
                             [](const ModelHandle& h) { return h.model.num_nonzero(); })
      .def_property_readonly("metadata_json",
                             [](const ModelHandle& h) { return h.model.metadata_json(); })
      .def(
          "equations",
          [](const ModelHandle& h, int digits) { return EquationLines(h.model, digits); },
          py::arg("precision") = 6)
      .def("predict", &Predict, py::arg("x"), py::arg("u") = py::none())
      .def(
          "jacobian",
          [](const ModelHandle& h, py::handle x, py::handle u) {
            const Eigen::VectorXd point = ToVector(x, "x", h.model.state_dim());
            Eigen::VectorXd control = Eigen::VectorXd::Zero(h.model.control_dim());
            if (h.model.control_dim() > 0) control = ToVector(u, "u", h.model.control_dim());
            Eigen::MatrixXd out(h.model.state_dim(), h.model.state_dim());
            h.model.Jacobian(point.data(), control.data(), out);
            return ToNumpy(out);
          },
          py::arg("x"), py::arg("u") = py::none())
      .def("simulate", &Simulate, py::arg("x0"), py::arg("t"), py::arg("u") = py::none(),
           py::arg("rtol") = 1e-8, py::arg("atol") = 1e-10, py::arg("method") = "auto",
           py::arg("hold") = "zoh", py::arg("max_steps") = 10000)
      .def("to_json", [](const ModelHandle& h) { return h.model.ToJson(); })
      .def(
          "save",
          [](const ModelHandle& h, const std::string& path) { h.model.Save(path); },
          py::arg("path"))
      .def_static(
          "from_json",
          [](const std::string& text, const std::string& source) {
            sysid::SparseModel model = sysid::SparseModel::FromJson(text, source);
            return ModelHandle(std::move(model));
          },
          py::arg("text"), py::arg("source") = "<string>")
      .def_static(
          "load",
          [](const std::string& path) {
            sysid::SparseModel model = sysid::SparseModel::Load(path);
            return ModelHandle(std::move(model));
          },
          py::arg("path"));
}

}  // namespace sindy_python
