#pragma once
// The diagnosis of a model against measurements, as `sindy diagnose` and Python's
// `sindy.diagnose` run it: the residual (derivative or one-step, chosen automatically for
// continuous models), where it fails (binned residuals, whiteness), and which physical effect is
// missing (the effect catalogue ranked on held-out rows), with the term a refit should add.

#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sysid/derivative.hpp"
#include "sysid/model.hpp"
#include "sysid/trajectory.hpp"
#include "validation/effects.hpp"
#include "validation/prediction.hpp"
#include "validation/residuals.hpp"

namespace validation {

/// Which residual a continuous model is diagnosed with.
enum class ResidualKind {
  /// Both; the one in which the model's relative error Σ_i RMS r_i / RMS(dx_i/dt) is smaller.
  /// Noisy data favour the smoothing differentiator; fast sampling of a band-limited input,
  /// whose derivative targets are biased, favours the one-step residual.
  kAuto,
  /// dx/dt from the differentiator recorded in the model (else DiagnoseOptions::derivative)
  /// minus the model's right-hand side.
  kDerivative,
  /// The one-step prediction error (x[k+1] − predicted x[k+1])/h: no differentiation.
  kOneStep,
};
const char* ToString(ResidualKind kind);  // "auto", "derivative", "one-step"
/// "auto", "derivative" or "one-step"; throws std::invalid_argument otherwise.
ResidualKind ParseResidualKind(std::string_view text);

struct DiagnoseOptions {
  ResidualOptions residuals;
  EffectOptions effects;
  /// The differentiator when the model records none (models fitted elsewhere). Default fd.
  sysid::DerivativeOptions derivative;
  ResidualKind residual = ResidualKind::kAuto;
  /// The control hold of the one-step predictions (default zero-order hold).
  PredictionOptions prediction;
  /// The check by simulation: the first `confirm_top` significant candidates (not delays, which
  /// the model cannot simulate) are added to the model, refitted, and the k-step (k =
  /// confirm_horizon samples) and free-run errors on the held-out rows compared with the model's;
  /// one that raises either is refuted (EffectCandidate::simulation_check). When none of the
  /// first confirm_top is confirmed, the check goes on down the ranking until one is, up to
  /// 3·confirm_top checked. 0: no check. >= 0, confirm_horizon >= 1.
  int confirm_top = 5;
  int confirm_horizon = 10;
  /// Throws std::invalid_argument naming the first field out of range.
  void Validate() const;
};

struct Diagnosis {
  /// The residuals analysed: derivative or one-step (continuous models), x[k+1] (discrete).
  ModelResiduals residuals;
  /// "derivative", "one-step" or "discrete".
  std::string residual_kind;
  /// For kAuto on a continuous model: both relative errors (else NaN).
  double derivative_error = std::numeric_limits<double>::quiet_NaN();
  double one_step_error = std::numeric_limits<double>::quiet_NaN();
  /// The differentiator used and whether it came from the model file.
  sysid::DerivativeOptions derivative;
  bool derivative_recorded = false;
  std::vector<EquationResiduals> analysis;
  EffectRanking ranking;
  /// The best significant candidate that is a library term (a delay is not one: it needs a
  /// shifted column), if any: what a refit should add.
  std::optional<std::size_t> refit_candidate;
  /// Every active term's removal test (RankTermRemovals), the flagged ones checked by
  /// simulation: `spurious` ones are probably not part of the system (an offset traded against
  /// a spring, a term fitting the differentiator).
  std::vector<TermRemoval> removals;
  /// Equations whose residual is structured (AnalyseResiduals found findings) but that no
  /// significant candidate confirmed by simulation explains, catalogue or form: the variables
  /// the residual depends on (worst first) and the forms that were tried.
  struct Unexplained {
    std::string state;
    std::vector<std::string> variables;
    std::vector<std::string> tried;
    std::string finding;  // the first finding, in words
    /// Forms of `variables` not tried yet, to try next with `--term`: a higher power, a kink
    /// (abs), an odd kink (v·|v|), and for two variables the products a²b² and a·|b| (canonical
    /// expression texts; those already in the model or tried are left out).
    std::vector<std::string> suggested;
  };
  std::vector<Unexplained> unexplained;
  long num_episodes = 0;
  /// Continuous models with sign() terms of the states: residual rows left out on their
  /// switching surfaces (sysid::SwitchingRowMask, as the fit does).
  long switching_rows = 0;
};

/// A simulation error must rise by more than this fraction to count as worse: the held-out
/// errors of two nearly equal models differ by a few tenths of a percent through the refit alone
/// (an effect that enters two equations of a discrete map, checked in one, moves the free run
/// by about 1.5%).
inline constexpr double kSimulationTolerance = 0.01;

/// The verdict of the simulation check from the held-out errors without and with a term: −1
/// (refuted) when the k-step or the free-run error rises by more than kSimulationTolerance
/// (relative) or turns infinite (a diverged run) where it was finite, else +1 (confirmed).
int SimulationVerdict(double k_step_before, double k_step_after, double free_run_before,
                      double free_run_after);

/// Diagnoses `model` on `data`. Throws std::invalid_argument for invalid options, a user term
/// that does not parse, names an unknown variable or is not finite on some row (naming the
/// source line), and too few rows; std::runtime_error as the residual computations do (a
/// discrete model at another sampling interval, ...).
Diagnosis Diagnose(const sysid::SparseModel& model, const sysid::Trajectory& data,
                   const DiagnoseOptions& options = {});

/// The diagnosis as the JSON object of `sindy diagnose --json` (docs/CLI.md): "effects" (best
/// first), "residuals" per equation, "significant", "residual", "rows", "relative_error",
/// "derivative", "criterion", the row counts and "refit_term"; without the keys only the command
/// line knows ("model", "data", "fit_command", "refit_output").
std::string DiagnosisJson(const Diagnosis& diagnosis);

}  // namespace validation
