// Tests of sysid/noise.hpp: the noise level, corner frequency and signal spectrum estimated from
// samples, against signals whose noise and spectrum are known.
#include "sysid/noise.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <numbers>
#include <random>

#include "sysid/noisy_systems.hpp"

namespace {

// 3 sines (1, 2 and 3 Hz, amplitudes 1, 0.5, 0.25) sampled at 100 Hz for `seconds`, plus white
// noise of standard deviation sigma.
sysid::Trajectory Sines(double sigma, double seconds, std::uint64_t seed) {
  const long n = static_cast<long>(seconds * 100.0) + 1;
  sysid::Trajectory trajectory;
  trajectory.source = "sines";
  trajectory.state_names = {"s"};
  sysid::Episode e;
  e.t = Eigen::VectorXd::LinSpaced(n, 0.0, seconds);
  e.x.resize(n, 1);
  e.u.resize(n, 0);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, sigma);
  for (long i = 0; i < n; ++i) {
    const double t = e.t[i];
    e.x(i, 0) = std::sin(2 * std::numbers::pi * t) + 0.5 * std::sin(4 * std::numbers::pi * t + 1) +
                0.25 * std::sin(6 * std::numbers::pi * t + 2) + normal(rng);
  }
  trajectory.episodes.push_back(std::move(e));
  return trajectory;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(noise)

BOOST_AUTO_TEST_CASE(the_noise_level_of_white_noise_on_a_smooth_signal) {
  for (double sigma : {1e-3, 0.01, 0.1}) {
    const sysid::NoiseEstimate estimate = sysid::EstimateNoise(Sines(sigma, 200.0, 3));
    BOOST_TEST_INFO("sigma " << sigma);
    // 20001 samples: the median of |Δ⁶x| has a relative standard deviation near
    // 1.25/√(N/3) ≈ 1.5% (neighbouring differences share samples, about 3 per independent one);
    // 6% is 4 of them. The sines leak h⁶·x⁽⁶⁾ ≈ (2π·3·0.01)⁶·0.25 ≈ 1e-5 into the differences,
    // far below the smallest σ.
    BOOST_TEST(std::abs(estimate.sigma[0] / sigma - 1.0) < 0.06, "estimated " << estimate.sigma[0]);
    BOOST_TEST(std::abs(estimate.relative[0] - estimate.sigma[0] / estimate.signal_std[0]) < 1e-15);
  }
}

BOOST_AUTO_TEST_CASE(a_clean_recording_is_clean) {
  const sysid::NoiseEstimate lorenz = sysid::EstimateNoise(noisy_systems::Lorenz());
  for (int j = 0; j < 3; ++j) {
    // RK4's error (~1e-9) and rounding are all there is; the clean limit of the automatic
    // differentiator is 1e-5.
    BOOST_TEST(lorenz.relative[j] < 1e-6, "state " << j << ": " << lorenz.relative[j]);
    // Nothing sinks into noise below the Nyquist frequency of a clean series.
    BOOST_TEST(lorenz.corner_frequency[j] > 20.0);
  }
  BOOST_TEST(std::abs(lorenz.step - 0.002) < 1e-12);
  BOOST_TEST(std::abs(lorenz.nyquist - 250.0) < 1e-6);
}

BOOST_AUTO_TEST_CASE(the_noise_of_each_state_of_a_multistate_recording) {
  for (double level : {0.01, 0.1}) {
    const sysid::NoiseEstimate estimate =
        sysid::EstimateNoise(noisy_systems::WithNoise(noisy_systems::Lorenz(), level, 7));
    for (int j = 0; j < 3; ++j) {
      BOOST_TEST_INFO("level " << level << ", state " << j);
      // 10002 samples: relative spread ≈ 1.25/√(N/3) ≈ 2.2%; 10% is 4.5 of them.
      BOOST_TEST(std::abs(estimate.relative[j] / level - 1.0) < 0.10, estimate.relative[j]);
    }
  }
}

BOOST_AUTO_TEST_CASE(the_corner_is_where_the_signal_meets_the_noise) {
  // The highest sine is at 3 Hz with amplitude 0.25: its periodogram peak stands far above a noise
  // floor of σ = 0.01 and nothing above 3 Hz does (the band averaging spreads the peak over
  // ±max(4 bins, 1/8) of its frequency; the Hann window's leakage falls as f⁻³).
  const sysid::NoiseEstimate estimate = sysid::EstimateNoise(Sines(0.01, 100.0, 4));
  BOOST_TEST(estimate.corner_frequency[0] >= 3.0);
  BOOST_TEST(estimate.corner_frequency[0] <= 4.5);
}

BOOST_AUTO_TEST_CASE(the_band_spectrum_splits_signal_from_noise) {
  const sysid::Trajectory data = Sines(0.05, 100.0, 5);
  const sysid::NoiseEstimate estimate = sysid::EstimateNoise(data);
  const sysid::BandSpectrum spectrum = sysid::StateSpectrum(data, 0, estimate, 100);
  BOOST_REQUIRE_EQUAL(spectrum.frequency.size(), 100);
  // Parseval: the bins sum to N·variance. The sines' variance is (1 + 0.25 + 0.0625)/2; the
  // Hann window weighs the middle of the series, which for a stationary signal changes nothing
  // but the spread of the estimate (a few %).
  const double n = static_cast<double>(data.episodes[0].num_samples());
  const double variance = (1.0 + 0.25 + 0.0625) / 2.0;
  BOOST_TEST(std::abs(spectrum.signal.sum() / (n * variance) - 1.0) < 0.05);
  // The bins cover every DFT bin but the mean.
  BOOST_TEST(std::abs(spectrum.bins.sum() / n - 1.0) < 0.01);
  // No signal above the corner.
  for (Eigen::Index b = 0; b < spectrum.frequency.size(); ++b) {
    if (spectrum.frequency[b] > estimate.corner_frequency[0]) BOOST_TEST(spectrum.signal[b] == 0.0);
  }
  // Bands of 0.5 Hz: the 1 Hz sine (power 1/2) lies on the edge of bands 1 and 2, which hold
  // nearly all of its power (Hann: 3 bins of the main lobe, all within ±0.03 Hz).
  BOOST_TEST(spectrum.signal[1] + spectrum.signal[2] > 0.9 * n * 0.5);
}

BOOST_AUTO_TEST_CASE(short_and_empty_data) {
  sysid::Trajectory empty;
  empty.state_names = {"a"};
  const sysid::NoiseEstimate none = sysid::EstimateNoise(empty);
  BOOST_TEST(none.sigma[0] == 0.0);
  BOOST_TEST(none.nyquist == 0.0);
  const Eigen::VectorXd few = sysid::EstimateNoiseLevel(Eigen::MatrixXd::Ones(5, 2));
  BOOST_TEST(few.isZero());
}

BOOST_AUTO_TEST_SUITE_END()
