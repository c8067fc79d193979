#include "sysid/derivative.hpp"

#include "sysid/noise.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace sysid {
namespace {

using Method = DerivativeOptions::Method;

// Largest Savitzky-Golay degree accepted: beyond it the local fits gain nothing and lose digits.
constexpr int kMaxOrder = 10;
// fd4 and Savitzky-Golay use their uniform-step weights (fd4: the formulas in units of the mean
// step h; Savitzky-Golay: weights computed once) when every step is within this of the mean step,
// relative; otherwise each sample gets weights from its own times, exact but slower. Ignoring a
// deviation δ·h of every step moves fd4's nodes by at most 2δh, an error of at most
// Σ|w|·2δh·|x'| = (18/12h)·2δh·|x'| = 3δ|x'| inside: 3e-9 of the slope here, below the digits
// that sampled data carry.
constexpr double kUniformWeightsTolerance = 1e-9;

// The weights w of the derivative at z of the polynomial through (nodes[j], f_j), j < count:
// p'(z) = Σ w_j f_j, where w_j = l_j'(z) is the slope of the j-th Lagrange basis polynomial,
//   l_j'(z) = Σ_{k≠j} 1/(s_j − s_k) · Π_{i≠j,k} (z − s_i)/(s_j − s_i).
// For the few nodes of an end stencil (3 or 5) the O(count³) cost is nothing.
Eigen::VectorXd InterpolantDerivativeWeights(const double* nodes, int count, double z) {
  Eigen::VectorXd weights = Eigen::VectorXd::Zero(count);
  for (int j = 0; j < count; ++j) {
    for (int k = 0; k < count; ++k) {
      if (k == j) continue;
      double term = 1.0 / (nodes[j] - nodes[k]);
      for (int i = 0; i < count; ++i) {
        if (i != j && i != k) term *= (z - nodes[i]) / (nodes[j] - nodes[i]);
      }
      weights(j) += term;
    }
  }
  return weights;
}

// The mean step of t (N ≥ 2) and the first k ≥ 1 whose step t_k − t_{k−1} differs from it by more
// than relative_tolerance·mean, or 0 when every step is within.
struct StepCheck {
  double mean_step = 0.0;
  long first_irregular = 0;
};

StepCheck CheckUniformSteps(const Eigen::VectorXd& t, double relative_tolerance) {
  const long n = t.size();
  StepCheck check;
  check.mean_step = (t(n - 1) - t(0)) / static_cast<double>(n - 1);
  for (long k = 1; k < n; ++k) {
    if (std::abs((t(k) - t(k - 1)) - check.mean_step) > relative_tolerance * check.mean_step) {
      check.first_irregular = k;
      break;
    }
  }
  return check;
}

// The weights of the derivative at node `at` of the polynomial through (nodes[j], f_j), j < count
// (distinct nodes s_j): InterpolantDerivativeWeights at z = s_at, in O(count²) operations:
//   w_j = Π_{i≠j,at} (s_at − s_i) / Π_{i≠j} (s_j − s_i)  (j ≠ at),  w_at = Σ_{k≠at} 1/(s_at − s_k).
// The error is f⁽ⁿ⁾(ξ)/n! · Π_{j≠at} (s_at − s_j), n = count: O(h⁴) for 5 nodes steps h apart.
void NodeDerivativeWeights(const double* nodes, int count, int at, double* weights) {
  weights[at] = 0.0;
  for (int j = 0; j < count; ++j) {
    if (j == at) continue;
    weights[at] += 1.0 / (nodes[at] - nodes[j]);
    double numerator = 1.0, denominator = nodes[j] - nodes[at];
    for (int i = 0; i < count; ++i) {
      if (i == j || i == at) continue;
      numerator *= nodes[at] - nodes[i];
      denominator *= nodes[j] - nodes[i];
    }
    weights[j] = numerator / denominator;
  }
}

// The timestamp jitter of t (N ≥ 2): max_k |Δt_k − Δt_med| / Δt_med over the steps
// Δt_k = t_k − t_{k−1}, Δt_med their median, and the k of the first largest deviation.
struct Jitter {
  double median_step = 0.0;
  double relative = 0.0;
  long worst = 0;  // 0 when N < 2
};

Jitter MeasureJitter(const Eigen::VectorXd& t) {
  Jitter jitter;
  const long n = t.size();
  if (n < 2) return jitter;
  std::vector<double> steps(static_cast<std::size_t>(n - 1));
  for (long k = 1; k < n; ++k) steps[static_cast<std::size_t>(k - 1)] = t(k) - t(k - 1);
  std::vector<double> sorted = steps;
  const std::size_t middle = sorted.size() / 2;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(middle),
                   sorted.end());
  jitter.median_step = sorted[middle];
  if (sorted.size() % 2 == 0) {
    const double below = *std::max_element(sorted.begin(),
                                           sorted.begin() + static_cast<std::ptrdiff_t>(middle));
    jitter.median_step = 0.5 * (jitter.median_step + below);
  }
  double largest = -1.0;
  for (long k = 1; k < n; ++k) {
    const double deviation = std::abs(steps[static_cast<std::size_t>(k - 1)] - jitter.median_step);
    if (deviation > largest) {
      largest = deviation;
      jitter.worst = k;
    }
  }
  jitter.relative = largest / jitter.median_step;
  return jitter;
}

