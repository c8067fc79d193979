#pragma once
// Prediction metrics of a sparse model against measured trajectories: the NRMSE fit and RMSE of a
// predicted column, k-step-ahead prediction, free-run simulation with divergence detection, and
// the derivative-fit R² of a continuous model. The building blocks of `sindy compare`, the
// validation gate and the diagnosis tool.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "integrators/adaptive.hpp"
#include "integrators/ode.hpp"
#include "sysid/derivative.hpp"
#include "sysid/metrics.hpp"
#include "sysid/model.hpp"
#include "sysid/trajectory.hpp"

namespace validation {

/// The normalised-RMSE fit in percent, fit = 100 · (1 − ‖y − ŷ‖ / ‖y − mean(y)‖): sysid's
/// (sysid/metrics.hpp, where it is documented), which rl's free-run gate scores with too.
using sysid::FitPercent;
/// The root-mean-square error  sqrt(Σ (y − ŷ)² / N)  (units of y). NaN for N = 0. Throws
/// std::invalid_argument when the sizes differ.
double Rmse(const Eigen::Ref<const Eigen::VectorXd>& measured,
            const Eigen::Ref<const Eigen::VectorXd>& predicted);

/// Fit and RMSE of one state over the samples that were scored.
struct ErrorMetrics {
  double fit_percent = 0.0;  // [%], see FitPercent; NaN if not computable
  double rmse = 0.0;         // units of the state; NaN if no sample was scored
  long samples = 0;          // the samples that entered the sums
};

/// How the continuous models are stepped in k-step-ahead prediction.
enum class WindowIntegrator {
  /// Fixed-step RK4 written in place (no allocation per window), `rk4_substeps` steps per sample
  /// interval. The fast choice for many windows.
  kRk4,
  /// One CVODE BDF call per window (SparseModel::Simulate with method kBdf, whatever
  /// PredictionOptions::free_run_method says): the reference. On the Silverbox test file (21688
  /// windows of 50 samples) it took ~66 s of CPU against ~1 s for kRk4 (8 sub-steps), and the
  /// one-step RMSEs of the two agreed to 1.2e-5 (relative).
  kCvode,
};
const char* ToString(WindowIntegrator integrator);  // "rk4", "cvode"
/// "rk4" or "cvode"; throws std::invalid_argument "'x': expected rk4 or cvode".
WindowIntegrator ParseWindowIntegrator(std::string_view text);

/// Options shared by every prediction function here.
struct PredictionOptions {
  /// The control between samples for continuous models (measured band-limited inputs: kLinear).
  integrators::ControlHold control_hold = integrators::ControlHold::kZeroOrder;
  /// Samples excluded from every metric at the start of each episode (the start-up transient of
  /// a free run from an unknown initial condition; the Silverbox benchmark uses 50); >= 0.
  long skip = 0;
  /// A free run has diverged at the first sample where a state leaves
  /// [min − f·range, max + f·range] of that state over the measured data (range = max − min), or
  /// where the integrator fails. f (dimensionless) >= 0; the default 1 allows the run a band of
  /// one data range on either side before calling it diverged.
  double divergence_factor = 1.0;
  /// Stepper of k-step windows for continuous models.
  WindowIntegrator window_integrator = WindowIntegrator::kRk4;
  /// RK4 steps per sample interval in k-step windows; >= 1, or 0 (the default): automatic
  /// (ChooseRk4Substeps).
  int rk4_substeps = 0;
  /// Threads stepping the k-step windows (each window is independent: the results are the same
  /// for any count); 0 (the default): one per hardware thread, fewer for short data; >= 0.
  int threads = 0;
  /// The method of the free runs of continuous models (SimulateEpisodes, SparseModel::Simulate):
  /// auto by default, explicit ERK unless the model is stiff (integrators/adaptive.hpp).
  integrators::AdaptiveOptions::Method free_run_method = integrators::AdaptiveOptions::Method::kAuto;
  /// Tolerances of the free runs and CVODE windows (dimensionless, units of x).
  double relative_tolerance = 1e-8;
  double absolute_tolerance = 1e-10;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

/// k-step-ahead predictions. predicted[h][e] is an N_e × n matrix for horizons[h] and episode e:
/// row k is the state at sample k predicted from the measured state x_j, j = max(0, k − K), by
/// simulating k − j steps with the measured controls (so near an episode's start the prediction
/// starts from x_0 and every sample has one). Rows whose window failed (non-finite state, CVODE
/// failure) are NaN.
struct KStepPredictions {
  std::vector<int> horizons;
  /// The RK4 sub-steps per sample interval of continuous models' windows (chosen, or given).
  int rk4_substeps = 0;
  std::vector<std::vector<Eigen::MatrixXd>> predicted;
  long failed_windows = 0;  // windows that ended before their horizon
};

/// The automatic RK4 sub-steps of k-step windows: the fewest of 1, 2, 4 whose windows (up to
/// `horizon` samples, from up to 16 starts spread over the data) agree with twice as many
/// sub-steps to kAutoSubstepTolerance of each state's range in the data, else kMaxAutoSubsteps.
/// RK4's error falls 16-fold per doubling, so the chosen count is within about a fifteenth of
/// that tolerance of the exact window: far below the 5 digits the reports print. A model sampled
/// far faster than its time scales needs 1 (the stick-slip drive at 1 kHz, spectral radius
/// 5.5 1/s); discrete models: 1.
inline constexpr double kAutoSubstepTolerance = 1e-9;
inline constexpr int kMaxAutoSubsteps = 8;
int ChooseRk4Substeps(const sysid::SparseModel& model, const sysid::Trajectory& data,
                      int horizon, const PredictionOptions& options = {});
/// Predictions for every horizon with one window per start sample (each window is stepped up to
/// the largest horizon and read at every horizon): cost O(N · max K) right-hand-side evaluations
/// (×4·rk4_substeps for RK4). Discrete models iterate x[k+1] = f(x[k], u[k]) in place.
/// Throws std::invalid_argument for invalid options, an empty or non-positive horizon, or a
/// trajectory whose state or control names differ from the model's.
KStepPredictions PredictKStep(const sysid::SparseModel& model, const sysid::Trajectory& data,
                              const std::vector<int>& horizons,
                              const PredictionOptions& options = {});

/// One free run per episode, from its first measured state with its measured controls.
struct FreeRun {
  double episode_id = 0.0;
  /// N × n; rows after a divergence by integrator failure are NaN.
  Eigen::MatrixXd states;
  integrators::SimulationStatus status = integrators::SimulationStatus::kSuccess;
  std::string message;  // the integrator's message on failure
  /// The method that ran and why (integrators::SimulationResult::method and method_reason):
  /// "erk", "bdf", "erk+bdf", ... for a continuous model, "map" for a discrete one.
  std::string method;
  std::string method_reason;
  /// When the run diverged (left the band of PredictionOptions::divergence_factor or the
  /// integrator failed): the time of the first such sample [s] (for a failure, the time the
  /// integrator reached) and its index.
  std::optional<double> divergence_time;
  std::optional<long> divergence_sample;
  bool diverged() const { return divergence_time.has_value(); }
};

/// Free runs of every episode (SparseModel::Simulate with options.free_run_method, control_hold
/// and the tolerances for continuous models; iteration for discrete ones). Throws as
/// PredictKStep does.
std::vector<FreeRun> SimulateEpisodes(const sysid::SparseModel& model,
                                      const sysid::Trajectory& data,
                                      const PredictionOptions& options = {});

/// Metrics per state of predictions (one N_e × n matrix per episode, in episode order) against
/// the measured states, over the samples k >= max(skip, 1) of each episode whose prediction is
/// finite (sample 0 is the predictions' initial condition, not a prediction).
/// Returns n entries. Throws std::invalid_argument on mismatched shapes.
std::vector<ErrorMetrics> ScorePredictions(const sysid::Trajectory& data,
                                           const std::vector<Eigen::MatrixXd>& predicted,
                                           long skip);

/// The derivative method recorded in the model file's provenance ("derivative": "fd4", ...), if
/// any (none for discrete fits, whose provenance says "none").
std::optional<sysid::DerivativeOptions> RecordedDerivative(const sysid::SparseModel& model);

/// R² of the derivative fit of a continuous model, per state:  1 − Σ(ẋ − f(x,u))² / Σ(ẋ − mean ẋ)²
/// with ẋ from sysid::StateDerivatives(data, derivative), over the samples k >= skip of every
/// episode. NaN for a state whose ẋ is constant. Throws std::invalid_argument for a discrete model
/// and as PredictKStep and sysid::StateDerivatives do.
Eigen::VectorXd DerivativeRSquared(const sysid::SparseModel& model, const sysid::Trajectory& data,
                                   const sysid::DerivativeOptions& derivative, long skip = 0);

}  // namespace validation
