#pragma once
// Numerical differentiation of sampled signals, for continuous-time fits dx/dt = Θ(x;u)Ξ.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <string>
#include <string_view>
#include <vector>

#include "sysid/noise.hpp"
#include "sysid/trajectory.hpp"

namespace sysid {

/// How dx/dt is estimated from samples. Each episode is differentiated on its own (episodes never
/// share a stencil); near the ends one-sided stencils of the same order are used.
struct DerivativeOptions {
  enum class Method {
    /// Second-order central differences on the actual (possibly non-uniform) times:
    /// x'(t_i) ≈ [h₋² x_{i+1} − h₊² x_{i−1} + (h₊² − h₋²) x_i] / (h₊ h₋ (h₊ + h₋)),
    /// h₋ = t_i − t_{i−1}, h₊ = t_{i+1} − t_i; at the ends the one-sided 3-point formulas (the
    /// slope at the end sample of the parabola through the three end samples, on their actual
    /// times). Needs 3 samples.
    kFiniteDifference2,
    /// Fourth-order differences on uniformly sampled times, timestamp jitter up to kFd4MaxJitter
    /// (below) accepted: x'(t_i) is the slope at t_i of the quartic through the five samples of
    /// its stencil (centred inside, the first or last five at the two samples nearest each end),
    /// with weights from the actual times, so it stays O(h⁴) with jitter. On exactly uniform times
    /// (every step within 1e-9 of the mean step h) these are (x_{i−2} − 8x_{i−1} + 8x_{i+1} −
    /// x_{i+2})/(12h) inside and the one-sided 5-point formulas at the ends. Needs 5 samples.
    kFiniteDifference4,
    /// Savitzky-Golay (Savitzky & Golay, Anal. Chem. 36:1627, 1964): the derivative at t_i of the
    /// least-squares polynomial of degree `order` through the `window` samples centred on t_i (at
    /// the ends, the first or last `window` samples, so the fit keeps its degree). Exact for
    /// polynomials of degree ≤ order. On uniform times the weights are computed once per position
    /// in the window, O(N·window) in all; on non-uniform times each window is fitted on its own
    /// times (in t scaled to [−1, 1] for conditioning). Needs `window` samples.
    kSavitzkyGolay,
    /// Chosen from the data by ChooseDerivative (below): fd4 on clean uniform samples, fd2 on
    /// clean non-uniform ones, Savitzky-Golay with a window matched to the noise otherwise.
    /// The default: `--derivative auto`.
    kAuto,
  };
  Method method = Method::kAuto;
  /// Savitzky-Golay window length (samples); odd, ≥ 3, > order.
  int window = 9;
  /// Savitzky-Golay polynomial degree; 1 ≤ order ≤ 10.
  int order = 3;
  /// Throws std::invalid_argument naming the field ("DerivativeOptions::window = 8; must be odd")
  /// for an even or too small window, or an order out of range or not below the window. Window and
  /// order are only checked for kSavitzkyGolay, the only method that uses them.
  void Validate() const;
  /// The fewest samples an episode needs for this method.
  int MinimumSamples() const;
};

/// The timestamp jitter fd4 accepts (dimensionless): J = max_k |Δt_k − Δt_med| / Δt_med, over the
/// steps Δt_k = t_k − t_{k−1} of an episode and their median Δt_med. Up to it the samples count as
/// uniform ones from a jittery clock: fd4 takes its weights from the actual times, so its error
/// stays f⁽⁵⁾/120 · Π_{j≠i} (t_i − t_j), within (1 + J)⁴ of the uniform stencil's h⁴/30, and its
/// weights (relative to the largest) and noise gain Σw² (relative) differ from the uniform
/// stencil's by at most 4.5·J (measured at every stencil position on random steps within ±J):
/// 0.5 % here, so ChooseDerivative's model of fd4 (the uniform stencil
/// at the median step) holds and a report's "uniform sampling" is true. 1e-3 is 1 µs at 1 kHz:
/// a crystal-clocked acquisition (2e-5 is 20 ns at 1 kHz) is 50 times within it. A larger
/// deviation is irregular sampling rather than jitter (a dropped sample is J = 1; a variable-rate
/// log; software timestamps; times printed with too few digits), where the user should choose:
/// fd2 takes any spacing, Savitzky-Golay fits each window on its own times.
inline constexpr double kFd4MaxJitter = 1e-3;

/// Parses the CLI form: "auto", "fd" (= fd2), "fd2", "fd4", "savgol:WINDOW:ORDER". Throws
/// std::invalid_argument "--derivative 'x': expected auto, fd, fd2, fd4 or savgol:WINDOW:ORDER".
DerivativeOptions ParseDerivativeSpec(std::string_view spec);
/// The inverse of ParseDerivativeSpec (for model provenance).
std::string ToString(const DerivativeOptions& options);

/// The differentiator `--derivative auto` uses on some data, and why.
struct DerivativeChoice {
  DerivativeOptions options;  // never kAuto
  /// "noise 4.95% of the signal (state z), a fit's target: the least-biased stencil (...), uniform
  /// sampling: fd4" and the like.
  std::string reason;
};
/// Relative noise level (NoiseEstimate::relative, the largest over the states) at or below which
/// data count as clean: print rounding to 6 significant digits and simulation error sit below it,
/// and there fd4's truncation error, not noise, limits the derivative.
inline constexpr double kCleanNoiseLevel = 1e-5;
/// What the derivative is for: the error that matters differs.
enum class DerivativeUse {
  /// The targets of a least-squares fit over all the samples (BuildRegression): the fit averages
  /// the derivative's noise but not its smoothing bias.
  kRegressionTarget,
  /// A signal used sample by sample (`--derive` columns, Differentiate): every sample's error
  /// counts.
  kSignal,
};
/// The rule, from the sampling and sysid::EstimateNoise:
///  - clean data (relative noise ≤ kCleanNoiseLevel), episodes too short for a spectrum, or the
///    targets of a fit (kRegressionTarget) at any noise level: fd4 when every episode is
///    uniformly sampled (timestamp jitter ≤ kFd4MaxJitter, what fd4 accepts) with ≥ 5 samples,
///    else fd2. A fit's targets are not
///    smoothed: the fit averages their noise over all samples, but smoothing the targets and not
///    the library terms biases the coefficients. Measured (derivative_test, which prints every
///    fixed method's error: 3 draws of Lorenz and of a forced oscillator at 0, 1 and 5% noise):
///    on Lorenz at 5% every Savitzky-Golay window from 9 to 81 samples is several times further
///    off than fd4, and fd4 is the best or within 3x of the best fixed choice everywhere.
///    For noisy data the weak form (sysid/weak.hpp) is the method.
///  - a signal used sample by sample (kSignal) on noisy data: the candidate with the least
///    predicted mean-square error among fd2, fd4 (jitter ≤ kFd4MaxJitter) and Savitzky-Golay of
///    degree 3 and 5 on a ladder of windows from 5 to 501 that fit the shortest episode. The
///    prediction uses each state's spectrum (StateSpectrum): per band, the filter's bias on the
///    signal, |ω − H(ω)|²·S(ω) (H the filter's response on a uniform grid at the median step), plus
///    the white noise it passes, σ²·Σc²; relative to the derivative's power Σω²S and summed over the
///    states (derivative_test checks the choice against the measured errors of every candidate).
/// An empty trajectory gives fd2.
DerivativeChoice ChooseDerivative(const Trajectory& trajectory,
                                  DerivativeUse use = DerivativeUse::kRegressionTarget);
/// The same with the trajectory's noise estimate (sysid::EstimateNoise) computed already.
DerivativeChoice ChooseDerivative(const Trajectory& trajectory, DerivativeUse use,
                                  const NoiseEstimate& noise);

/// dy/dt of each column of y (N × c) sampled at t (N, strictly increasing) [units of y per s].
/// Throws std::invalid_argument for invalid options, t.size() != y.rows(), N <
/// options.MinimumSamples(), times that are not finite and strictly increasing, or, for fd4,
/// timestamp jitter above kFd4MaxJitter (the message names the measured jitter, the level, the
/// worst step and the alternatives fd2 and savgol).
/// kAuto chooses on (t, y) alone (ChooseDerivative).
Eigen::MatrixXd Differentiate(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                              const DerivativeOptions& options);

/// The matrix D (N × N, banded) with Differentiate(t, y, options) = D·y for every y: every method
/// is linear in the samples. Found by differentiating P = stencil-width combs of unit impulses at
/// once (row i's stencil holds exactly one impulse of each comb). kAuto is refused (choose first).
/// Used for the noise standard errors of noise-relative thresholds. Cost: one differentiation of
/// an N × P matrix.
Eigen::SparseMatrix<double> DifferentiationMatrix(const Eigen::VectorXd& t,
                                                  const DerivativeOptions& options);

/// Savitzky-Golay smoothed values (the fitted polynomial at t_i) of each column; other methods
/// return y unchanged. Throws as Differentiate does (for Savitzky-Golay).
Eigen::MatrixXd Smooth(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                       const DerivativeOptions& options);

/// dx/dt of every episode's states, one matrix per episode; kAuto chooses once for the whole
/// trajectory. Throws std::runtime_error
/// "path:line: episode <id> has N samples; <method> needs at least M" for a short episode (the
/// line of its first row), and for fd4 "path:line: episode <id> is not uniformly sampled:
/// timestamp jitter J (...); fd4 accepts at most 0.001 ...: use fd2 ... or savgol..." (the line
/// that ends the step furthest from the median step); std::invalid_argument for invalid options.
std::vector<Eigen::MatrixXd> StateDerivatives(const Trajectory& trajectory,
                                              const DerivativeOptions& options,
                                              DerivativeUse use = DerivativeUse::kRegressionTarget);

}  // namespace sysid
