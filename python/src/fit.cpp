// sindy._core.fit and sindy._core.refine: the fit of `sindy fit` (sysid::RunFitPipeline and
// sysid::RefineRecordedModel with the same options and defaults) on arrays from Python, and the
// metadata a model file of `sindy fit -o` records (docs/CLI.md, "Model files"), so that a model
// saved from Python reads like one the tool wrote.

#include "sysid/fit.hpp"
#include "sysid/noise.hpp"
#include "sysid/pipeline.hpp"

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>

#include "common.hpp"
#include "sysid/csv.hpp"
#include "sysid/ensemble.hpp"
#include "sysid/refine.hpp"

namespace sindy_python {

namespace {

using nlohmann::json;

// "none", "huber:S" or "cauchy:S" with S > 0 (in state standard deviations).
void ParseLoss(const std::string& text, sysid::RefineOptions& options) {
  try {
    sysid::ParseRefineLoss(text, options);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("refine_loss ") + e.what());
  }
}

sysid::RefineOptions MakeRefineOptions(int segment, const std::string& loss, int iterations,
                                       const std::string& hold) {
  sysid::RefineOptions options;
  options.segment_length = segment;
  options.max_iterations = iterations;
  ParseLoss(loss, options);
  options.control_hold = ParseHold(hold, "refine_hold");
  options.Validate();
  return options;
}

// One row per state, one entry per term: the coefficient layout of a model file.
// prefix0, prefix1, ...: PySINDy's default variable names (x0, x1, ... and u0, ...).
std::vector<std::string> NumberedNames(const std::string& prefix, long count) {
  std::vector<std::string> names;
  for (long i = 0; i < count; ++i) {
    std::string name = prefix;
    name += std::to_string(i);
    names.push_back(std::move(name));
  }
  return names;
}

std::vector<Eigen::MatrixXd> ReadDerivatives(const py::handle& x_dot, const EpisodeArrays& data) {
  std::vector<Eigen::MatrixXd> out;
  std::vector<py::handle> items;
  if (py::isinstance<py::list>(x_dot) || py::isinstance<py::tuple>(x_dot)) {
    for (py::handle item : x_dot) items.push_back(item);
  } else {
    items.push_back(x_dot);
  }
  if (items.size() != data.x.size()) {
    throw std::invalid_argument("x_dot: " + std::to_string(items.size()) + " arrays for " +
                                std::to_string(data.x.size()) + " episode(s) of x");
  }
  for (std::size_t e = 0; e < items.size(); ++e) {
    const std::string name =
        items.size() > 1 ? "x_dot (episode " + std::to_string(e) + ")" : std::string("x_dot");
    Eigen::MatrixXd d = ToMatrix(items[e], name, OneD::kColumn, data.x[e].cols());
    if (d.rows() != data.x[e].rows()) {
      throw std::invalid_argument(name + ": has " + std::to_string(d.rows()) + " rows, x has " +
                                  std::to_string(data.x[e].rows()));
    }
    out.push_back(std::move(d));
  }
  return out;
}

py::tuple Fit(py::handle xs, py::handle ts, py::handle us, py::handle x_dot,
              std::vector<std::string> state_names, std::vector<std::string> control_names,
              std::vector<std::string> libraries, std::vector<std::string> terms, double threshold,
              double alpha, int max_iterations, bool normalize, bool unbias,
              const std::string& method, int max_terms, const std::string& criterion,
              double rank_tolerance, bool discrete, const std::string& derivative,
              bool allow_rank_deficient, int ensemble_models, std::uint64_t ensemble_seed,
              bool refine, int refine_segment, const std::string& refine_loss,
              int refine_iterations, const std::string& refine_hold, double threshold_noise,
              bool weak, double weak_radius, int weak_degree, int weak_count,
              double weak_response, const std::string& weak_hold,
              std::vector<std::string> exclude, bool keep_switching_rows) {
  // Options first, as `sindy fit` checks them, before any data is read.
  sysid::FitOptions options;
  options.stlsq.noise_threshold = threshold_noise;
  options.weak = weak;
  options.weak_form.radius = weak_radius;
  options.weak_form.degree = weak_degree;
  options.weak_form.per_episode = weak_count;
  options.weak_form.corner_response = weak_response;
  try {
    options.weak_form.hold = integrators::ParseControlHold(weak_hold);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("weak_hold ") + e.what());
  }
  options.time = discrete ? sysid::TimeKind::kDiscrete : sysid::TimeKind::kContinuous;
  options.stlsq.threshold = threshold;
  options.stlsq.alpha = alpha;
  options.stlsq.max_iterations = max_iterations;
  options.stlsq.normalize_columns = normalize;
  options.stlsq.unbias = unbias;
  options.allow_rank_deficient = allow_rank_deficient;
  options.method = sysid::ParseFitMethod(method);
  options.subset.max_terms = max_terms;
  options.subset.threshold = threshold;
  options.subset.rank_tolerance = rank_tolerance;
  try {
    options.subset.criterion = sysid::ParseSubsetCriterion(criterion);
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();  // "--criterion 'x': ..." in the tool's words
    throw std::invalid_argument(what.substr(what.rfind("--", 0) == 0 ? 2 : 0));
  }
  if (options.method == sysid::FitMethod::kBestSubset && ensemble_models != 0) {
    throw std::invalid_argument(
        "ensemble bags STLSQ fits; it cannot be combined with method='best-subset'");
  }
  options.derivative = sysid::ParseDerivativeSpec(derivative);
  options.Validate();
  sysid::EnsembleOptions ensemble_options;
  ensemble_options.num_models = ensemble_models;
  ensemble_options.seed = ensemble_seed;
  if (ensemble_models != 0) ensemble_options.Validate();
  const sysid::RefineOptions refine_options =
      MakeRefineOptions(refine_segment, refine_loss, refine_iterations, refine_hold);

