#pragma once
// The whole fit as `sindy fit`, Python's `sindy.fit` and C++ users run it: compose the library
// from specs and extra terms, fit (STLSQ or best subset), optionally bag an ensemble and refine
// the coefficients by multi-step prediction error, and record what was done (metadata with typed
// provenance) on the model that comes out.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "sysid/csv.hpp"
#include "sysid/ensemble.hpp"
#include "sysid/fit.hpp"
#include "sysid/provenance.hpp"
#include "sysid/refine.hpp"

namespace sysid {

struct FitPipelineOptions {
  /// The fit itself: continuous or discrete, differentiator, STLSQ or best subset.
  FitOptions fit;
  /// Library specs (LibraryFromSpec grammar, e.g. "poly:2", "trig:1:theta"), concatenated in
  /// order, then `terms` (expressions). Both empty: "poly:2".
  std::vector<std::string> libraries;
  std::vector<std::string> terms;
  /// Terms removed from the composed library (CLI `--exclude TERM`, e.g. one that diagnose found
  /// spurious): each must print as a term of it. An identity's rate term cannot be excluded.
  std::vector<std::string> exclude_terms;
  /// Bagging: 0 for none, else ensemble.num_models is used (≥ 2). STLSQ only.
  bool use_ensemble = false;
  EnsembleOptions ensemble;
  /// Refinement of the non-zero coefficients by multi-step prediction error (Ceres).
  bool refine = false;
  RefineOptions refinement;
  /// Throws std::invalid_argument naming the option at fault (also for an ensemble with best
  /// subset selection, which bags nothing).
  void Validate() const;
};

struct FitPipelineResult {
  /// The composed library.
  Library library;
  /// The fit on all the data (STLSQ or best subset): coefficients, R², conditioning, warnings.
  FitResult fit;
  std::optional<EnsembleResult> ensemble;
  std::optional<RefineResult> refined;
  /// The model that comes out: the fit's, or the ensemble's median, then refined. Its metadata
  /// (SparseModel::metadata_json) holds "provenance", "fit" (condition number, rank, iterations,
  /// status, R² per state), "warnings", and "ensemble" / "refine" / "stlsq_coefficients" when
  /// used: the keys docs/CLI.md lists for model files.
  SparseModel model;
  /// The fit's warnings and those of the refinement.
  std::vector<std::string> warnings;
  long num_episodes = 0;
};

/// Runs the pipeline on `trajectory`. `derivatives` (one N_e × n matrix per episode) replace the
/// numerical differentiation of a continuous fit. `provenance` is completed (samples, episodes,
/// library, fit settings) and stored on the model. Throws std::invalid_argument for invalid
/// options or library specs, std::runtime_error when the fit is impossible (rank-deficient
/// library with STLSQ, too short episodes, a refinement with nothing to refine or diverging on
/// the data).
FitPipelineResult RunFitPipeline(const Trajectory& trajectory, const FitPipelineOptions& options,
                                 Provenance provenance = {},
                                 const std::vector<Eigen::MatrixXd>* derivatives = nullptr);

/// The pipeline's refinement step on its own (Python's Model.refine): refines the non-zero
/// coefficients of `model` on `data` and returns the result whose model carries `model`'s
/// metadata plus "refine" (the report), "stlsq_coefficients" (the coefficients before, unless
/// recorded already) and, when Ceres stopped without converging, a warning. Throws
/// std::runtime_error "refine: ..." for a model with nothing to refine or one that diverges on
/// the data from the start.
RefineResult RefineRecordedModel(const SparseModel& model, const Trajectory& data,
                                 const RefineOptions& options);

/// Adds the derived columns to `table` (AddDerivedColumn for each, skipping those whose name is a
/// column already): repeats on new data what the fit did (Provenance::derived_columns). Throws
/// std::runtime_error for a source column that is missing or a derivative spec that is invalid.
void AddDerivedColumns(Table& table, const std::vector<DerivedColumn>& columns,
                       const TrajectoryColumns& layout);

}  // namespace sysid