// Three significant digits, for jitter levels in messages.
std::string Digits3(double value) {
  std::ostringstream out;
  out.precision(3);
  out << value;
  return out.str();
}

const char* MethodName(Method method) {
  switch (method) {
    case Method::kFiniteDifference2:
      return "fd2";
    case Method::kFiniteDifference4:
      return "fd4";
    case Method::kSavitzkyGolay:
      return "savgol";
    case Method::kAuto:
      return "auto";
  }
  return "?";
}

// Throws std::invalid_argument for mismatched sizes, too few samples, or times that do not
// strictly increase.
void CheckSamples(const char* caller, const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                  const DerivativeOptions& options) {
  std::ostringstream message;
  message << caller << ": ";
  if (t.size() != y.rows()) {
    message << "t has " << t.size() << " samples but y has " << y.rows()
            << " rows; expected one row per sample";
    throw std::invalid_argument(message.str());
  }
  if (t.size() < options.MinimumSamples()) {
    message << t.size() << " samples; " << ToString(options) << " needs at least "
            << options.MinimumSamples();
    throw std::invalid_argument(message.str());
  }
  for (long k = 0; k < t.size(); ++k) {
    if (!std::isfinite(t(k))) {
      message << "t(" << k << ") = " << t(k) << "; expected finite times";
      throw std::invalid_argument(message.str());
    }
    if (k > 0 && !(t(k) > t(k - 1))) {
      message << "t(" << k << ") = " << FormatDouble(t(k)) << " is not after t(" << k - 1
              << ") = " << FormatDouble(t(k - 1)) << "; expected strictly increasing times";
      throw std::invalid_argument(message.str());
    }
  }
}

// Second order: the central formula of the header inside, one-sided 3-point formulas (the
// derivative of the parabola through the three end samples, at the end sample) at both ends.
Eigen::MatrixXd FiniteDifference2(const Eigen::VectorXd& t, const Eigen::MatrixXd& y) {
  const long n = t.size();
  Eigen::MatrixXd dydt(n, y.cols());
  // Plain loops over the column-major storage: no temporary per row, no weight arrays (fresh
  // memory costs more than recomputing three weights).
  const long columns = y.cols();
  const double* const in = y.data();
  double* const out = dydt.data();
  for (long i = 1; i + 1 < n; ++i) {
    const double h_minus = t(i) - t(i - 1);
    const double h_plus = t(i + 1) - t(i);
    const double denominator = h_plus * h_minus * (h_plus + h_minus);
    const double w_plus = h_minus * h_minus / denominator;
    const double w_minus = -h_plus * h_plus / denominator;
    const double w_centre = (h_plus * h_plus - h_minus * h_minus) / denominator;
    for (long c = 0; c < columns; ++c) {
      const double* const column = in + c * n;
      out[c * n + i] = w_plus * column[i + 1] + w_minus * column[i - 1] + w_centre * column[i];
    }
  }
  // Ends: nodes relative to the end sample, so no digits are lost to a large t.
  for (const long first : {0L, n - 3}) {
    const long at = first == 0 ? 0 : n - 1;
    const double nodes[3] = {t(first) - t(at), t(first + 1) - t(at), t(first + 2) - t(at)};
    const Eigen::VectorXd w = InterpolantDerivativeWeights(nodes, 3, 0.0);
    dydt.row(at) = w(0) * y.row(first) + w(1) * y.row(first + 1) + w(2) * y.row(first + 2);
  }
  return dydt;
}

