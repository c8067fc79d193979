#pragma once
// Best-subset selection with an information criterion: a sparse regression that only ever solves
// well-conditioned least-squares problems, for libraries that are rank-deficient or
// ill-conditioned on the few samples of a short rollout (where STLSQ's ridge solution of the
// whole library is not unique).

#include <Eigen/Core>
#include <string_view>
#include <vector>

namespace sysid {

/// For each target column y_j, every support S of 1..max_terms library columns is fitted by
/// least squares (Householder QR on the unit-norm columns Θ_S/‖Θ_S‖, residual computed from the
/// data, not from the normal equations, so that residuals near machine precision are resolved);
/// supports whose columns are numerically dependent are skipped. The support that minimises
/// the Bayesian information criterion (Schwarz, Ann. Stat. 6:461, 1978)
///   BIC(S) = N · ln(max(RSS_S, floor) / N) + |S| · ln N,   floor = (relative_floor · ‖y_j‖)²
/// is kept (ties go to the smaller support, then the smaller RSS). Then, as in STLSQ, every
/// coefficient with |ξ| < threshold is zeroed and the rest refitted until the support settles.
/// With criterion kAicc the corrected Akaike criterion (Hurvich and Tsai, Biometrika 76:297,
/// 1989) replaces the BIC:
///   AICc(S) = N · ln(max(RSS_S, floor) / N) + 2|S| + 2|S|(|S| + 1) / (N − |S| − 1).
/// Cost: Σ_{k ≤ max_terms} C(F, k) QR factorisations of N × k matrices per target.
enum class SubsetCriterion { kBic, kAicc };
const char* ToString(SubsetCriterion criterion);  // "bic", "aicc"
/// "bic" or "aicc"; throws std::invalid_argument "--criterion 'x': expected bic or aicc".
SubsetCriterion ParseSubsetCriterion(std::string_view text);

struct SubsetSelectionOptions {
  /// The largest support tried per target column; 1 ≤ max_terms ≤ 8 (C(F, 8) grows fast).
  int max_terms = 5;
  /// The final threshold on |ξ| (units of ξ); the paper's STLSQ threshold 0.0009. ≥ 0.
  double threshold = 0.0009;
  /// Supports whose unit-norm columns have a pivoted-QR diagonal ratio below this are treated as
  /// rank-deficient and skipped (κ above about 1/rank_tolerance); (0, 1).
  double rank_tolerance = 1e-10;
  /// The RSS floor relative to ‖y‖² is relative_floor²: residuals below it are round-off, and
  /// terms that only fit round-off must not win the criterion. Double round-off of the data is
  /// ~1e-16 relative; 1e-13 leaves room for the accumulation in Θ. (0, 1).
  double relative_floor = 1e-13;
  /// The information criterion that ranks the supports.
  SubsetCriterion criterion = SubsetCriterion::kBic;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

struct SubsetSelectionResult {
  Eigen::MatrixXd coefficients;             // Ξ: F × n
  Eigen::VectorXd criterion;                // the BIC of the chosen support, per target
  Eigen::VectorXd residual_sum_of_squares;  // RSS of the final coefficients, per target
  long supports_evaluated = 0;              // over all targets
  long supports_skipped = 0;                // rank-deficient supports, over all targets
};

/// Θ is N × F, y is N × n. Throws std::invalid_argument for invalid options, mismatched rows,
/// N ≤ max_terms (N ≤ max_terms + 1 for AICc: the criterion needs more samples than terms), or a
/// non-finite entry.
SubsetSelectionResult SelectBestSubsets(const Eigen::MatrixXd& theta, const Eigen::MatrixXd& y,
                                        const SubsetSelectionOptions& options = {});

}  // namespace sysid