  EpisodeArrays arrays = ReadEpisodes(xs, ts, us, -1, -1, "x");
  const long n = arrays.x.front().cols();
  const long m = arrays.u.front().cols();
  if (state_names.empty()) state_names = NumberedNames("x", n);
  if (control_names.empty()) control_names = NumberedNames("u", m);
  std::vector<Eigen::MatrixXd> supplied;
  if (!x_dot.is_none()) {
    if (discrete) throw std::invalid_argument("x_dot: a discrete fit needs no derivatives");
    supplied = ReadDerivatives(x_dot, arrays);
  }
  const sysid::Trajectory trajectory =
      MakeTrajectory(std::move(arrays), state_names, control_names, "x");

  // The pipeline of `sindy fit`: library specs then extra terms (poly:2 when neither is given),
  // the fit, the ensemble, the refinement and the metadata of `sindy fit -o`, with the data
  // described as Python arrays.
  sysid::FitPipelineOptions pipeline;
  pipeline.fit = options;
  pipeline.libraries = libraries;
  pipeline.terms = terms;
  pipeline.exclude_terms = exclude;
  pipeline.fit.exclude_switching_rows = !keep_switching_rows;
  pipeline.use_ensemble = ensemble_models != 0;
  pipeline.ensemble = ensemble_options;
  pipeline.refine = refine;
  pipeline.refinement = refine_options;
  sysid::Provenance provenance;
  provenance.command = "sindy.fit (Python)";
  provenance.data = "numpy arrays";
  provenance.time_column = "t";
  const std::vector<Eigen::MatrixXd>* derivatives = supplied.empty() ? nullptr : &supplied;
  std::optional<sysid::FitPipelineResult> result;
  {
    py::gil_scoped_release release;
    try {
      result = sysid::RunFitPipeline(trajectory, pipeline, provenance, derivatives);
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      // The pipeline names a bad extra term "term: ..."; Python's keyword is `terms`.
      if (what.rfind("term: ", 0) == 0) throw std::invalid_argument("terms: " + what.substr(6));
      throw;
    }
  }
  // The warnings beside the model, so that Python need not parse the metadata to show them.
  return py::make_tuple(ModelHandle(result->model),
                        result->warnings);
}

// sysid::EstimateNoise as a dict of per-state arrays.
py::dict EstimateNoise(py::handle xs, py::handle ts) {
  EpisodeArrays arrays = ReadEpisodes(xs, ts, py::none(), -1, 0, "x");
  const long n = arrays.x.front().cols();
  const sysid::Trajectory trajectory =
      MakeTrajectory(std::move(arrays), NumberedNames("x", n), {}, "x");
  const sysid::NoiseEstimate estimate = sysid::EstimateNoise(trajectory);
  py::dict out;
  out["sigma"] = ToNumpy(estimate.sigma);
  out["relative"] = ToNumpy(estimate.relative);
  out["signal_std"] = ToNumpy(estimate.signal_std);
  out["corner_frequency"] = ToNumpy(estimate.corner_frequency);
  out["step"] = estimate.step;
  out["nyquist"] = estimate.nyquist;
  return out;
}