// Fourth order on a uniform grid of step h: (y_{i−2} − 8y_{i−1} + 8y_{i+1} − y_{i+2})/(12h) inside,
// and at the two samples nearest each end the derivative of the quartic through the five end
// samples (the one-sided 5-point formulas, also O(h⁴)).
Eigen::MatrixXd FiniteDifference4(const Eigen::VectorXd& t, const Eigen::MatrixXd& y, double h) {
  const long n = t.size();
  Eigen::MatrixXd dydt(n, y.cols());
  if (n > 4) {
    const long inner = n - 4;
    for (Eigen::Index c = 0; c < y.cols(); ++c) {
      const auto column = [&](long first) { return y.col(c).segment(first, inner); };
      dydt.col(c).segment(2, inner) =
          (column(0) - 8.0 * column(1) + 8.0 * column(3) - column(4)) / (12.0 * h);
    }
  }
  const double nodes[5] = {0.0, 1.0, 2.0, 3.0, 4.0};  // in units of h
  for (int position = 0; position < 2; ++position) {
    // Start: samples 0..4 evaluated at `position`; end: the mirror image, samples n−5..n−1.
    const Eigen::VectorXd w = InterpolantDerivativeWeights(nodes, 5, position) / h;
    Eigen::RowVectorXd start = Eigen::RowVectorXd::Zero(y.cols());
    Eigen::RowVectorXd end = Eigen::RowVectorXd::Zero(y.cols());
    for (int j = 0; j < 5; ++j) {
      start += w(j) * y.row(j);
      end -= w(j) * y.row(n - 1 - j);
    }
    dydt.row(position) = start;
    dydt.row(n - 1 - position) = end;
  }
  return dydt;
}

// Fourth order on any times: at each t_i the derivative of the quartic through the five samples
// of its stencil (centred inside, the first or last five at the ends, as FiniteDifference4), with
// weights from their actual times relative to t_i (so no digits are lost to a large t).
Eigen::MatrixXd FiniteDifference4OnTimes(const Eigen::VectorXd& t, const Eigen::MatrixXd& y) {
  const long n = t.size();
  Eigen::MatrixXd dydt(n, y.cols());
  double nodes[5], weights[5];
  for (long i = 0; i < n; ++i) {
    const long first = std::clamp<long>(i - 2, 0, n - 5);
    for (int j = 0; j < 5; ++j) nodes[j] = t(first + j) - t(i);
    NodeDerivativeWeights(nodes, 5, static_cast<int>(i - first), weights);
    for (Eigen::Index c = 0; c < y.cols(); ++c) {
      double sum = 0.0;
      for (int j = 0; j < 5; ++j) sum += weights[j] * y(first + j, c);
      dydt(i, c) = sum;
    }
  }
  return dydt;
}

