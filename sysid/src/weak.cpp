#include "sysid/weak.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "sysid/expression.hpp"

namespace sysid {
namespace {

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

// (1 − s²)^p and its s-derivative −2ps(1 − s²)^(p−1) by repeated squaring (p ≤ 32).
inline void Bump(double s, int p, double* value, double* slope) {
  const double base = 1.0 - s * s;
  double below = 1.0, power = base;  // base^(p−1) accumulated in `below`
  for (int e = p - 1; e > 0; e >>= 1) {
    if (e & 1) below *= power;
    power *= power;
  }
  *value = below * base;
  *slope = -2.0 * p * s * below;
}

}  // namespace

double TestFunction::Value(double t) const {
  const double s = (t - center) / radius;
  if (!(std::abs(s) < 1.0)) return 0.0;
  double value = 0.0, slope = 0.0;
  Bump(s, degree, &value, &slope);
  return value;
}

double TestFunction::Derivative(double t) const {
  const double s = (t - center) / radius;
  if (!(std::abs(s) < 1.0)) return 0.0;
  double value = 0.0, slope = 0.0;  // d/dt (1 − s²)^p = −2ps(1 − s²)^(p−1)/r
  Bump(s, degree, &value, &slope);
  return slope / radius;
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

namespace {

// The quadrature weights of one test function on the samples [first, last) of an episode:
// v (φ-weights of Θ at (x_i, u_i)), right (zero-order hold: φ-weights of Θ at (x_{i+1}, u_i),
// at index i for interval i) and d (−φ'-weights of x), each divided by ∫φ and times `scale`.
struct RowWeights {
  long first = 0, last = 0;
  std::vector<double> v, right, d;
};

void FillWeights(const Episode& e, const Eigen::VectorXd& trapezoid, const TestFunction& phi,
                 bool held, double scale, RowWeights& w) {
  const double* t = e.t.data();
  const long samples = e.num_samples();
  w.first = std::upper_bound(t, t + samples, phi.center - phi.radius) - t;
  w.last = std::lower_bound(t, t + samples, phi.center + phi.radius) - t;
  const long count = w.last - w.first;
  w.v.assign(static_cast<std::size_t>(count), 0.0);
  w.d.assign(static_cast<std::size_t>(count), 0.0);
  if (held) w.right.assign(static_cast<std::size_t>(count + 1), 0.0);
  const double normal = scale / phi.Integral();
  for (long i = w.first; i < w.last; ++i) {
    const std::size_t j = static_cast<std::size_t>(i - w.first);
    double value = 0.0, slope = 0.0;
    Bump((t[i] - phi.center) / phi.radius, phi.degree, &value, &slope);
    w.d[j] = -normal * trapezoid[i] * slope / phi.radius;
    if (!held) {
      w.v[j] = normal * trapezoid[i] * value;
    } else {
      // Interval i (t_i to t_{i+1}) holds u_i: its right end, x_{i+1}, is evaluated with u_i.
      if (i + 1 < samples) w.v[j] = normal * 0.5 * (t[i + 1] - t[i]) * value;
      if (i >= 1) w.right[j] = normal * 0.5 * (t[i] - t[i - 1]) * value;  // interval i − 1
    }
  }
}

}  // namespace

WeakSystem BuildWeakSystem(const Trajectory& trajectory, const Library& library,
                           const WeakFormOptions& options, bool noise_gram) {
  options.Validate();
  const int n = trajectory.state_dim();
  const int m = trajectory.control_dim();
  const int terms = library.size();
  WeakSystem system;
  // The spectra (corner frequencies) only matter for the automatic radius.
  system.noise = EstimateNoise(trajectory, /*spectra=*/options.radius == 0.0);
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
  if (noise_gram) system.noise_gram = Eigen::MatrixXd::Zero(terms, terms);

  // Θ is evaluated on the samples a chunk of consecutive test functions covers, then each row is
  // a weighted sum of Θ's rows: a banded product, with Θ never stored for the whole episode.
  constexpr long kChunkRows = 4096;
  Eigen::MatrixXd inputs, theta, theta_right;
  std::vector<RowWeights> weights;
  long row = 0;
  for (std::size_t index = 0; index < trajectory.episodes.size(); ++index) {
    const Episode& e = trajectory.episodes[index];
    const std::vector<double>& c = centres[index];
    const long k_e = static_cast<long>(c.size());
    if (k_e == 0) continue;
    const long samples = e.num_samples();
    const Eigen::VectorXd trapezoid = TrapezoidWeights(e.t);
    const double scale = std::sqrt(static_cast<double>(samples) / static_cast<double>(k_e));
    weights.resize(static_cast<std::size_t>(k_e));
    for (long k = 0; k < k_e; ++k) {
      TestFunction phi;
      phi.center = c[static_cast<std::size_t>(k)];
      phi.radius = system.radius;
      phi.degree = options.degree;
      RowWeights& w = weights[static_cast<std::size_t>(k)];
      FillWeights(e, trapezoid, phi, held, scale, w);
      Eigen::Map<const Eigen::RowVectorXd> d(w.d.data(), static_cast<Eigen::Index>(w.d.size()));
      system.targets.row(row + k).noalias() = d * e.x.middleRows(w.first, w.last - w.first);
    }
    for (long k0 = 0; k0 < k_e;) {
      // The chunk: test functions k0.. whose samples fit in kChunkRows rows from the first's.
      // From one sample before the first support: the interval that ends at its first sample.
      const long lo = std::max(0L, weights[static_cast<std::size_t>(k0)].first - 1);
      long k1 = k0 + 1;
      while (k1 < k_e && weights[static_cast<std::size_t>(k1)].last + 1 - lo <= kChunkRows) ++k1;
      const long hi = std::min(samples, weights[static_cast<std::size_t>(k1 - 1)].last + 1);
      const long count = hi - lo;
      inputs.resize(count, n + m);
      inputs.leftCols(n) = e.x.middleRows(lo, count);
      if (m > 0) inputs.rightCols(m) = e.u.middleRows(lo, count);
      compiled.EvaluateColumns(inputs, theta);
      if (held) {
        // (x_{i+1}, u_i) for i = lo..hi−1 (the last row repeats: its weight is 0).
        const long shifted = std::min(count, samples - 1 - lo);
        inputs.topLeftCorner(shifted, n) = e.x.middleRows(lo + 1, shifted);
        compiled.EvaluateColumns(inputs, theta_right);
      }
      for (long k = k0; k < k1; ++k) {
        const RowWeights& w = weights[static_cast<std::size_t>(k)];
        const long length = w.last - w.first;
        Eigen::Map<const Eigen::RowVectorXd> v(w.v.data(), length);
        auto out = system.design.row(row + k);
        out.noalias() = v * theta.middleRows(w.first - lo, length);
        if (held) {
          // right[j] belongs to interval first + j − 1 (theta_right's row first + j − 1 − lo);
          // right[0] is 0 when first = 0 (no interval before the episode).
          Eigen::Map<const Eigen::RowVectorXd> r(w.right.data() + 1, length - 1);
          if (length > 1) out.noalias() += r * theta_right.middleRows(w.first - lo, length - 1);
          if (w.first > lo) out.noalias() += w.right[0] * theta_right.row(w.first - 1 - lo);
        }
      }
      k0 = k1;
    }
    if (noise_gram) {
      // C = designᵀ·(D·Dᵀ)·design, with D·Dᵀ banded: the rows whose supports overlap.
      for (long k = 0; k < k_e; ++k) {
        const RowWeights& a = weights[static_cast<std::size_t>(k)];
        for (long l = k; l < k_e; ++l) {
          const RowWeights& b = weights[static_cast<std::size_t>(l)];
          if (b.first >= a.last) break;
          double dot = 0.0;
          for (long i = b.first; i < a.last; ++i) {
            dot += a.d[static_cast<std::size_t>(i - a.first)] * b.d[static_cast<std::size_t>(i - b.first)];
          }
          if (dot == 0.0) continue;
          const auto ga = system.design.row(row + k).transpose();
          const auto gb = system.design.row(row + l);
          if (l == k) {
            system.noise_gram.noalias() += dot * ga * gb;
          } else {
            system.noise_gram.noalias() += dot * (ga * gb + gb.transpose() * ga.transpose());
          }
        }
      }
    }
    row += k_e;
  }
  return system;
}

}  // namespace sysid
