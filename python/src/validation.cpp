// sindy._core.compare, score and validate: a model against measurements (validation::Compare, the
// JSON of `sindy compare --json`), the R² of a model's regression target, and the paper's
// identification protocol per env (validation::ValidateEnv, the JSON of `sindy validate --json`).

#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "common.hpp"
#include "envs/env.hpp"
#include "sysid/csv.hpp"
#include "sysid/fit.hpp"
#include "validation/accuracy.hpp"
#include "validation/compare.hpp"
#include "validation/residuals.hpp"

namespace sindy_python {

namespace {

using nlohmann::json;

// The differentiator: the one the model records, else `spec` (default fd).
sysid::DerivativeOptions DerivativeFor(const sysid::SparseModel& model, const std::string& spec) {
  if (const auto recorded = validation::RecordedDerivative(model)) return *recorded;
  return sysid::ParseDerivativeSpec(spec);
}

std::string Compare(const ModelHandle& handle, py::handle xs, py::handle ts, py::handle us,
                    std::vector<int> horizons, const std::string& hold, long skip,
                    double divergence_factor, const std::string& derivative,
                    const std::string& window_integrator, const std::string& method) {
  validation::CompareOptions options;
  options.horizons = std::move(horizons);
  for (int horizon : options.horizons) {
    if (horizon < 1) {
      throw std::invalid_argument("horizons: " + std::to_string(horizon) +
                                  " must be >= 1 (samples)");
    }
  }
  options.prediction.control_hold = ParseHold(hold, "hold");
  if (skip < 0) throw std::invalid_argument("skip " + std::to_string(skip) + ": must be >= 0");
  options.prediction.skip = skip;
  if (!(divergence_factor >= 0.0) || !std::isfinite(divergence_factor)) {
    throw std::invalid_argument("divergence_factor " + sysid::FormatDouble(divergence_factor) +
                                ": must be finite and >= 0");
  }
  options.prediction.divergence_factor = divergence_factor;
  try {
    options.prediction.window_integrator = validation::ParseWindowIntegrator(window_integrator);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("window_integrator ") + e.what());
  }
  try {
    options.prediction.free_run_method = integrators::ParseAdaptiveMethod(method);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("method ") + e.what());
  }
  options.derivative = sysid::ParseDerivativeSpec(derivative);
  options.Validate();
  const sysid::SparseModel& model = handle.model;
  const sysid::Trajectory data = ModelTrajectory(model, xs, ts, us, "x");
  for (const sysid::Episode& episode : data.episodes) {
    // Sample 0 is every prediction's initial condition and is never scored.
    if (episode.num_samples() <= std::max<long>(skip, 1)) {
      throw std::invalid_argument("x: episode " + sysid::FormatDouble(episode.id) + " has " +
                                  std::to_string(episode.num_samples()) + " samples; skip " +
                                  std::to_string(skip) + " leaves none to score");
    }
  }
  sysid::CheckSamplingMatches(model, data);
  py::gil_scoped_release release;
  return validation::ComparisonJson(validation::Compare(model, data, options));
}

// R² = 1 − Σ r² / Σ (y − ȳ)² of each state's regression target (dx/dt from the differentiator, or
// x[k+1]) over the regression rows; NaN for a constant target.
py::array_t<double> Score(const ModelHandle& handle, py::handle xs, py::handle ts, py::handle us,
                          const std::string& derivative) {
  const sysid::SparseModel& model = handle.model;
  const sysid::Trajectory data = ModelTrajectory(model, xs, ts, us, "x");
  sysid::CheckSamplingMatches(model, data);
  const sysid::DerivativeOptions method = DerivativeFor(model, derivative);
  Eigen::VectorXd r_squared(model.state_dim());
  {
    py::gil_scoped_release release;
    const validation::ModelResiduals residuals =
        validation::ComputeModelResiduals(model, data, method);
    for (Eigen::Index i = 0; i < r_squared.size(); ++i) {
      const Eigen::VectorXd y = residuals.targets.col(i);
      const double total = (y.array() - y.mean()).square().sum();
      r_squared[i] = total > 0.0 ? 1.0 - residuals.residual.col(i).squaredNorm() / total
                                 : std::numeric_limits<double>::quiet_NaN();
    }
  }
  return ToNumpy(r_squared);
}

std::string Validate(const std::string& env, std::uint64_t seed, double tolerance) {
  std::vector<std::string> ids;
  if (env == "all") {
    ids = validation::ValidatedEnvIds();
  } else {
    ids.push_back(envs::ResolveEnvId(env));
  }
  if (!(tolerance > 0.0) || !std::isfinite(tolerance)) {
    throw std::invalid_argument("tolerance " + sysid::FormatDouble(tolerance) +
                                ": expected a finite number > 0");
  }
  validation::ValidationOptions options;
  options.seed = seed;
  options.coefficient_tolerance = tolerance;
  py::gil_scoped_release release;
  std::vector<validation::EnvValidation> results;
  for (const std::string& id : ids) results.push_back(validation::ValidateEnv(id, options));
  return validation::ValidationReportJson(results, seed);
}

}  // namespace

void BindValidation(py::module_& m) {
  m.def("compare", &Compare, py::arg("model"), py::arg("x"), py::arg("t"), py::arg("u"),
        py::arg("horizons"), py::arg("hold"), py::arg("skip"), py::arg("divergence_factor"),
        py::arg("derivative"), py::arg("window_integrator"), py::arg("method") = "auto");
  m.def("score", &Score, py::arg("model"), py::arg("x"), py::arg("t"), py::arg("u"),
        py::arg("derivative"));
  m.def("validate", &Validate, py::arg("env"), py::arg("seed"), py::arg("tolerance"));
}

}  // namespace sindy_python