// Savitzky-Golay: at each t_i, the least-squares polynomial of degree `order` through the `window`
// samples centred on i (or the first/last `window` samples near the ends), evaluated
// (derivative = 0) or differentiated (derivative = 1) at t_i. The fit variable is
// s = (t − t_i)/scale so the Vandermonde matrix stays well conditioned.
Eigen::MatrixXd SavitzkyGolay(const Eigen::VectorXd& t, const Eigen::MatrixXd& y, int window,
                              int order, int derivative) {
  const long n = t.size();
  const int half = window / 2;
  const int num_coefficients = order + 1;
  Eigen::MatrixXd result(n, y.cols());
  const auto window_start = [&](long i) { return std::clamp<long>(i - half, 0, n - window); };

  const StepCheck steps = CheckUniformSteps(t, kUniformWeightsTolerance);
  if (steps.first_irregular == 0) {
    // Uniform: the weights depend only on where t_i sits in its window (the centre inside, the
    // first or last `half` places near the ends), so compute the `window` weight vectors once.
    // Column q: nodes s_j = (j − q)/half, j < window; weights = row `derivative` of pinv(V).
    const double scale = half * steps.mean_step;
    Eigen::MatrixXd weights(window, window);
    Eigen::MatrixXd vandermonde(window, num_coefficients);
    for (int q = 0; q < window; ++q) {
      for (int j = 0; j < window; ++j) {
        const double s = static_cast<double>(j - q) / half;
        double power = 1.0;
        for (int k = 0; k < num_coefficients; ++k, power *= s) vandermonde(j, k) = power;
      }
      const Eigen::MatrixXd pseudo_inverse =
          vandermonde.colPivHouseholderQr().solve(Eigen::MatrixXd::Identity(window, window));
      weights.col(q) = pseudo_inverse.row(derivative).transpose();
    }
    if (derivative == 1) weights /= scale;
    for (long i = 0; i < n; ++i) {
      const long start = window_start(i);
      result.row(i).noalias() = weights.col(i - start).transpose() * y.middleRows(start, window);
    }
    return result;
  }

  // Non-uniform: fit each window on its own times.
  Eigen::MatrixXd vandermonde(window, num_coefficients);
  for (long i = 0; i < n; ++i) {
    const long start = window_start(i);
    const double scale = std::max(t(i) - t(start), t(start + window - 1) - t(i));
    for (int j = 0; j < window; ++j) {
      const double s = (t(start + j) - t(i)) / scale;
      double power = 1.0;
      for (int k = 0; k < num_coefficients; ++k, power *= s) vandermonde(j, k) = power;
    }
    const Eigen::MatrixXd coefficients =
        vandermonde.colPivHouseholderQr().solve(y.middleRows(start, window));
    result.row(i) = coefficients.row(derivative);
    if (derivative == 1) result.row(i) /= scale;
  }
  return result;
}

}  // namespace

void DerivativeOptions::Validate() const {
  if (method != Method::kSavitzkyGolay) return;  // window and order are Savitzky-Golay's only
  std::ostringstream message;
  if (window % 2 == 0) {
    message << "DerivativeOptions::window = " << window << "; must be odd";
  } else if (window < 3) {
    message << "DerivativeOptions::window = " << window << "; must be >= 3";
  } else if (order < 1) {
    message << "DerivativeOptions::order = " << order << "; must be >= 1 for a derivative";
  } else if (order > kMaxOrder) {
    message << "DerivativeOptions::order = " << order << "; must be <= " << kMaxOrder;
  } else if (window <= order) {
    message << "DerivativeOptions::window = " << window << "; must be > order = " << order;
  } else {
    return;
  }
  throw std::invalid_argument(message.str());
}

int DerivativeOptions::MinimumSamples() const {
  switch (method) {
    case Method::kFiniteDifference2:
      return 3;
    case Method::kFiniteDifference4:
      return 5;
    case Method::kSavitzkyGolay:
      return window;
    case Method::kAuto:
      return 3;  // fd2 when nothing longer fits
  }
  return 3;
}

