#pragma once
// Numerical differentiation of sampled signals, for continuous-time fits dx/dt = Θ(x;u)Ξ.

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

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
    /// Fourth-order differences, uniform sampling only (every step within 1e-6 of the mean step h,
    /// relative): (x_{i−2} − 8x_{i−1} + 8x_{i+1} − x_{i+2})/(12h) inside, one-sided 5-point
    /// formulas (the slope of the quartic through the five end samples) at the two samples nearest
    /// each end. Needs 5 samples.
    kFiniteDifference4,
    /// Savitzky-Golay (Savitzky & Golay, Anal. Chem. 36:1627, 1964): the derivative at t_i of the
    /// least-squares polynomial of degree `order` through the `window` samples centred on t_i (at
    /// the ends, the first or last `window` samples, so the fit keeps its degree). Exact for
    /// polynomials of degree ≤ order. On uniform times the weights are computed once per position
    /// in the window, O(N·window) in all; on non-uniform times each window is fitted on its own
    /// times (in t scaled to [−1, 1] for conditioning). Needs `window` samples.
    kSavitzkyGolay,
  };
  Method method = Method::kFiniteDifference2;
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

/// Parses the CLI form: "fd" (= fd2), "fd2", "fd4", "savgol:WINDOW:ORDER". Throws
/// std::invalid_argument "--derivative 'x': expected fd, fd2, fd4 or savgol:WINDOW:ORDER".
DerivativeOptions ParseDerivativeSpec(std::string_view spec);
/// The inverse of ParseDerivativeSpec (for model provenance).
std::string ToString(const DerivativeOptions& options);

/// dy/dt of each column of y (N × c) sampled at t (N, strictly increasing) [units of y per s].
/// Throws std::invalid_argument for invalid options, t.size() != y.rows(), N <
/// options.MinimumSamples(), times that are not finite and strictly increasing, or, for fd4,
/// sampling that is not uniform.
Eigen::MatrixXd Differentiate(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                              const DerivativeOptions& options);

/// Savitzky-Golay smoothed values (the fitted polynomial at t_i) of each column; other methods
/// return y unchanged. Throws as Differentiate does (for Savitzky-Golay).
Eigen::MatrixXd Smooth(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                       const DerivativeOptions& options);

/// dx/dt of every episode's states, one matrix per episode. Throws std::runtime_error
/// "path:line: episode <id> has N samples; <method> needs at least M" for a short episode (the
/// line of its first row), and for fd4 "path:line: episode <id> is not uniformly sampled: ..."
/// (the line where the step differs); std::invalid_argument for invalid options.
std::vector<Eigen::MatrixXd> StateDerivatives(const Trajectory& trajectory,
                                              const DerivativeOptions& options);

}  // namespace sysid
