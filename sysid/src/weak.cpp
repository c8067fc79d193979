#include "sysid/weak.hpp"

#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "sysid/expression.hpp"

namespace sysid {
namespace {

constexpr long kBlockRows = 512;

std::string Number(double value) {
  std::ostringstream text;
  text.precision(3);
  text << value;
  return text.str();
}

// a = ω·r where the normalised transform Γ(ν+1)(2/a)^ν J_ν(a) first equals `response`, found by
// bisection on (0, first zero): the transform decreases monotonically there from 1 to 0.
double ScaledFrequencyAtResponse(int degree, double response) {
  TestFunction unit;
  unit.degree = degree;
  unit.radius = 1.0;
  // The first zero of J_ν lies below ν + 2.34·ν^(1/3) + 1 for ν ≥ 1/2 (it is ν + 1.8558ν^(1/3) +
  // O(ν^(−1/3))); scan up to it for the first sign change, then bisect.
  const double nu = degree + 0.5;
  double lo = 0.0, hi = 0.0;
  const double limit = nu + 2.34 * std::cbrt(nu) + 1.0;
  for (double a = 0.05; a <= limit; a += 0.05) {
    if (unit.Response(a) <= response) {
      hi = a;
      break;
    }
    lo = a;
  }
  if (hi == 0.0) hi = limit;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (unit.Response(mid) > response ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double EpisodeDuration(const Episode& e) {
  return e.num_samples() >= 2 ? e.t[e.t.size() - 1] - e.t[0] : 0.0;
}

// The trapezoidal weights on the times of an episode: w_i = (t_{i+1} − t_{i−1})/2, halved
// intervals at the ends.
Eigen::VectorXd TrapezoidWeights(const Eigen::VectorXd& t) {
  const long n = t.size();
  Eigen::VectorXd w = Eigen::VectorXd::Zero(n);
  for (long i = 0; i + 1 < n; ++i) {
    const double h = t[i + 1] - t[i];
    w[i] += 0.5 * h;
    w[i + 1] += 0.5 * h;
  }
  return w;
}

// Centres of the episode's test functions.
std::vector<double> Centres(const Episode& e, double radius, int per_episode) {
  std::vector<double> centres;
  const double t0 = e.t[0] + radius, t1 = e.t[e.t.size() - 1] - radius;
  if (t1 < t0) return centres;
  long count = per_episode;
  if (count == 0) count = static_cast<long>(std::floor((t1 - t0) / (0.25 * radius))) + 1;
  if (count == 1) {
    centres.push_back(0.5 * (t0 + t1));
    return centres;
  }
  for (long k = 0; k < count; ++k) {
    centres.push_back(t0 + (t1 - t0) * static_cast<double>(k) / static_cast<double>(count - 1));
  }
  return centres;
}

}  // namespace

double TestFunction::Value(double t) const {
  const double s = (t - center) / radius;
  if (!(std::abs(s) < 1.0)) return 0.0;
  return std::pow(1.0 - s * s, degree);
}

double TestFunction::Derivative(double t) const {
  const double s = (t - center) / radius;
  if (!(std::abs(s) < 1.0)) return 0.0;
  // d/dt (1 − s²)^p = p(1 − s²)^(p−1)·(−2s)/r.
  return -2.0 * degree * s * std::pow(1.0 - s * s, degree - 1) / radius;
}

double TestFunction::Integral() const {
  return radius * std::sqrt(std::numbers::pi) * std::exp(std::lgamma(degree + 1.0) -
                                                         std::lgamma(degree + 1.5));
}

double TestFunction::Response(double omega) const {
  const double a = std::abs(omega) * radius;
  const double nu = degree + 0.5;
  if (a < 1e-6) return 1.0 - a * a / (4.0 * (nu + 1.0));  // the series 1 − a²/(4(ν+1)) + ...
  return std::exp(std::lgamma(nu + 1.0) + nu * std::log(2.0 / a)) * std::cyl_bessel_j(nu, a);
}

void WeakFormOptions::Validate() const {
  const auto fail = [](const std::string& field, double value, const char* expected) {
    std::ostringstream message;
    message << "WeakFormOptions::" << field << " = " << value << "; must be " << expected;
    throw std::invalid_argument(message.str());
  };
  if (degree < 2 || degree > 32) fail("degree", degree, "in [2, 32]");
  if (!(radius >= 0.0) || !std::isfinite(radius)) fail("radius", radius, ">= 0 (0: automatic)");
  if (!(corner_response > 0.0 && corner_response < 1.0)) {
    fail("corner_response", corner_response, "in (0, 1)");
  }
  if (per_episode < 0) fail("per_episode", per_episode, ">= 0 (0: automatic)");
}

double ChooseWeakRadius(const Trajectory& trajectory, const NoiseEstimate& noise,
                        const WeakFormOptions& options, std::string* reason) {
  options.Validate();
  double longest = 0.0;
  for (const Episode& e : trajectory.episodes) longest = std::max(longest, EpisodeDuration(e));
  if (options.radius > 0.0) {
    if (2.0 * options.radius > longest) {
      throw std::runtime_error(trajectory.source + ": the weak form's test functions span 2r = " +
                               Number(2.0 * options.radius) + " s, longer than every episode " +
                               "(the longest lasts " + Number(longest) +
                               " s); give a smaller radius");
    }
    if (reason != nullptr) *reason = "set: " + Number(options.radius) + " s";
    return options.radius;
  }
  if (!(noise.step > 0.0)) {
    throw std::runtime_error(trajectory.source +
                             ": the weak form needs episodes of at least two samples");
  }
  int slowest = 0;
  for (Eigen::Index j = 1; j < noise.corner_frequency.size(); ++j) {
    if (noise.corner_frequency[j] < noise.corner_frequency[slowest]) slowest = static_cast<int>(j);
  }
  const double corner =
      noise.corner_frequency.size() > 0 ? noise.corner_frequency[slowest] : noise.nyquist;
  const double a = ScaledFrequencyAtResponse(options.degree, options.corner_response);
  double radius = a / (2.0 * std::numbers::pi * corner);
  std::string why = "automatic: response " + Number(options.corner_response) + " at " +
                    Number(corner) + " Hz, the corner frequency of state " +
                    trajectory.state_names[static_cast<std::size_t>(slowest)] + " (noise " +
                    Number(100.0 * noise.relative[slowest]) + "%)";
  const double least = kMinRadiusSamples * noise.step;
  if (radius < least) {
    radius = least;
    why += ", raised to " + Number(kMinRadiusSamples) + " sampling steps";
  }
  // A quarter of the shortest episode that holds a test function of this radius.
  double shortest = longest;
  for (const Episode& e : trajectory.episodes) {
    const double d = EpisodeDuration(e);
    if (d >= 2.0 * radius) shortest = std::min(shortest, d);
  }
  if (radius > 0.25 * shortest) {
    radius = std::max(least, 0.25 * shortest);
    why += ", capped at a quarter of the shortest episode";
  }
  if (2.0 * radius > longest) {
    throw std::runtime_error(trajectory.source + ": every episode is shorter than 2r = " +
                             Number(2.0 * radius) + " s (" + Number(kMinRadiusSamples * 2.0) +
                             " sampling steps), the shortest support the weak form integrates "
                             "accurately; use the strong form (without --weak)");
  }
  if (reason != nullptr) *reason = why + ": " + Number(radius) + " s";
  return radius;
}

WeakSystem BuildWeakSystem(const Trajectory& trajectory, const Library& library,
                           const WeakFormOptions& options) {
  options.Validate();
  const int n = trajectory.state_dim();
  const int m = trajectory.control_dim();
  const int terms = library.size();
  WeakSystem system;
  system.noise = EstimateNoise(trajectory);
  system.radius = ChooseWeakRadius(trajectory, system.noise, options, &system.radius_reason);
  std::vector<std::string> variables = trajectory.state_names;
  variables.insert(variables.end(), trajectory.control_names.begin(),
                   trajectory.control_names.end());
  const CompiledExpressions compiled(library.terms(), variables);
  const bool held = m > 0 && options.hold == integrators::ControlHold::kZeroOrder;

  long total = 0;
  std::vector<std::vector<double>> centres;
  for (const Episode& e : trajectory.episodes) {
    centres.push_back(e.num_samples() >= 2 ? Centres(e, system.radius, options.per_episode)
                                           : std::vector<double>());
    system.test_functions.push_back(static_cast<long>(centres.back().size()));
    system.skipped_episodes += centres.back().empty();
    total += static_cast<long>(centres.back().size());
  }
  if (total < terms) {
    std::ostringstream message;
    message << trajectory.source << ": the weak form has " << total << " test functions (radius "
            << Number(system.radius) << " s) for " << terms
            << " library terms; it needs at least as many (longer episodes, a smaller radius or "
               "more test functions per episode)";
    throw std::runtime_error(message.str());
  }
  system.design.resize(total, terms);
  system.targets.resize(total, n);
  system.noise_gram = Eigen::MatrixXd::Zero(terms, terms);

  long row = 0;
  Eigen::MatrixXd block(kBlockRows, terms);
  Eigen::MatrixXd shifted;  // (x_{i+1}, u_i) for the zero-order hold
  for (std::size_t index = 0; index < trajectory.episodes.size(); ++index) {
    const Episode& e = trajectory.episodes[index];
    const std::vector<double>& c = centres[index];
    const long k_e = static_cast<long>(c.size());
    if (k_e == 0) continue;
    const long samples = e.num_samples();
    const Eigen::VectorXd w = TrapezoidWeights(e.t);
    // V (φ-weights for Θ) and D (φ'-weights for x), K_e × N_e, column-major so that a block of
    // samples is a block of columns. Under the zero-order hold, V holds the left ends of the
    // intervals (x_i, u_i) and V_right the right ends (x_{i+1}, u_i) of interval i.
    std::vector<Eigen::Triplet<double>> v_entries, right_entries, d_entries;
    for (long k = 0; k < k_e; ++k) {
      TestFunction phi;
      phi.center = c[static_cast<std::size_t>(k)];
      phi.radius = system.radius;
      phi.degree = options.degree;
      const double scale =
          std::sqrt(static_cast<double>(samples) / static_cast<double>(k_e)) / phi.Integral();
      const double* begin = e.t.data();
      const long first = std::upper_bound(begin, begin + samples, phi.center - phi.radius) - begin;
      const long last = std::lower_bound(begin, begin + samples, phi.center + phi.radius) - begin;
      for (long i = first; i < last; ++i) {
        const double value = phi.Value(e.t[i]);
        d_entries.emplace_back(k, i, -scale * w[i] * phi.Derivative(e.t[i]));
        if (!held) {
          v_entries.emplace_back(k, i, scale * w[i] * value);
        } else {
          if (i + 1 < samples) v_entries.emplace_back(k, i, scale * 0.5 * (e.t[i + 1] - e.t[i]) * value);
          if (i >= 1) right_entries.emplace_back(k, i - 1, scale * 0.5 * (e.t[i] - e.t[i - 1]) * value);
        }
      }
    }
    Eigen::SparseMatrix<double> v(k_e, samples), d(k_e, samples), right(k_e, samples);
    v.setFromTriplets(v_entries.begin(), v_entries.end());
    d.setFromTriplets(d_entries.begin(), d_entries.end());
    if (held) right.setFromTriplets(right_entries.begin(), right_entries.end());
    system.targets.middleRows(row, k_e) = d * e.x;

    Eigen::MatrixXd inputs(samples, n + m);
    inputs.leftCols(n) = e.x;
    if (m > 0) inputs.rightCols(m) = e.u;
    if (held) {
      shifted.resize(samples, n + m);
      shifted.topLeftCorner(samples - 1, n) = e.x.bottomRows(samples - 1);
      shifted.topRightCorner(samples - 1, m) = e.u.topRows(samples - 1);
      shifted.row(samples - 1) = inputs.row(samples - 1);  // weight 0: no interval after it
    }
    auto rows = system.design.middleRows(row, k_e);
    rows.setZero();
    for (long begin = 0; begin < samples; begin += kBlockRows) {
      const long count = std::min(kBlockRows, samples - begin);
      compiled.EvaluateBlock(inputs, begin, count, block.topRows(count));
      rows.noalias() += v.middleCols(begin, count) * block.topRows(count);
      if (held) {
        compiled.EvaluateBlock(shifted, begin, count, block.topRows(count));
        rows.noalias() += right.middleCols(begin, count) * block.topRows(count);
      }
    }
    // D·Dᵀ is banded (supports overlap about 8 deep), so C costs O(K·F²) and not O(N·F²).
    const Eigen::SparseMatrix<double> ddt = d * Eigen::SparseMatrix<double>(d.transpose());
    system.noise_gram.noalias() += rows.transpose() * (ddt * rows);
    row += k_e;
  }
  return system;
}

}  // namespace sysid