DerivativeOptions ParseDerivativeSpec(std::string_view spec) {
  const std::string expected =
      "--derivative '" + std::string(spec) +
      "': expected auto, fd, fd2, fd4 or savgol:WINDOW:ORDER";
  DerivativeOptions options;
  if (spec == "auto") {
    options.method = Method::kAuto;
    return options;
  }
  if (spec == "fd" || spec == "fd2") {
    options.method = Method::kFiniteDifference2;
    return options;
  }
  if (spec == "fd4") {
    options.method = Method::kFiniteDifference4;
    return options;
  }
  constexpr std::string_view kPrefix = "savgol:";
  if (spec.substr(0, kPrefix.size()) != kPrefix) throw std::invalid_argument(expected);
  const std::string_view rest = spec.substr(kPrefix.size());
  const std::size_t colon = rest.find(':');
  if (colon == std::string_view::npos) throw std::invalid_argument(expected);
  const auto parse_int = [&](std::string_view text, int& value) {
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (text.empty() || error != std::errc() || end != text.data() + text.size()) {
      throw std::invalid_argument(expected + " (WINDOW and ORDER are integers)");
    }
  };
  options.method = Method::kSavitzkyGolay;
  parse_int(rest.substr(0, colon), options.window);
  parse_int(rest.substr(colon + 1), options.order);
  try {
    options.Validate();
  } catch (const std::invalid_argument& error) {
    throw std::invalid_argument("--derivative '" + std::string(spec) + "': " + error.what());
  }
  return options;
}

std::string ToString(const DerivativeOptions& options) {
  if (options.method != Method::kSavitzkyGolay) return MethodName(options.method);
  return std::string(MethodName(options.method)) + ":" + std::to_string(options.window) + ":" +
         std::to_string(options.order);
}

namespace {

// (t, y) as a one-episode trajectory, for ChooseDerivative.
Trajectory OneSegment(const Eigen::VectorXd& t, const Eigen::MatrixXd& y) {
  Trajectory trajectory;
  trajectory.source = "data";
  for (Eigen::Index j = 0; j < y.cols(); ++j) {
    std::string name = "y";
    name += std::to_string(j);
    trajectory.state_names.push_back(std::move(name));
  }
  Episode episode;
  episode.t = t;
  episode.x = y;
  episode.u.resize(y.rows(), 0);
  trajectory.episodes.push_back(std::move(episode));
  return trajectory;
}

}  // namespace

namespace {

// The interior weights c_1..c_M of a uniform-step differentiator in units of 1/h (the stencil is
// antisymmetric, c_{−j} = −c_j): x'(t_i) ≈ Σ_j c_j (x_{i+j} − x_{i−j}) / h.
std::vector<double> InteriorWeights(const DerivativeOptions& options) {
  switch (options.method) {
    case Method::kFiniteDifference2:
      return {0.5};
    case Method::kFiniteDifference4:
      return {8.0 / 12.0, -1.0 / 12.0};
    case Method::kSavitzkyGolay: {
      // The slope at 0 of the least-squares polynomial of degree q through offsets −M..M, in the
      // scaled offset u = j/M: c_j = [(AᵀA)⁻¹Aᵀ]_{1,j} / M, A_{jk} = u_j^k.
      const int m = options.window / 2, q = options.order;
      Eigen::MatrixXd a(2 * m + 1, q + 1);
      for (int j = -m; j <= m; ++j) {
        const double u = static_cast<double>(j) / m;
        double power = 1.0;
        for (int k = 0; k <= q; ++k, power *= u) a(j + m, k) = power;
      }
      const Eigen::MatrixXd solve = (a.transpose() * a).ldlt().solve(a.transpose());
      std::vector<double> c(static_cast<std::size_t>(m));
      for (int j = 1; j <= m; ++j) c[static_cast<std::size_t>(j - 1)] = solve(1, j + m) / m;
      return c;
    }
    case Method::kAuto:
      break;
  }
  return {};
}

// The predicted mean-square error of the derivative of every state, relative to the mean square
// of the derivative itself, summed over the states: per band, the filter's bias on the signal
// |ω − 2Σ c_j sin(jωh)/h|²·S plus the white noise it passes, σ²·2Σc_j²/h² per DFT bin.
double PredictedError(const std::vector<double>& c, double h,
                      const std::vector<BandSpectrum>& spectra) {
  double noise_gain = 0.0;
  for (double w : c) noise_gain += 2.0 * w * w;
  noise_gain /= h * h;
  double total = 0.0;
  for (const BandSpectrum& s : spectra) {
    double bias = 0.0, power = 0.0;
    for (Eigen::Index b = 0; b < s.frequency.size(); ++b) {
      if (s.signal[b] == 0.0) continue;
      const double omega = 2.0 * std::numbers::pi * s.frequency[b];
      // sin(jx) by the recurrence sin((j+1)x) = 2cos(x)·sin(jx) − sin((j−1)x).
      const double x = omega * h, two_cos = 2.0 * std::cos(x);
      double previous = 0.0, current = std::sin(x), response = 0.0;
      for (double w : c) {
        response += w * current;
        const double next = two_cos * current - previous;
        previous = current;
        current = next;
      }
      const double error = omega - 2.0 * response / h;
      bias += error * error * s.signal[b];
      power += omega * omega * s.signal[b];
    }
    if (power > 0.0) total += (bias + noise_gain * s.sigma * s.sigma * s.bins.sum()) / power;
  }
  return total;
}

}  // namespace

