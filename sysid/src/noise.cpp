#include "sysid/noise.hpp"

#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <sstream>
#include <vector>

namespace sysid {
namespace {

// C(2k, k) for k = kDifferenceOrder: the variance gain of the k-th difference on white noise.
double CentralBinomial(int k) {
  double c = 1.0;
  for (int i = 1; i <= k; ++i) c = c * static_cast<double>(k + i) / static_cast<double>(i);
  return c;
}

// The binomial weights of the k-th forward difference: Δᵏx_i = Σ_j weights[j]·x_{i+j}.
std::vector<double> DifferenceWeights(int k) {
  std::vector<double> w(static_cast<std::size_t>(k) + 1);
  double c = 1.0;
  for (int j = 0; j <= k; ++j) {
    w[static_cast<std::size_t>(j)] = ((k - j) % 2 == 0 ? 1.0 : -1.0) * c;
    c = c * static_cast<double>(k - j) / static_cast<double>(j + 1);
  }
  return w;
}

// Appends |Δᵏ y_i| of one column segment to `out`.
void AppendDifferences(const double* y, long n, std::vector<double>& out) {
  static const std::vector<double> w = DifferenceWeights(kDifferenceOrder);
  for (long i = 0; i + kDifferenceOrder < n; ++i) {
    double d = 0.0;
    for (int j = 0; j <= kDifferenceOrder; ++j) d += w[static_cast<std::size_t>(j)] * y[i + j];
    out.push_back(std::abs(d));
  }
}

double SigmaFromDifferences(std::vector<double>& values) {
  if (values.empty()) return 0.0;
  const auto middle = values.begin() + static_cast<long>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  // 0.6745 = Φ⁻¹(3/4): the median of |N(0, s²)| is 0.6745·s.
  return *middle / (0.6744897501960817 * std::sqrt(CentralBinomial(kDifferenceOrder)));
}

// The largest 2^a·3^b·5^c ≤ n: kissfft (Eigen's FFT backend) is fast on such lengths.
long SmoothLength(long n) {
  long best = 1;
  for (long p2 = 1; p2 <= n; p2 *= 2) {
    for (long p3 = p2; p3 <= n; p3 *= 3) {
      for (long p5 = p3; p5 <= n; p5 *= 5) best = std::max(best, p5);
    }
  }
  return best;
}

// The Hann periodogram of a series normalised by Σw², bins 0..length/2, on the centred smooth
// length of its samples. One per series length: the window and the FFT's twiddle factors are
// made once and reused for every state of an episode.
class Periodogram {
 public:
  explicit Periodogram(long n) : length_(SmoothLength(n)), window_(static_cast<std::size_t>(length_)) {
    fft_.SetFlag(Eigen::FFT<double>::HalfSpectrum);
    // w_i = (1 − cos(2πi/(L−1)))/2, the cosine by rotation (no cos per sample).
    const double angle = 2.0 * std::numbers::pi / static_cast<double>(std::max<long>(length_ - 1, 1));
    const std::complex<double> step(std::cos(angle), std::sin(angle));
    std::complex<double> phase(1.0, 0.0);
    for (long i = 0; i < length_; ++i) {
      window_[static_cast<std::size_t>(i)] = 0.5 - 0.5 * phase.real();
      power_ += window_[static_cast<std::size_t>(i)] * window_[static_cast<std::size_t>(i)];
      phase *= step;
      if (i % 1024 == 1023) phase /= std::abs(phase);  // keep |phase| = 1 against rounding
    }
  }
  long length() const { return length_; }
  // The periodogram of y (n samples, the length this was made for).
  const std::vector<double>& operator()(const double* y, long n) {
    const long start = (n - length_) / 2;
    double mean = 0.0;
    for (long i = 0; i < length_; ++i) mean += y[start + i];
    mean /= static_cast<double>(length_);
    windowed_.resize(static_cast<std::size_t>(length_));
    for (long i = 0; i < length_; ++i) {
      windowed_[static_cast<std::size_t>(i)] = window_[static_cast<std::size_t>(i)] * (y[start + i] - mean);
    }
    fft_.fwd(spectrum_, windowed_);
    result_.resize(static_cast<std::size_t>(length_ / 2) + 1);
    for (std::size_t k = 0; k < result_.size(); ++k) result_[k] = std::norm(spectrum_[k]) / power_;
    return result_;
  }

