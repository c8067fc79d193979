#include "sysid/pipeline.hpp"

#include <algorithm>

#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace sysid {

namespace {

using nlohmann::json;

json CoefficientRows(const SparseModel& model) {
  json rows = json::array();
  for (int k = 0; k < model.state_dim(); ++k) {
    json row = json::array();
    for (int j = 0; j < model.library().size(); ++j) row.push_back(model.coefficients()(j, k));
    rows.push_back(row);
  }
  return rows;
}

json FitMetrics(const FitResult& fit) {
  json metrics = {{"condition_number", fit.stlsq.conditioning.condition_number},
                  {"rank", fit.stlsq.conditioning.rank},
                  {"iterations", fit.stlsq.iterations},
                  {"status", ToString(fit.stlsq.status)}};
  for (int k = 0; k < fit.model.state_dim(); ++k) {
    metrics["r_squared"][fit.model.state_names()[k]] = fit.r_squared[k];
  }
  if (!std::isfinite(fit.stlsq.conditioning.condition_number)) metrics["condition_number"] = nullptr;
  for (int k = 0; k < fit.model.state_dim(); ++k) {
    const std::string& name = fit.model.state_names()[k];
    metrics["noise"][name] = {{"sigma", fit.noise.sigma[k]}, {"relative", fit.noise.relative[k]}};
    if (k < fit.noise.corner_frequency.size()) {
      metrics["noise"][name]["corner_frequency"] = fit.noise.corner_frequency[k];
    }
  }
  if (fit.switching.surfaces > 0) {
    metrics["switching_rows"] = {{"functions", fit.switching.functions},
                                 {"left_out", fit.switching.dropped}};
    if (!fit.switching.note.empty()) metrics["switching_rows"]["note"] = fit.switching.note;
  }
  if (fit.model.time() == TimeKind::kContinuous && !fit.weak) {
    metrics["derivative"] = {{"used", fit.derivative.options.method ==
                                              DerivativeOptions::Method::kAuto
                                          ? "given"
                                          : ToString(fit.derivative.options)},
                             {"reason", fit.derivative.reason}};
  }
  if (fit.weak) {
    json per_episode = json::array();
    for (long k : fit.weak->test_functions) per_episode.push_back(k);
    metrics["weak"] = {{"radius", fit.weak->radius},
                       {"radius_reason", fit.weak->radius_reason},
                       {"test_functions", per_episode},
                       {"skipped_episodes", fit.weak->skipped_episodes}};
  }
  return metrics;
}

json EnsembleReport(const EnsembleResult& ensemble, const EnsembleOptions& options,
                    const Library& library) {
  json terms = json::array();
  const SparseModel& model = ensemble.model;
  for (int k = 0; k < model.state_dim(); ++k) {
    for (int j = 0; j < library.size(); ++j) {
      terms.push_back({{"state", model.state_names()[k]},
                       {"term", library.names()[j]},
                       {"inclusion", ensemble.inclusion(j, k)},
                       {"mean", ensemble.mean(j, k)},
                       {"std", ensemble.std(j, k)},
                       {"median", ensemble.median(j, k)}});
    }
  }
  return {{"models", options.num_models},
          {"seed", options.seed},
          {"sample_fraction", options.sample_fraction},
          {"term_fraction", options.term_fraction},
          {"inclusion_threshold", options.inclusion_threshold},
          {"aggregate", "median"},
          {"terms", terms}};
}

json RefineReport(const RefineResult& refined, const RefineOptions& options,
                  const SparseModel& initial) {
  return {{"initial_cost", refined.initial_cost},
          {"final_cost", refined.final_cost},
          {"iterations", refined.iterations},
          {"converged", refined.converged},
          {"termination", refined.termination},
          {"parameters", refined.num_parameters},
          {"segments", refined.num_segments},
          {"segment_length", options.segment_length},
          {"loss", ToString(options.loss)},
          {"loss_scale", options.loss_scale},
          {"substeps", options.substeps},
          {"control_hold", integrators::ToString(options.control_hold)},
          {"initial_coefficients", CoefficientRows(initial)}};
}

RefineResult RefineChecked(const SparseModel& model, const Trajectory& data,
                           const RefineOptions& options) {
  if (model.num_nonzero() == 0) {
    throw std::runtime_error("refine: the fitted model has no non-zero coefficient to refine");
  }
  RefineResult refined = RefineModel(model, data, options);
  if (!std::isfinite(refined.initial_cost)) {
    throw std::runtime_error("refine: " + refined.termination +
                             "; the fitted model diverges on the data (try a shorter "
                             "refinement segment)");
  }
  return refined;
}

std::string NotConverged(const RefineResult& refined) {
  return "refinement stopped without converging: " + refined.termination;
}

}  // namespace