DerivativeChoice ChooseDerivative(const Trajectory& trajectory, DerivativeUse use) {
  return ChooseDerivative(trajectory, use, EstimateNoise(trajectory));
}

DerivativeChoice ChooseDerivative(const Trajectory& trajectory, DerivativeUse use,
                                  const NoiseEstimate& noise) {
  if (use == DerivativeUse::kSignal && noise.corner_frequency.size() == 0 &&
      trajectory.state_dim() > 0) {
    return ChooseDerivative(trajectory, use, EstimateNoise(trajectory));  // the spectra are needed
  }
  DerivativeChoice choice;
  choice.options.method = Method::kFiniteDifference2;
  long shortest = 0;
  double jitter = 0.0;  // the largest of the episodes' (MeasureJitter)
  for (const Episode& e : trajectory.episodes) {
    const long n = e.num_samples();
    shortest = shortest == 0 ? n : std::min(shortest, n);
    if (n >= 2) jitter = std::max(jitter, MeasureJitter(e.t).relative);
  }
  // Uniform as fd4 takes it: timestamp jitter within kFd4MaxJitter.
  const bool uniform = jitter <= kFd4MaxJitter;
  if (shortest < 3 || trajectory.state_dim() == 0) {
    choice.reason = "too few samples to choose: fd2";
    return choice;
  }
  int noisiest = 0;
  for (int j = 1; j < trajectory.state_dim(); ++j) {
    if (noise.relative[j] > noise.relative[noisiest]) noisiest = j;
  }
  std::ostringstream reason;
  reason.precision(3);
  reason << "noise " << 100.0 * noise.relative[noisiest] << "% of the signal (state "
         << trajectory.state_names[static_cast<std::size_t>(noisiest)] << ")";
  const bool target = use == DerivativeUse::kRegressionTarget;
  const bool clean = noise.relative[noisiest] <= kCleanNoiseLevel;
  std::vector<BandSpectrum> spectra;  // only a noisy signal needs them
  if (!clean && !target) {
    for (int j = 0; j < trajectory.state_dim(); ++j) {
      BandSpectrum spectrum = StateSpectrum(trajectory, j, noise);
      if (spectrum.frequency.size() == 0) continue;  // no episode long enough for a spectrum
      spectra.push_back(std::move(spectrum));
    }
  }
  if (clean || target || spectra.empty()) {
    const bool fd4 = uniform && shortest >= 5;
    choice.options.method = fd4 ? Method::kFiniteDifference4 : Method::kFiniteDifference2;
    reason << (clean ? ", clean"
               : spectra.empty() ? ", episodes too short for a spectrum"
                                 : ", a fit's target: the least-biased stencil (smoothing the "
                                   "target but not the library terms biases the coefficients; "
                                   "--weak is the method for noisy data)")
           << ", " << (uniform ? "uniform" : "non-uniform") << " sampling";
    if (jitter > kUniformWeightsTolerance) {
      reason << " (timestamp jitter " << Digits3(jitter) << (uniform ? " <= " : " > ")
             << Digits3(kFd4MaxJitter) << ", the most fd4 accepts)";
    }
    if (uniform && !fd4) reason << ", episodes of " << shortest << " samples";
    reason << ": " << ToString(choice.options);
    choice.reason = reason.str();
    return choice;
  }
  // Candidates: fd2, fd4 (timestamp jitter within kFd4MaxJitter only) and Savitzky-Golay of
  // degree 3 and 5 on a geometric ladder of windows that fit the shortest episode.
  std::vector<DerivativeOptions> candidates;
  DerivativeOptions candidate;
  candidate.method = Method::kFiniteDifference2;
  candidates.push_back(candidate);
  if (uniform && shortest >= 5) {
    candidate.method = Method::kFiniteDifference4;
    candidates.push_back(candidate);
  }
  for (int window : {5, 7, 9, 11, 13, 15, 19, 23, 27, 31, 37, 43, 51, 61, 71, 81, 95, 111, 131,
                     151, 181, 211, 251, 301, 361, 431, 501}) {
    if (window > shortest) break;
    for (int order : {3, 5}) {
      if (order >= window - 1) continue;
      candidate.method = Method::kSavitzkyGolay;
      candidate.window = window;
      candidate.order = order;
      candidates.push_back(candidate);
    }
  }
  double best = std::numeric_limits<double>::infinity();
  for (const DerivativeOptions& option : candidates) {
    const double error = PredictedError(InteriorWeights(option), noise.step, spectra);
    if (error < best) {
      best = error;
      choice.options = option;
    }
  }
  reason << ": " << ToString(choice.options) << ", the least predicted derivative error ("
         << std::sqrt(best / static_cast<double>(spectra.size())) * 100.0
         << "% rms) among fd2, fd4 and Savitzky-Golay windows";
  choice.reason = reason.str();
  return choice;
}