 private:
  long length_;
  std::vector<double> window_, windowed_, result_;
  std::vector<std::complex<double>> spectrum_;
  double power_ = 0.0;
  Eigen::FFT<double> fft_;
};

// The highest frequency bin whose band-averaged Hann periodogram of y (n samples) exceeds
// kCornerFactor times the white-noise floor of standard deviation sigma, as a fraction of the
// Nyquist frequency (1 when the whole band is above).
double CornerFraction(Periodogram& periodogram, const double* y, long n, double sigma) {
  const long length = periodogram.length();
  const std::vector<double>& power = periodogram(y, n);
  const long bins = length / 2;  // bins 1..bins, bin `bins` at the Nyquist frequency
  std::vector<double> cumulative(static_cast<std::size_t>(bins) + 1, 0.0);
  for (long k = 1; k <= bins; ++k) {
    cumulative[static_cast<std::size_t>(k)] =
        cumulative[static_cast<std::size_t>(k - 1)] + power[static_cast<std::size_t>(k)];
  }
  const double floor = sigma * sigma;
  // Bands of ±max(4, k/8) bins: at least 8 bins averaged, and a constant relative resolution.
  for (long k = bins; k >= 1; --k) {
    const long half = std::max<long>(4, k / 8);
    const long lo = std::max<long>(1, k - half), hi = std::min(bins, k + half);
    const double average = (cumulative[static_cast<std::size_t>(hi)] -
                            cumulative[static_cast<std::size_t>(lo - 1)]) /
                           static_cast<double>(hi - lo + 1);
    if (average > kCornerFactor * floor) {
      return static_cast<double>(k) / static_cast<double>(bins);
    }
  }
  return 1.0 / static_cast<double>(bins);
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const auto middle = values.begin() + static_cast<long>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace

BandSpectrum StateSpectrum(const Trajectory& trajectory, int state, const NoiseEstimate& noise,
                           int bands) {
  BandSpectrum out;
  out.sigma = noise.sigma[state];
  if (bands < 1 || !(noise.nyquist > 0.0)) return out;
  Eigen::VectorXd signal = Eigen::VectorXd::Zero(bands), bins = Eigen::VectorXd::Zero(bands);
  double weight = 0.0;
  const double floor = out.sigma * out.sigma;
  for (const Episode& e : trajectory.episodes) {
    if (e.num_samples() < kMinSpectrumSamples) continue;
    Periodogram periodogram(e.num_samples());
    const long used = periodogram.length();
    const std::vector<double>& power = periodogram(e.x.col(state).data(), e.num_samples());
    const long half = static_cast<long>(power.size()) - 1;
    const double share = static_cast<double>(used);
    // Bin k (1..half) lies at k/half of the Nyquist frequency; the 2 counts the negative
    // frequencies, whose bins mirror these.
    for (long k = 1; k <= half; ++k) {
      const int band = std::min(bands - 1, static_cast<int>(static_cast<double>(k) /
                                                            static_cast<double>(half) * bands));
      const double both = k == half ? 1.0 : 2.0;
      signal[band] += share * both * power[static_cast<std::size_t>(k)];
      bins[band] += share * both;
    }
    weight += share;
  }
  if (weight == 0.0) return out;
  out.signal = signal / weight;
  out.bins = bins / weight;
  // The noise is subtracted per band, not per bin (a bin's periodogram of noise alone is
  // exponentially distributed, so max(P − σ², 0) would leave e⁻¹σ² of it in every bin). Above
  // the corner frequency the signal is not told apart from the noise and counts as 0 (the few
  // noise bands that fluctuate above any margin would otherwise weigh with ω²). Below it, a band
  // counts when it stands 3 standard deviations of its noise sum above the noise: the doubled
  // bins are one draw each, and Hann-windowed neighbours are correlated, so the spread of the sum
  // is about σ²·√(2·bins).
  for (int b = 0; b < bands; ++b) {
    const double noise_power = floor * out.bins[b];
    const double margin = 3.0 * floor * std::sqrt(2.0 * std::max(out.bins[b], 1.0));
    const double f = (b + 0.5) * (noise.nyquist / bands);
    const double corner = state < noise.corner_frequency.size() ? noise.corner_frequency[state]
                                                                : noise.nyquist;
    const bool above = f > corner || out.signal[b] <= noise_power + margin;
    out.signal[b] = above ? 0.0 : out.signal[b] - noise_power;
  }
  out.frequency = (Eigen::VectorXd::LinSpaced(bands, 0.0, bands - 1.0).array() + 0.5) *
                  (noise.nyquist / bands);
  return out;
}

Eigen::VectorXd EstimateNoiseLevel(const Eigen::MatrixXd& y) {
  Eigen::VectorXd sigma = Eigen::VectorXd::Zero(y.cols());
  std::vector<double> values;
  for (Eigen::Index j = 0; j < y.cols(); ++j) {
    values.clear();
    AppendDifferences(y.col(j).data(), y.rows(), values);
    sigma[j] = SigmaFromDifferences(values);
  }
  return sigma;
}

NoiseEstimate EstimateNoise(const Trajectory& trajectory, bool spectra) {
  const int n = trajectory.state_dim();
  NoiseEstimate estimate;
  estimate.sigma = Eigen::VectorXd::Zero(n);
  estimate.signal_std = Eigen::VectorXd::Zero(n);
  estimate.relative = Eigen::VectorXd::Zero(n);
  if (spectra) estimate.corner_frequency = Eigen::VectorXd::Zero(n);
  std::vector<double> steps;
  for (const Episode& e : trajectory.episodes) {
    for (Eigen::Index k = 1; k < e.t.size(); ++k) steps.push_back(e.t[k] - e.t[k - 1]);
  }
  estimate.step = Median(steps);
  estimate.nyquist = estimate.step > 0.0 ? 0.5 / estimate.step : 0.0;
  std::vector<double> values;
  for (int j = 0; j < n; ++j) {
    values.clear();
    double sum = 0.0, squares = 0.0;
    long count = 0;
    for (const Episode& e : trajectory.episodes) {
      AppendDifferences(e.x.col(j).data(), e.num_samples(), values);
      sum += e.x.col(j).sum();
      squares += e.x.col(j).squaredNorm();
      count += e.num_samples();
    }
    estimate.sigma[j] = SigmaFromDifferences(values);
    if (count > 1) {
      const double mean = sum / static_cast<double>(count);
      estimate.signal_std[j] =
          std::sqrt(std::max(0.0, squares / static_cast<double>(count) - mean * mean));
    }
    estimate.relative[j] =
        estimate.signal_std[j] > 0.0 ? estimate.sigma[j] / estimate.signal_std[j] : 0.0;
  }
  if (!spectra) return estimate;
  std::vector<std::vector<double>> corners(static_cast<std::size_t>(n));
  for (const Episode& e : trajectory.episodes) {
    if (e.num_samples() < kMinSpectrumSamples) continue;
    Periodogram periodogram(e.num_samples());
    for (int j = 0; j < n; ++j) {
      corners[static_cast<std::size_t>(j)].push_back(
          CornerFraction(periodogram, e.x.col(j).data(), e.num_samples(), estimate.sigma[j]));
    }
  }
  for (int j = 0; j < n; ++j) {
    const std::vector<double>& c = corners[static_cast<std::size_t>(j)];
    estimate.corner_frequency[j] = (c.empty() ? 1.0 : Median(c)) * estimate.nyquist;
  }
  return estimate;
}

std::string NoiseEstimate::Describe(const std::vector<std::string>& state_names) const {
  std::ostringstream text;
  text.precision(3);
  for (Eigen::Index j = 0; j < sigma.size(); ++j) {
    if (j > 0) text << "; ";
    if (static_cast<std::size_t>(j) < state_names.size()) {
      text << state_names[static_cast<std::size_t>(j)];
    } else {
      text << 'x' << j;
    }
    text << ": " << 100.0 * relative[j] << "% (sigma " << sigma[j] << ")";
    if (j < corner_frequency.size()) text << ", corner " << corner_frequency[j] << " Hz";
  }
  return text.str();
}

}  // namespace sysid