RefineResult RefineRecordedModel(const SparseModel& model, const Trajectory& data,
                                 const RefineOptions& options) {
  RefineResult refined = RefineChecked(model, data, options);
  json metadata = json::parse(model.metadata_json());
  metadata["refine"] = RefineReport(refined, options, model);
  if (!metadata.contains("stlsq_coefficients")) {
    metadata["stlsq_coefficients"] = CoefficientRows(model);
  }
  if (!refined.converged) {
    if (!metadata.contains("warnings") || !metadata["warnings"].is_array()) {
      metadata["warnings"] = json::array();
    }
    metadata["warnings"].push_back(NotConverged(refined));
  }
  refined.model.SetMetadataJson(metadata.dump());
  return refined;
}

void FitPipelineOptions::Validate() const {
  fit.Validate();
  if (use_ensemble) {
    if (fit.method == FitMethod::kBestSubset) {
      throw std::invalid_argument(
          "an ensemble bags STLSQ fits; it cannot be combined with best-subset selection");
    }
    ensemble.Validate();
  }
  if (refine) refinement.Validate();
}

FitPipelineResult RunFitPipeline(const Trajectory& trajectory, const FitPipelineOptions& options,
                                 Provenance provenance,
                                 const std::vector<Eigen::MatrixXd>* derivatives) {
  options.Validate();
  std::vector<std::string> specs = options.libraries;
  if (specs.empty() && options.terms.empty()) specs.push_back("poly:2");
  Library library;
  for (const std::string& spec : specs) {
    library = library.Concatenate(
        LibraryFromSpec(spec, trajectory.state_names, trajectory.control_names));
  }
  if (!options.terms.empty()) {
    try {
      library = library.Concatenate(Library::FromStrings(options.terms));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("term: ") + e.what());
    }
  }

  if (!options.exclude_terms.empty()) {
    std::vector<std::string> kept;
    for (const std::string& name : library.names()) kept.push_back(name);
    for (const std::string& text : options.exclude_terms) {
      const int index = library.IndexOf(text);
      if (index < 0) {
        throw std::invalid_argument("--exclude '" + text + "': not a term of the library (" +
                                    std::to_string(library.size()) + " terms: " +
                                    [&] {
                                      std::string list;
                                      for (const std::string& n : library.names()) {
                                        list += (list.empty() ? "" : ", ") + n;
                                      }
                                      return list;
                                    }() +
                                    ")");
      }
      kept.erase(std::remove(kept.begin(), kept.end(), library.names()[index]), kept.end());
    }
    if (kept.empty()) throw std::invalid_argument("--exclude: no term of the library is left");
    library = Library::FromStrings(kept);
  }
  // Identities by construction (`--derive v=d(x)` makes x' = v): kept exact, their rate terms
  // added to the library when it lacks them.
  FitOptions fit_options = options.fit;
  RefineOptions refinement = options.refinement;
  if (fit_options.time == TimeKind::kContinuous) {
    for (const Identity& identity :
         IdentitiesFrom(provenance.derived_columns, trajectory.state_names)) {
      const bool known = std::any_of(
          fit_options.identities.begin(), fit_options.identities.end(),
          [&](const Identity& other) { return other.state == identity.state; });
      if (!known) fit_options.identities.push_back(identity);
    }
    for (const Identity& identity : fit_options.identities) {
      for (const std::string& text : options.exclude_terms) {
        if (Library::FromStrings({text}).names().front() == identity.rate) {
          throw std::invalid_argument("--exclude '" + text + "': the identity " + identity.state +
                                      "' = " + identity.rate + " needs this term");
        }
      }
      if (library.IndexOf(identity.rate) < 0) {
        library = library.Concatenate(Library::FromStrings({identity.rate}));
      }
      refinement.fixed_states.push_back(identity.state);
    }
  } else {
    fit_options.identities.clear();
  }

  std::optional<EnsembleResult> ensemble;
  if (options.use_ensemble) {
    ensemble = FitEnsemble(trajectory, library, fit_options, options.ensemble, derivatives);
  }
  FitResult fit = ensemble ? ensemble->full
                           : FitModel(trajectory, library, fit_options, derivatives);
  SparseModel initial = ensemble ? ensemble->model : fit.model;
  std::optional<RefineResult> refined;
  std::vector<std::string> warnings = fit.warnings;
  if (options.refine) {
    refined = RefineChecked(initial, trajectory, refinement);
    if (!refined->converged) warnings.push_back(NotConverged(*refined));
  }

  const bool discrete = options.fit.time == TimeKind::kDiscrete;
  provenance.samples = fit.num_samples;
  provenance.episodes = static_cast<long>(trajectory.episodes.size());
  provenance.library = specs;
  provenance.extra_terms = options.terms;
  provenance.excluded_terms = options.exclude_terms;
  provenance.threshold = options.fit.method == FitMethod::kBestSubset
                             ? options.fit.subset.threshold
                             : options.fit.stlsq.threshold;
  provenance.method = ToString(options.fit.method);
  provenance.max_terms = options.fit.subset.max_terms;
  provenance.criterion = ToString(options.fit.subset.criterion);
  provenance.alpha = options.fit.stlsq.alpha;
  provenance.normalize_columns = options.fit.stlsq.normalize_columns;
  provenance.unbias = options.fit.stlsq.unbias;
  provenance.derivative = discrete ? "none" : ToString(options.fit.derivative);
  if (!discrete) provenance.formulation = options.fit.weak ? "weak" : "strong";
  if (fit.weak) {
    const WeakFormOptions& w = options.fit.weak_form;
    provenance.weak = Provenance::Weak{w.degree,          fit.weak->radius,
                                       w.radius,          w.per_episode,
                                       w.corner_response, integrators::ToString(w.hold)};
  }

  json metadata = {{"provenance", json::parse(ProvenanceJson(provenance))},
                   {"fit", FitMetrics(fit)},
                   {"warnings", warnings}};
  if (ensemble) metadata["ensemble"] = EnsembleReport(*ensemble, options.ensemble, library);
  if (refined) metadata["refine"] = RefineReport(*refined, options.refinement, initial);
  if (ensemble || refined) metadata["stlsq_coefficients"] = CoefficientRows(fit.model);

  SparseModel model = refined ? refined->model : initial;
  model.SetMetadataJson(metadata.dump());
  return FitPipelineResult{std::move(library), std::move(fit),   std::move(ensemble),
                           std::move(refined), std::move(model), std::move(warnings),
                           static_cast<long>(trajectory.episodes.size())};
}

void AddDerivedColumns(Table& table, const std::vector<DerivedColumn>& columns,
                       const TrajectoryColumns& layout) {
  for (const DerivedColumn& d : columns) {
    if (table.ColumnIndex(d.name) >= 0) continue;
    DerivativeOptions derivative;
    try {
      derivative = ParseDerivativeSpec(d.derivative);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error("derived column '" + d.name + "': derivative '" + d.derivative +
                               "': " + e.what());
    }
    AddDerivedColumn(table, d.name, d.source, layout, derivative);
  }
}

}  // namespace sysid
