#pragma once
// Sequentially thresholded least squares (STLSQ), the sparse regression of SINDy.

#include <Eigen/Core>
#include <iosfwd>
#include <string>
#include <vector>

namespace sysid {

/// The normal equations of Θ Ξ ≈ Y: G = ΘᵀΘ (F × F), B = ΘᵀY (F × n), and the diagonal of YᵀY.
/// STLSQ only ever needs these, so they are formed once (≈ N·F² multiply-adds, the dominant cost)
/// and every threshold-and-refit pass solves an F × F system at most.
struct NormalEquations {
  Eigen::MatrixXd gram;          // G = ΘᵀΘ, symmetric
  Eigen::MatrixXd moment;        // B = ΘᵀY
  Eigen::VectorXd target_power;  // diag(YᵀY): Σ y², per target column
  long num_samples = 0;          // N
  /// For noise-relative thresholds (StlsqOptions::noise_threshold), else empty. The targets are a
  /// linear map M of the measured states (M: differentiation, or the weak form's φ'-integrals),
  /// so white noise of standard deviation σ_j on state j puts σ_j·Mε on target j, and
  /// Θᵀ(target noise) has covariance σ_j²·C with C = (MᵀΘ)ᵀ(MᵀΘ) (F × F, noise_gram). The
  /// coefficients on a support S then have covariance σ_j²·G_S⁻¹C_S G_S⁻¹ (noise in Θ itself
  /// neglected: first order in σ).
  Eigen::MatrixXd noise_gram;
  Eigen::VectorXd noise_sigma;   // σ_j per target column
  /// Adds the rows of a block (θ_block: r × F, y_block: r × n) to the sums.
  void Accumulate(const Eigen::Ref<const Eigen::MatrixXd>& theta_block,
                  const Eigen::Ref<const Eigen::MatrixXd>& y_block);
  /// Starts empty sums for F terms and n targets.
  void Reset(int num_terms, int num_targets);
  /// Σ (y − Θξ)² for target column j, from the sums alone: yᵀy − 2ξᵀb + ξᵀGξ.
  double ResidualSumOfSquares(const Eigen::VectorXd& xi, int j) const;
};
/// G, B and diag(YᵀY) from whole matrices (Θ: N × F, Y: N × n).
NormalEquations FormNormalEquations(const Eigen::Ref<const Eigen::MatrixXd>& theta,
                                    const Eigen::Ref<const Eigen::MatrixXd>& y);

/// Options of STLSQ (Brunton, Proctor & Kutz, PNAS 113:3932, 2016), as the paper uses it through
/// PySINDy: ridge regression, zero every coefficient below the threshold, refit on the survivors,
/// repeat until the support is unchanged.
struct StlsqOptions {
  /// Coefficients with |ξ| below this are set to 0 (units of ξ; the paper uses 0.0009). With
  /// normalize_columns it is dimensionless instead: a term is cut when its share of the target,
  /// |ξ_j|·‖Θ_j‖/‖y‖, is below it (0.01: terms contributing under 1% of the target's norm). ≥ 0.
  double threshold = 0.1;
  /// Ridge weight α in  min ‖Θξ − y‖² + α‖ξ‖² (PySINDy's default 0.05); ≥ 0.
  double alpha = 0.05;
  /// Maximum threshold-and-refit passes; the support usually settles in < 10. ≥ 1.
  int max_iterations = 20;
  /// Regularise the coefficients of unit-norm columns Θ_j/‖Θ_j‖ (then rescale) and threshold each
  /// term's share of the target (see threshold), so that terms and targets of any scale compete
  /// equally.
  bool normalize_columns = false;
  /// After the support settles, refit it by plain least squares (α = 0) so that the ridge does
  /// not bias the surviving coefficients (PySINDy's `unbias`).
  bool unbias = true;
  /// A library whose normalised Gram matrix has λ_min/λ_max below this is reported as
  /// rank-deficient (κ(Θ) above 1/√tolerance); (0, 1).
  double rank_tolerance = 1e-12;
  /// Noise-relative threshold Z (0: off). A term is also cut when its coefficient lies within Z
  /// standard errors of zero, the standard errors computed on the current support from the noise
  /// level of the data (NormalEquations::noise_gram and noise_sigma, which must then be set):
  /// Z = 3 keeps what the measurement noise alone would produce less than 0.3% of the time.
  /// Applied together with `threshold` (set that to 0 to threshold by noise alone). ≥ 0.
  double noise_threshold = 0.0;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

enum class StlsqStatus {
  kConverged,      // the support stopped changing
  kMaxIterations,  // max_iterations passes without a stable support
  kRankDeficient,  // the library is (numerically) rank-deficient on this data; see collinear
};
const char* ToString(StlsqStatus status);
std::ostream& operator<<(std::ostream& os, StlsqStatus status);

/// A near-linear dependence among library columns: Σ_j weights[j]·Θ_j/‖Θ_j‖ ≈ 0.
struct Collinearity {
  std::vector<int> terms;        // indices of the terms involved (|weight| ≥ 0.05 of the largest)
  std::vector<double> weights;   // their weights in the null vector
  double relative_eigenvalue;    // λ/λ_max of the normalised Gram matrix
};

/// The conditioning of the library on the data.
struct Conditioning {
  int rank = 0;                   // numerical rank (eigenvalues above rank_tolerance·λ_max)
  double condition_number = 0.0;  // κ(Θ/‖Θ‖) = sqrt(λ_max/λ_min) of the normalised Gram matrix
  std::vector<int> zero_columns;  // terms that are identically 0 on the data
  std::vector<Collinearity> collinear;
};
/// Eigen-analysis of the normalised Gram matrix D⁻¹GD⁻¹ (D = diag(√G_jj)). Cost O(F³).
Conditioning AnalyseConditioning(const Eigen::MatrixXd& gram, double rank_tolerance = 1e-12);
/// "terms 1 and c are collinear (1·1 − 1·c ≈ 0)"-style text, with the given term names.
std::string DescribeCollinearity(const Conditioning& conditioning,
                                 const std::vector<std::string>& term_names);

struct StlsqResult {
  Eigen::MatrixXd coefficients;  // Ξ: F × n
  StlsqStatus status = StlsqStatus::kMaxIterations;
  int iterations = 0;            // passes of the slowest target column
  Conditioning conditioning;
  /// Σ (y − Θξ)² per target column, from the normal equations.
  Eigen::VectorXd residual_sum_of_squares;
};

/// STLSQ from the normal equations. With a rank-deficient library the status is kRankDeficient
/// and the coefficients are still computed when α > 0 (ridge keeps the systems solvable), so a
/// caller can report and decide. Throws std::invalid_argument on invalid options or sizes.
StlsqResult FitStlsq(const NormalEquations& normal, const StlsqOptions& options = {});
/// Convenience: forms the normal equations of Θ (N × F) and Y (N × n), then fits.
StlsqResult FitStlsq(const Eigen::MatrixXd& theta, const Eigen::MatrixXd& y,
                     const StlsqOptions& options = {});

/// Least squares (ridge α) restricted to the terms in `support` (F-vector of 0/1), from the normal
/// equations; coefficients outside the support are 0. Used by STLSQ and by later refits.
Eigen::VectorXd SolveOnSupport(const NormalEquations& normal, int target,
                               const std::vector<char>& support, double alpha);

}  // namespace sysid
