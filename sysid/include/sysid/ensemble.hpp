#pragma once
// Ensemble SINDy: bagging over samples (and optionally over library terms) to measure how sure
// the sparse fit is of each term (Fasel, Kutz, Brunton & Brunton, "Ensemble-SINDy", Proc. R. Soc.
// A 478:20210904, 2022).
//
// Each member draws round(sample_fraction · N) regression rows with replacement (a bootstrap
// sample; counts c_i), and, when term_fraction < 1, a random subset of round(term_fraction · F)
// library terms without replacement, then runs STLSQ on that sample. The weighted normal equations
// G = Θᵀ diag(c) Θ and B = Θᵀ diag(c) Y come from Θ evaluated once, so a member costs O(N·F²)
// multiply-adds and no re-evaluation of the library.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "sysid/fit.hpp"

namespace sysid {

struct EnsembleOptions {
  /// Members of the ensemble. ≥ 2. Default 20.
  int num_models = 20;
  /// Bootstrap sample size as a fraction of the N regression rows (drawn with replacement);
  /// (0, 1]. Default 1 (the classical bootstrap).
  double sample_fraction = 1.0;
  /// Fraction of the library's terms offered to each member (without replacement); (0, 1].
  /// 1 disables library bagging.
  double term_fraction = 1.0;
  /// The ensemble model keeps a coefficient when its inclusion probability is ≥ this; [0, 1].
  double inclusion_threshold = 0.5;
  /// Seed of the std::mt19937_64 that draws every sample; same seed, same result.
  std::uint64_t seed = 0;
  /// Throws std::invalid_argument naming the first field that is out of range.
  void Validate() const;
};

struct EnsembleResult {
  /// The members' models (num_models of them), in draw order.
  std::vector<SparseModel> members;
  /// Per term (row) and state (column), F × n:
  ///   inclusion: the fraction of the members offered the term whose coefficient is non-zero
  ///   mean, std: mean and (sample, divisor K − 1) standard deviation of the coefficient over all
  ///              members (0 where a member left the term out)
  ///   median:    over the members offered the term
  Eigen::MatrixXd inclusion;
  Eigen::MatrixXd mean;
  Eigen::MatrixXd std;
  Eigen::MatrixXd median;
  /// The ensemble's model: the median coefficient where inclusion ≥ inclusion_threshold, else 0
  /// (E-SINDy's "bragging" with an inclusion threshold).
  SparseModel model;
  /// The STLSQ fit on all the data (its conditioning checks are the ensemble's too).
  FitResult full;
  long num_samples = 0;  // N regression rows
};

/// Fits the ensemble. Throws as FitModel does (rank-deficient library on the whole data unless
/// allowed, non-finite terms, short episodes) and std::invalid_argument for invalid options. The
/// members' STLSQ status is not checked: a bootstrap sample keeps ≈ 63% of the distinct rows, so
/// it loses rank only on data that is nearly degenerate already, and the ridge α keeps it solvable.
/// Cost: one library evaluation (N × F), then O(N·F² + F³) per member.
EnsembleResult FitEnsemble(const Trajectory& trajectory, const Library& library,
                           const FitOptions& fit_options, const EnsembleOptions& options,
                           const std::vector<Eigen::MatrixXd>* derivatives = nullptr);

/// The members' right-hand sides at each row (X: N × n states, U: N × m controls): their mean
/// and sample standard deviation, both N × n. Throws std::invalid_argument on mismatched sizes.
struct EnsemblePrediction {
  Eigen::MatrixXd mean;
  Eigen::MatrixXd std;
};
EnsemblePrediction PredictEnsemble(const EnsembleResult& ensemble, const Eigen::MatrixXd& x,
                                   const Eigen::MatrixXd& u);

}  // namespace sysid
