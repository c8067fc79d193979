#pragma once
// How noisy is a recording? An estimate of the measurement-noise level of each state from the
// samples alone, and of the frequency where the signal sinks into that noise. The automatic
// differentiator (`--derivative auto`) and the weak form's test functions (`--weak`) are chosen
// from these.

#include <Eigen/Core>
#include <string>

#include "sysid/trajectory.hpp"

namespace sysid {

/// The noise model: x_measured(t_i) = x(t_i) + ε_i with ε white, zero-mean, of standard deviation σ
/// per state, and x smooth on the sampling scale.
struct NoiseEstimate {
  /// σ of each state [units of the state]: the k-th difference Δᵏx_i = Σ_j (−1)^(k−j) C(k,j) x_{i+j}
  /// (k = kDifferenceOrder) nearly annihilates a smooth signal (it is hᵏ x⁽ᵏ⁾, h the step) and
  /// leaves white noise with variance C(2k,k)·σ². So σ = median|Δᵏx| / (0.6745·√C(2k,k)): the
  /// median makes the estimate robust to the few large differences of a kink or a jump in the
  /// signal, 0.6745 being the median of |N(0,1)|. Pooled over every episode with > k samples.
  Eigen::VectorXd sigma;
  /// Standard deviation of each state over all samples (the signal's scale) [units of the state].
  Eigen::VectorXd signal_std;
  /// σ / signal_std per state (0 for a constant state): the noise level as a fraction.
  Eigen::VectorXd relative;
  /// Per state, the highest frequency whose (Hann-windowed, band-averaged) periodogram power is
  /// above kCornerFactor times the white-noise floor σ²·Σw² [Hz]; the Nyquist frequency when the
  /// signal stays above the floor everywhere (clean data). The median over the episodes with at
  /// least kMinSpectrumSamples samples; the sampling is taken to be uniform at the median step.
  /// Empty when the estimate was made without spectra (EstimateNoise's `spectra = false`).
  Eigen::VectorXd corner_frequency;
  /// Median sampling step [s] and the Nyquist frequency 1/(2·step) [Hz].
  double step = 0.0;
  double nyquist = 0.0;
  /// "x: 1.02% (sigma 0.081), corner 6.3 Hz; y: ..." for reports (without the corners when they
  /// were not estimated).
  std::string Describe(const std::vector<std::string>& state_names) const;
};

inline constexpr int kDifferenceOrder = 6;
/// Power above the noise floor (×) that marks the signal band: a factor of 4 lies above the
/// spread of a periodogram that is band-averaged over ≥ 8 bins (its relative std is ≤ 1/√8).
inline constexpr double kCornerFactor = 4.0;
inline constexpr long kMinSpectrumSamples = 32;

/// The spectrum of one state split into signal and noise, in equal-width frequency bands from 0 to
/// the Nyquist frequency. Per DFT bin, a periodogram normalised by the Hann window's power Σw²:
/// white noise then contributes σ² per bin, and the bins of a series of N samples sum to about
/// N·variance. Averaged over the episodes of ≥ kMinSpectrumSamples samples (each taken as uniform
/// at the median step), weighted by their length.
struct BandSpectrum {
  Eigen::VectorXd frequency;  // band centres [Hz]
  /// The signal's power: Σ P − bins·σ² over the band's bins; 0 above the state's corner frequency
  /// and where that does not stand 3 standard deviations of the noise sum (σ²·√(2·bins)) above
  /// the noise.
  Eigen::VectorXd signal;
  Eigen::VectorXd bins;       // DFT bins in the band (their noise power is bins·σ²)
  double sigma = 0.0;         // σ of the noise
};
/// One state's spectrum in `bands` bands (≥ 1); empty vectors when no episode is long enough.
BandSpectrum StateSpectrum(const Trajectory& trajectory, int state, const NoiseEstimate& noise,
                           int bands = 256);

/// The noise level of each column of y (N × c), from one uniformly sampled segment (no spectrum).
/// Columns of fewer than kDifferenceOrder + 1 samples get σ = 0.
Eigen::VectorXd EstimateNoiseLevel(const Eigen::MatrixXd& y);

/// The estimate for the states of a trajectory (all episodes). A trajectory without samples gives
/// zeros. `spectra = false` skips the corner frequencies (one FFT per state and episode, most of
/// the cost: a strong fit needs only the levels).
NoiseEstimate EstimateNoise(const Trajectory& trajectory, bool spectra = true);

}  // namespace sysid