Eigen::MatrixXd Differentiate(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                              const DerivativeOptions& options) {
  options.Validate();
  CheckSamples("Differentiate", t, y, options);
  if (options.method == Method::kAuto) {
    return Differentiate(t, y, ChooseDerivative(OneSegment(t, y), DerivativeUse::kSignal).options);
  }
  switch (options.method) {
    case Method::kFiniteDifference2:
      return FiniteDifference2(t, y);
    case Method::kFiniteDifference4: {
      const Jitter jitter = MeasureJitter(t);
      if (!(jitter.relative <= kFd4MaxJitter)) {
        const long k = jitter.worst;
        std::ostringstream message;
        message << "Differentiate: fd4 accepts timestamp jitter up to " << Digits3(kFd4MaxJitter)
                << " (max |step - median step| / median step), but these times have "
                << Digits3(jitter.relative) << ": the step from t(" << k - 1
                << ") = " << FormatDouble(t(k - 1)) << " to t(" << k << ") = " << FormatDouble(t(k))
                << " is " << FormatDouble(t(k) - t(k - 1)) << " and the median step is "
                << FormatDouble(jitter.median_step)
                << "; use fd2 (any spacing) or savgol:WINDOW:ORDER (fitted on each window's times)";
        throw std::invalid_argument(message.str());
      }
      const StepCheck steps = CheckUniformSteps(t, kUniformWeightsTolerance);
      if (steps.first_irregular == 0) return FiniteDifference4(t, y, steps.mean_step);
      return FiniteDifference4OnTimes(t, y);
    }
    case Method::kSavitzkyGolay:
      return SavitzkyGolay(t, y, options.window, options.order, /*derivative=*/1);
    case Method::kAuto:
      break;
  }
  return {};
}