// Model.refine: the model's non-zero coefficients refined on new data; its metadata gains the
// "refine" block (and keeps the earlier coefficients in "stlsq_coefficients" if it had none).
ModelHandle Refine(const ModelHandle& handle, py::handle xs, py::handle ts, py::handle us,
                   int segment, const std::string& loss, int iterations, const std::string& hold) {
  const sysid::RefineOptions options = MakeRefineOptions(segment, loss, iterations, hold);
  const sysid::Trajectory data = ModelTrajectory(handle.model, xs, ts, us, "x");
  sysid::CheckSamplingMatches(handle.model, data);
  const sysid::SparseModel& model = handle.model;  // with its metadata (GIL held)
  std::optional<sysid::RefineResult> refined;
  {
    py::gil_scoped_release release;
    refined = sysid::RefineRecordedModel(model, data, options);
  }
  return ModelHandle(refined->model);
}

// The benchmark's C++ side (bench/bench_python.py): the fit of sindy.fit's defaults (STLSQ,
// continuous, fd) on one uniformly sampled episode, repeated `repeats` times in C++ with nothing
// of Python in between. Returns the mean wall time of one fit [s], trajectory assembly from the
// Eigen matrix included, so that the difference to sindy.fit's time is what Python adds.
double FitLoopSeconds(py::handle x, double dt, const std::string& spec, int repeats) {
  if (repeats < 1) throw std::invalid_argument("repeats must be >= 1");
  const Eigen::MatrixXd states = ToMatrix(x, "x");
  const std::vector<std::string> names = NumberedNames("x", states.cols());
  py::gil_scoped_release release;
  const auto start = std::chrono::steady_clock::now();
  for (int r = 0; r < repeats; ++r) {
    EpisodeArrays arrays;
    arrays.x.push_back(states);
    arrays.t.push_back(Eigen::VectorXd::LinSpaced(states.rows(), 0.0,
                                                  dt * static_cast<double>(states.rows() - 1)));
    arrays.u.push_back(Eigen::MatrixXd(states.rows(), 0));
    const sysid::Trajectory trajectory = MakeTrajectory(std::move(arrays), names, {}, "x");
    const sysid::Library library = sysid::LibraryFromSpec(spec, names, {});
    const sysid::FitResult fit = sysid::FitModel(trajectory, library, sysid::FitOptions{});
    if (fit.model.state_dim() != states.cols()) throw std::logic_error("fit lost a state");
  }
  const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
  return elapsed.count() / repeats;
}

}  // namespace

void BindFit(py::module_& m) {
  m.def("fit", &Fit, py::arg("x"), py::arg("t"), py::arg("u"), py::arg("x_dot"),
        py::arg("state_names"), py::arg("control_names"), py::arg("library"), py::arg("terms"),
        py::arg("threshold"), py::arg("alpha"), py::arg("max_iterations"), py::arg("normalize"),
        py::arg("unbias"), py::arg("method"), py::arg("max_terms"), py::arg("criterion"),
        py::arg("rank_tolerance"), py::arg("discrete"), py::arg("derivative"),
        py::arg("allow_rank_deficient"), py::arg("ensemble"), py::arg("ensemble_seed"),
        py::arg("refine"), py::arg("refine_segment"), py::arg("refine_loss"),
        py::arg("refine_iterations"), py::arg("refine_hold"), py::arg("threshold_noise"),
        py::arg("weak"), py::arg("weak_radius"), py::arg("weak_degree"), py::arg("weak_count"),
        py::arg("weak_response"), py::arg("weak_hold"), py::arg("exclude"),
        py::arg("keep_switching_rows"),
        "The fit of `sindy fit` on episodes given as lists of arrays (see sindy.fit).");
  m.def("estimate_noise", &EstimateNoise, py::arg("x"), py::arg("t"),
        "sysid::EstimateNoise on episodes given as lists of arrays (see sindy.estimate_noise).");
  m.def("refine", &Refine, py::arg("model"), py::arg("x"), py::arg("t"), py::arg("u"),
        py::arg("segment"), py::arg("loss"), py::arg("iterations"), py::arg("hold"));
  m.def("_fit_loop_seconds", &FitLoopSeconds, py::arg("x"), py::arg("dt"), py::arg("library"),
        py::arg("repeats"));
}

}  // namespace sindy_python
