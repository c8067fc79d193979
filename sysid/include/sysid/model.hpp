#pragma once
// Sparse models dx/dt = Θ(x;u)Ξ (continuous) and x[k+1] = Θ(x[k];u[k])Ξ (discrete), their
// equations, JSON model files (docs/CLI.md) and simulation through `integrators`.

#include <Eigen/Core>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "integrators/adaptive.hpp"
#include "integrators/ode.hpp"
#include "sysid/expression.hpp"
#include "sysid/library.hpp"
#include "sysid/provenance.hpp"

namespace sysid {

enum class TimeKind { kContinuous, kDiscrete };
const char* ToString(TimeKind kind);  // "continuous", "discrete"

/// A fitted sparse model. Θ's variables are the states followed by the controls.
class SparseModel {
 public:
  /// coefficients is Ξ: F × n (one column per state, one row per term). dt is the sampling
  /// interval of a discrete model [s] (> 0), or the data's sampling interval for a continuous one
  /// (informative only; 0 if unknown). Throws std::invalid_argument on mismatched sizes, a
  /// non-finite coefficient, or a term naming a variable that is neither a state nor a control.
  SparseModel(TimeKind time, double dt, std::vector<std::string> state_names,
              std::vector<std::string> control_names, Library library,
              Eigen::MatrixXd coefficients);

  TimeKind time() const { return time_; }
  double dt() const { return dt_; }
  const std::vector<std::string>& state_names() const { return state_names_; }
  const std::vector<std::string>& control_names() const { return control_names_; }
  int state_dim() const { return static_cast<int>(state_names_.size()); }
  int control_dim() const { return static_cast<int>(control_names_.size()); }
  const Library& library() const { return library_; }
  /// Ξ: F × n.
  const Eigen::MatrixXd& coefficients() const { return coefficients_; }
  /// The number of non-zero coefficients (P' of the paper's Table 1).
  int num_nonzero() const;

  /// The right-hand side at one point: dx/dt (continuous) or x[k+1] (discrete). x has n entries,
  /// u has m, out has n. Evaluates only the terms with a non-zero coefficient; no allocation.
  void Evaluate(const double* x, const double* u, double* out) const;
  /// The same for every row: X is N × n, U is N × m; returns N × n.
  Eigen::MatrixXd EvaluateRows(const Eigen::MatrixXd& x, const Eigen::MatrixXd& u) const;
  /// ∂f/∂x (n × n) at one point, from the symbolic derivatives of the terms.
  void Jacobian(const double* x, const double* u, Eigen::Ref<Eigen::MatrixXd> out) const;

  /// The switching functions of the active terms: the distinct arguments g of sign(g) and abs(g)
  /// that depend on a state (integrators/switching.hpp), e.g. "v" for a Coulomb friction term
  /// sign(v). A continuous model with any is simulated with event location and sliding.
  const std::vector<Expression>& switching_functions() const { return switches_.arguments; }
  int switch_dim() const { return static_cast<int>(switches_.arguments.size()); }
  /// g at one point (switch_dim() values).
  void EvaluateSwitches(const double* x, const double* u, double* g) const;
  /// ∂g/∂x (switch_dim() × n) at one point, from the symbolic derivatives.
  void SwitchJacobian(const double* x, const double* u, Eigen::Ref<Eigen::MatrixXd> out) const;
  /// Evaluate and Jacobian in a mode (switch_dim() values in [−1, 1]): sign(g_i) is mode[i],
  /// abs(g_i) is mode[i]·g_i; a null mode evaluates the terms as they are (Evaluate, Jacobian).
  void EvaluateInMode(const double* x, const double* u, const double* mode, double* out) const;
  void JacobianInMode(const double* x, const double* u, const double* mode,
                      Eigen::Ref<Eigen::MatrixXd> out) const;

  /// The equations, one line per state, e.g. "theta_dot' = theta_dot + 0.75 sin(theta) + 0.15 u",
  /// with `significant_digits` digits per coefficient (x' is dx/dt, or x[k+1] for a discrete model).
  std::string Equations(int significant_digits = 6) const;

  /// Free-run simulation from x0. Continuous: integrators::AdaptiveIntegrator at `times`
  /// (strictly increasing), controls K × m held over each interval (or interpolated, as `options`
  /// say); by default the method is chosen per model (explicit ERK, or CVODE BDF when the model is
  /// stiff: integrators/adaptive.hpp) and reported in the result's `method` and `method_reason`.
  /// Discrete: iteration over the rows of `controls` (times only label the samples: t_k =
  /// times[0] + k·dt; method "map"). The result holds every sample computed before a failure (see
  /// integrators::SimulationResult).
  integrators::SimulationResult Simulate(const Eigen::VectorXd& x0, const Eigen::VectorXd& times,
                                         const Eigen::MatrixXd& controls,
                                         const integrators::AdaptiveOptions& options = {}) const;

  /// The model as a vector field for the integrators (continuous models; the Jacobian included).
  /// The model must outlive it.
  std::unique_ptr<integrators::OdeSystem> AsOde() const;

  /// The JSON model file text: the model, then the keys of metadata_json(), then those of
  /// `extra_json` (a JSON object; its keys replace metadata keys of the same name). Neither may
  /// use the reserved keys of the model itself.
  std::string ToJson(std::string_view extra_json = "{}") const;
  /// Parses a model file. Throws std::runtime_error "path: ..." naming what is wrong: not JSON
  /// (with line and column), wrong format or version, a missing or mistyped key, a coefficient
  /// matrix that does not match the terms and states, a term that does not parse.
  static SparseModel FromJson(std::string_view text, std::string_view source);
  /// ToJson, written atomically.
  void Save(const std::filesystem::path& path, std::string_view extra_json = "{}") const;
  static SparseModel Load(const std::filesystem::path& path);
  /// The keys of the file other than the model itself (a JSON object text; "{}" if none): the
  /// provenance, the fit's metrics and warnings, the ensemble's and the refinement's reports.
  const std::string& metadata_json() const { return metadata_json_; }
  /// Replaces the metadata (a JSON object text; throws std::invalid_argument when it is not an
  /// object or uses a reserved key). Save and ToJson write it.
  void SetMetadataJson(std::string_view metadata_json);
  /// The typed "provenance" of the metadata (ParseProvenance): empty when none is recorded.
  const Provenance& provenance() const { return provenance_; }

 private:
  void Compile();

  TimeKind time_;
  double dt_;
  std::vector<std::string> state_names_;
  std::vector<std::string> control_names_;
  Library library_;
  Eigen::MatrixXd coefficients_;
  std::string metadata_json_ = "{}";
  Provenance provenance_;
  // The active terms (any non-zero coefficient), compiled over [states, controls].
  std::vector<int> active_;
  CompiledExpressions active_terms_;
  Eigen::MatrixXd active_coefficients_;  // A × n, row-major use in Evaluate
  CompiledExpressions active_derivatives_;  // A·n expressions: ∂θ_a/∂x_k at index a·n + k
  SwitchRegistry switches_;                  // the switching functions of the active terms
  CompiledExpressions switch_values_;        // g_i
  CompiledExpressions switch_gradients_;     // q·n expressions: ∂g_i/∂x_k at index i·n + k
};

}  // namespace sysid