Eigen::SparseMatrix<double> DifferentiationMatrix(const Eigen::VectorXd& t,
                                                  const DerivativeOptions& options) {
  if (options.method == Method::kAuto) {
    throw std::invalid_argument("DifferentiationMatrix: choose the method first (not auto)");
  }
  const long n = t.size();
  // Row i's stencil is the `width` consecutive samples from first(i): centred inside, the first
  // or last `width` samples at the ends, for every method.
  const long width = options.method == Method::kFiniteDifference2   ? 3
                     : options.method == Method::kFiniteDifference4 ? 5
                                                                    : options.window;
  const long half = width / 2;
  const auto first = [&](long i) { return std::clamp(i - half, 0L, std::max(n - width, 0L)); };
  const long combs = std::min(width, n);
  Eigen::MatrixXd impulses = Eigen::MatrixXd::Zero(n, combs);
  for (long i = 0; i < n; ++i) impulses(i, i % combs) = 1.0;
  const Eigen::MatrixXd d = Differentiate(t, impulses, options);
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<std::size_t>(n * width));
  for (long i = 0; i < n; ++i) {
    const long lo = first(i), hi = std::min(lo + width, n);
    for (long j = lo; j < hi; ++j) {
      const double value = d(i, j % combs);
      if (value != 0.0) entries.emplace_back(i, j, value);
    }
  }
  Eigen::SparseMatrix<double> matrix(n, n);
  matrix.setFromTriplets(entries.begin(), entries.end());
  return matrix;
}

Eigen::MatrixXd Smooth(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                       const DerivativeOptions& options) {
  options.Validate();
  if (options.method == Method::kAuto) {
    CheckSamples("Smooth", t, y, options);
    return Smooth(t, y, ChooseDerivative(OneSegment(t, y), DerivativeUse::kSignal).options);
  }
  if (options.method != Method::kSavitzkyGolay) return y;
  CheckSamples("Smooth", t, y, options);
  return SavitzkyGolay(t, y, options.window, options.order, /*derivative=*/0);
}

std::vector<Eigen::MatrixXd> StateDerivatives(const Trajectory& trajectory,
                                              const DerivativeOptions& requested,
                                              DerivativeUse use) {
  requested.Validate();
  const DerivativeOptions options = requested.method == Method::kAuto
                                        ? ChooseDerivative(trajectory, use).options
                                        : requested;
  // "path:line: " of sample k of an episode ("path: " without source lines).
  const auto where = [&trajectory](const Episode& episode, long k) {
    std::ostringstream text;
    text << trajectory.source;
    if (k >= 0 && k < static_cast<long>(episode.lines.size())) {
      text << ':' << episode.lines[static_cast<std::size_t>(k)];
    }
    text << ": ";
    return text.str();
  };
  std::vector<Eigen::MatrixXd> derivatives;
  derivatives.reserve(trajectory.episodes.size());
  for (const Episode& episode : trajectory.episodes) {
    const long n = episode.num_samples();
    if (n < options.MinimumSamples()) {
      std::ostringstream message;
      message << where(episode, 0) << "episode " << FormatDouble(episode.id) << " has " << n
              << (n == 1 ? " sample; " : " samples; ") << ToString(options) << " needs at least "
              << options.MinimumSamples();
      throw std::runtime_error(message.str());
    }
    if (options.method == Method::kFiniteDifference4) {
      const Jitter jitter = MeasureJitter(episode.t);
      if (!(jitter.relative <= kFd4MaxJitter)) {
        const long k = jitter.worst;
        std::ostringstream message;
        message << where(episode, k) << "episode " << FormatDouble(episode.id)
                << " is not uniformly sampled: timestamp jitter " << Digits3(jitter.relative)
                << " (the step from t = " << FormatDouble(episode.t(k - 1)) << " to "
                << FormatDouble(episode.t(k)) << " is "
                << FormatDouble(episode.t(k) - episode.t(k - 1)) << ", the median step "
                << FormatDouble(jitter.median_step) << "); fd4 accepts at most "
                << Digits3(kFd4MaxJitter)
                << " (max |step - median step| / median step): use fd2 (any spacing) or "
                   "savgol:WINDOW:ORDER (fitted on each window's times)";
        throw std::runtime_error(message.str());
      }
    }
    derivatives.push_back(Differentiate(episode.t, episode.x, options));
  }
  return derivatives;
}

}  // namespace sysid
