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
    /// h₋ = t_i − t_{i−1}, h₊ = t_{i+1} − t_i; one-sided 3-point formulas at the ends. Needs 3 samples.
    kFiniteDifference2,
    /// Fourth-order differences, uniform sampling only: (x_{i−2} − 8x_{i−1} + 8x_{i+1} − x_{i+2})/(12h)
    /// inside, one-sided 5-point formulas at the ends. Needs 5 samples.
    kFiniteDifference4,
    /// Savitzky-Golay: the derivative at t_i of the least-squares polynomial of degree `order`
    /// through the `window` samples around t_i (shifted windows at the ends). Works on
    /// non-uniform times. Needs `window` samples.
    kSavitzkyGolay,
  };
  Method method = Method::kFiniteDifference2;
  /// Savitzky-Golay window length (samples); odd, > order.
  int window = 9;
  /// Savitzky-Golay polynomial degree; ≥ 1 for a derivative.
  int order = 3;
  /// Throws std::invalid_argument naming the field: an even or too small window, order < 1.
  void Validate() const;
  /// The fewest samples an episode needs for this method.
  int MinimumSamples() const;
};

/// Parses the CLI form: "fd" (= fd2), "fd2", "fd4", "savgol:WINDOW:ORDER". Throws
/// std::invalid_argument "--derivative 'x': expected fd, fd2, fd4 or savgol:WINDOW:ORDER".
DerivativeOptions ParseDerivativeSpec(std::string_view spec);
/// The inverse of ParseDerivativeSpec (for model provenance).
std::string ToString(const DerivativeOptions& options);

/// dy/dt of each column of y (N × c) sampled at t (N, strictly increasing). Throws
/// std::invalid_argument when N < options.MinimumSamples() or, for fd4, when the sampling is not
/// uniform.
Eigen::MatrixXd Differentiate(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                              const DerivativeOptions& options);

/// Savitzky-Golay smoothed values (the fitted polynomial at t_i) of each column; other methods
/// return y unchanged.
Eigen::MatrixXd Smooth(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                       const DerivativeOptions& options);

/// dx/dt of every episode's states, one matrix per episode. Throws std::runtime_error
/// "path:line: episode <id> has N samples; <method> needs at least M" for a short episode.
std::vector<Eigen::MatrixXd> StateDerivatives(const Trajectory& trajectory,
                                              const DerivativeOptions& options);

}  // namespace sysid
