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
                    const std::string& window_integrator) {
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
  if (window_integrator == "rk4") {
    options.prediction.window_integrator = validation::WindowIntegrator::kRk4;
  } else if (window_integrator == "cvode") {
    options.prediction.window_integrator = validation::WindowIntegrator::kCvode;
  } else {
    throw std::invalid_argument("window_integrator '" + window_integrator +
                                "': expected rk4 or cvode");
  }
  options.derivative = sysid::ParseDerivativeSpec(derivative);
  options.Validate();
  const sysid::SparseModel& model = handle.Described();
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
  const sysid::SparseModel& model = handle.Described();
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

json Nullable(const std::optional<double>& value) { return value ? json(*value) : json(nullptr); }

std::vector<double> Values(const Eigen::VectorXd& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

// One recipe as `sindy validate --json` reports it.
json RecipeJson(const validation::RecipeResult& recipe) {
  const validation::ModelCheck& check = recipe.check;
  json coefficients = json::array();
  for (const validation::CoefficientRow& row : check.coefficients) {
    coefficients.push_back({{"state", row.state},
                            {"term", row.term},
                            {"true", Nullable(row.truth)},
                            {"recovered", row.recovered}});
  }
  std::vector<double> worst;  // the worst state's error at each horizon
  for (Eigen::Index h = 0; h < check.prediction.multi_step_error.rows(); ++h) {
    worst.push_back(check.prediction.multi_step_error.row(h).maxCoeff());
  }
  return {{"recipe", recipe.name},
          {"description", recipe.description},
          {"passed", check.gate.passed},
          {"reasons", check.gate.reasons},
          {"rank_deficient", recipe.rank_deficient},
          {"rank", recipe.rank},
          {"P", check.num_parameters},
          {"P_nonzero", check.num_nonzero},
          {"max_coefficient_error", Nullable(check.max_coefficient_error)},
          {"support",
           {{"found", check.terms_found},
            {"spurious", check.terms_spurious},
            {"missed", check.terms_missed}}},
          {"one_step_error", Values(check.prediction.one_step_error)},
          {"multi_step_error", worst},
          {"valid_horizon",
           check.prediction.valid_horizon ? json(*check.prediction.valid_horizon) : json(nullptr)},
          {"coefficients", coefficients}};
}

json EnvJson(const validation::EnvValidation& v) {
  json env = RecipeJson(v.gated);
  env["paper_table1"] = {{"P", v.paper_parameters}, {"P_nonzero", v.paper_nonzero}};
  env["rollout_steps"] = v.rollout_steps;
  env["policy"] = v.policy;
  env["library"] = v.library_spec;
  // The prediction gate applies to the envs without an exact model only.
  env["min_horizon"] = v.gated.check.max_coefficient_error ? json(nullptr) : json(v.min_horizon);
  env["coverage"] = {{"low", Values(v.gated.coverage.low)},
                     {"high", Values(v.gated.coverage.high)},
                     {"samples", v.gated.coverage.samples},
                     {"excluded", v.gated.coverage.excluded},
                     {"after_termination", v.gated.coverage.after_termination}};
  env["literal_recipe"] = RecipeJson(v.paper);
  return env;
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
  json report = {{"passed", true}, {"seed", seed}, {"envs", json::object()}};
  for (const std::string& id : ids) {
    const validation::EnvValidation v = validation::ValidateEnv(id, options);
    report["envs"][v.env_id] = EnvJson(v);
    if (!v.passed()) report["passed"] = false;
  }
  return report.dump();
}

}  // namespace

void BindValidation(py::module_& m) {
  m.def("compare", &Compare, py::arg("model"), py::arg("x"), py::arg("t"), py::arg("u"),
        py::arg("horizons"), py::arg("hold"), py::arg("skip"), py::arg("divergence_factor"),
        py::arg("derivative"), py::arg("window_integrator"));
  m.def("score", &Score, py::arg("model"), py::arg("x"), py::arg("t"), py::arg("u"),
        py::arg("derivative"));
  m.def("validate", &Validate, py::arg("env"), py::arg("seed"), py::arg("tolerance"));
}

}  // namespace sindy_python
