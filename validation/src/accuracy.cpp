#include "validation/accuracy.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>

#include "envs/env.hpp"
#include "envs/policies.hpp"
#include "envs/protocol.hpp"
#include "integrators/ode.hpp"
#include "integrators/rk4.hpp"
#include "sysid/fit.hpp"
#include "sysid/library.hpp"
#include "sysid/noise.hpp"
#include "sysid/selection.hpp"
#include "sysid/trajectory.hpp"

namespace validation {
namespace {

// The paper's protocol per env (Section 4, Table 1) and the settings of the gated recipe are
// envs::Protocol's (envs/protocol.hpp): one table with train and sweep.

// A number as the reports print it: 0.0009, 0.05.
std::string Number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

// One real rollout: states x (L+1 × n) and nominal controls u (L × 1).
struct Rollout {
  Eigen::MatrixXd x;
  Eigen::MatrixXd u;
  int length() const { return static_cast<int>(u.rows()); }
};

// With `continue_past_termination` the rollout goes on after a termination through the env's true
// dynamics (Env::TrueStep), as a Gymnasium loop that ignores `terminated` does (Gymnasium warns and
// keeps stepping); `after_termination` counts those steps.
Rollout RunRollout(envs::Env& env, const std::string& policy, std::uint64_t seed, int steps,
                   bool continue_past_termination = false, int* after_termination = nullptr) {
  const envs::Task& task = env.task();
  const int n = env.spec().state_dim();
  env.set_max_episode_steps(std::max(steps, 1));
  env.Reset(seed);
  envs::ExplorationOptions exploration;
  exploration.kind = policy;
  envs::ExplorationPolicy explorer(env.spec(), exploration, seed, 0x76616cu);
  std::vector<Eigen::VectorXd> states{env.state()};
  std::vector<double> controls;
  Eigen::VectorXd action(env.spec().action_dim());
  Eigen::VectorXd control(1);
  bool terminated = false;
  Eigen::VectorXd next(n);
  for (int k = 0; k < steps; ++k) {
    explorer.Act(k, states.back(), action);
    task.ActionToControl(action, control);
    if (terminated) {
      const envs::StepResult result = env.TrueStep(states.back(), action, next);
      if (result.status == envs::StepStatus::kDiverged || !next.allFinite()) break;
      states.push_back(next);
      if (after_termination) ++*after_termination;
    } else {
      const envs::StepResult result = env.Step(action);
      if (result.status == envs::StepStatus::kDiverged) break;
      states.push_back(env.state());
      terminated = result.terminated;
      if (terminated && !continue_past_termination) {
        controls.push_back(control[0]);
        break;
      }
    }
    controls.push_back(control[0]);
  }
  Rollout rollout;
  rollout.x.resize(static_cast<Eigen::Index>(states.size()), n);
  for (std::size_t k = 0; k < states.size(); ++k) rollout.x.row(k) = states[k].transpose();
  rollout.u = Eigen::Map<const Eigen::VectorXd>(controls.data(), controls.size());
  return rollout;
}

// True when a state sits on one of the env's clips or walls (envs::EnvSpec::AtStateLimit).
bool AtLimit(const envs::EnvSpec& spec, const Eigen::Ref<const Eigen::VectorXd>& state) {
  return spec.AtStateLimit(state);
}

// The fitting rollout as a trajectory, split into episodes at the transitions that reached a
// clip or wall (those transitions are dropped).
// With `margin` (one per state), a transition counts as reaching a bound when its state pushed
// outward by the margin does: how a user finds the clipped transitions in measured, noisy states.
sysid::Trajectory FittingTrajectory(const Rollout& rollout, const envs::EnvSpec& spec,
                                    Coverage& coverage, const Eigen::VectorXd* margin = nullptr) {
  sysid::Trajectory trajectory;
  trajectory.source = spec.id + " fitting rollout";
  trajectory.state_names = spec.state_names;
  trajectory.control_names = {spec.control_name};
  const int n = spec.state_dim();
  coverage.low = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  coverage.high = -coverage.low;
  coverage.control_low = std::numeric_limits<double>::infinity();
  coverage.control_high = -coverage.control_low;
  std::vector<int> segment;  // sample indices of the current episode
  auto flush = [&] {
    if (segment.size() >= 2) {
      sysid::Episode episode;
      const Eigen::Index rows = static_cast<Eigen::Index>(segment.size());
      episode.t.resize(rows);
      episode.x.resize(rows, n);
      episode.u.resize(rows, 1);
      for (Eigen::Index r = 0; r < rows; ++r) {
        const int k = segment[r];
        episode.t[r] = k * spec.dt;
        episode.x.row(r) = rollout.x.row(k);
        episode.u(r, 0) = rollout.u(std::min(k, rollout.length() - 1), 0);
      }
      episode.id = static_cast<double>(trajectory.episodes.size());
      trajectory.episodes.push_back(std::move(episode));
    }
    segment.clear();
  };
  for (int k = 0; k < rollout.length(); ++k) {
    Eigen::VectorXd next = rollout.x.row(k + 1).transpose();
    if (margin != nullptr) {
      for (int i = 0; i < n; ++i) next[i] += (next[i] >= 0.0 ? 1.0 : -1.0) * (*margin)[i];
    }
    if (AtLimit(spec, next)) {
      ++coverage.excluded;
      flush();
      continue;
    }
    if (segment.empty()) segment.push_back(k);
    segment.push_back(k + 1);
    ++coverage.samples;
    for (int i = 0; i < n; ++i) {
      coverage.low[i] = std::min(coverage.low[i], rollout.x(k, i));
      coverage.high[i] = std::max(coverage.high[i], rollout.x(k, i));
    }
    coverage.control_low = std::min(coverage.control_low, rollout.u(k, 0));
    coverage.control_high = std::max(coverage.control_high, rollout.u(k, 0));
  }
  flush();
  return trajectory;
}

// The test rollouts: other seeds and policies than the fit's.
std::vector<Rollout> TestRollouts(envs::Env& env, const ValidationOptions& options, long* cut) {
  const int steps =
      options.max_test_steps > 0 ? options.max_test_steps : env.spec().max_episode_steps;
  std::vector<Rollout> rollouts;
  std::uint64_t seed = options.seed + 1000;
  std::vector<std::string> policies = {"random", "alternating", "sine"};
  if (env.task().TrueModel().empty()) policies.push_back("balance");
  for (const std::string& policy : policies) {
    for (int i = 0; i < options.test_rollouts_per_policy; ++i) {
      Rollout rollout = RunRollout(env, policy, seed++, steps);
      // Scored up to the first state on a clip or wall: the model is valid away from them (the
      // env's ApplyStateLimits only approximates InvertedPendulum's soft joint limits).
      int end = 0;
      while (end < rollout.length() && !AtLimit(env.spec(), rollout.x.row(end + 1).transpose()))
        ++end;
      *cut += rollout.length() - end;
      rollout.x.conservativeResize(end + 1, Eigen::NoChange);
      rollout.u.conservativeResize(end, Eigen::NoChange);
      if (rollout.length() >= 1) rollouts.push_back(std::move(rollout));
    }
  }
  return rollouts;
}

// One-step and multi-step errors of a discrete model on the test rollouts. Every start sample
// (stride chosen so that at most 40 starts per rollout) is iterated to the end of its rollout.
PredictionSummary Predict(const sysid::SparseModel& model, const envs::Task& task,
                          const std::vector<Rollout>& rollouts, double horizon_error) {
  const int n = model.state_dim();
  PredictionSummary summary;
  summary.state_names = model.state_names();
  summary.test_rollouts = static_cast<int>(rollouts.size());
  Eigen::VectorXd low = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  Eigen::VectorXd high = -low;
  int longest = 0;
  for (const Rollout& r : rollouts) {
    low = low.cwiseMin(r.x.colwise().minCoeff().transpose());
    high = high.cwiseMax(r.x.colwise().maxCoeff().transpose());
    longest = std::max(longest, r.length());
    summary.test_transitions += r.length();
  }
  summary.state_range = (high - low).cwiseMax(1e-12);
  Eigen::MatrixXd sum_sq = Eigen::MatrixXd::Zero(std::max(longest, 1), n);
  Eigen::VectorXd counts = Eigen::VectorXd::Zero(std::max(longest, 1));
  Eigen::VectorXd one_step = Eigen::VectorXd::Zero(n);
  long one_step_count = 0;
  Eigen::VectorXd state(n), next(n);
  // A diverged prediction counts as an error of 1000 ranges, and no error counts more, so that
  // the RMS stays finite and a few runaway windows do not hide the horizon where the rest fail.
  const double big = 1e3;
  for (const Rollout& r : rollouts) {
    for (int k = 0; k < r.length(); ++k) {
      model.Evaluate(r.x.row(k).transpose().eval().data(), &r.u(k, 0), next.data());
      task.ApplyStateLimits(next);
      for (int i = 0; i < n; ++i) {
        const double e =
            next.allFinite()
                ? std::min(big, std::abs(next[i] - r.x(k + 1, i)) / summary.state_range[i])
                : big;
        one_step[i] += e * e;
      }
      ++one_step_count;
    }
    const int stride = std::max(1, r.length() / 40);
    for (int start = 0; start < r.length(); start += stride) {
      state = r.x.row(start).transpose();
      bool diverged = false;
      for (int h = 1; start + h <= r.length(); ++h) {
        if (!diverged) {
          model.Evaluate(state.data(), &r.u(start + h - 1, 0), next.data());
          task.ApplyStateLimits(next);
          if (!next.allFinite() || next.cwiseAbs().maxCoeff() > 1e12) diverged = true;
          state = next;
        }
        for (int i = 0; i < n; ++i) {
          const double e =
              diverged ? big
                       : std::min(big, std::abs(state[i] - r.x(start + h, i)) / summary.state_range[i]);
          sum_sq(h - 1, i) += e * e;
        }
        counts[h - 1] += 1.0;
      }
    }
  }
  summary.one_step_error = (one_step / std::max<long>(one_step_count, 1)).cwiseSqrt();
  int horizons = 0;
  while (horizons < longest && counts[horizons] > 0) ++horizons;
  summary.multi_step_error.resize(horizons, n);
  for (int h = 0; h < horizons; ++h) {
    summary.multi_step_error.row(h) = (sum_sq.row(h) / counts[h]).cwiseSqrt();
    if (!summary.valid_horizon && summary.multi_step_error.row(h).maxCoeff() > horizon_error) {
      summary.valid_horizon = h + 1;
    }
  }
  return summary;
}

// The survival horizon of an env: the median episode length of a uniformly random policy. The
// real steps of its episodes are added to `*steps` when given.
int SurvivalHorizon(envs::Env& env, std::uint64_t seed, long* steps = nullptr) {
  std::vector<int> lengths;
  for (int i = 0; i < 20; ++i) {
    lengths.push_back(
        RunRollout(env, "random", seed + 5000 + i, env.spec().max_episode_steps).length());
    if (steps != nullptr) *steps += lengths.back();
  }
  std::sort(lengths.begin(), lengths.end());
  return (lengths[9] + lengths[10]) / 2;
}

std::string Describe(double value) {
  std::ostringstream out;
  out.precision(6);
  out << value;
  return out.str();
}

ModelCheck CheckAgainst(const sysid::SparseModel& model, const envs::Task& task,
                        const std::vector<Rollout>& tests, const ValidationOptions& options,
                        int min_horizon) {
  const envs::EnvSpec& spec = task.spec();
  ModelCheck check;
  const sysid::Library& library = model.library();
  check.num_parameters = library.size() * model.state_dim();
  check.num_nonzero = model.num_nonzero();
  const std::vector<envs::TrueTerm> truth = task.TrueModel();
  const std::vector<std::string> names = library.names();
  // The true terms first (in the env's order), then the spurious ones (library order).
  Eigen::MatrixXd matched = Eigen::MatrixXd::Zero(library.size(), model.state_dim());
  for (const envs::TrueTerm& term : truth) {
    const auto state_it = std::find(spec.state_names.begin(), spec.state_names.end(), term.state);
    const int state = static_cast<int>(state_it - spec.state_names.begin());
    const int index = library.IndexOf(term.term);
    const double recovered = index >= 0 ? model.coefficients()(index, state) : 0.0;
    check.coefficients.push_back({term.state, term.term, term.coefficient, recovered});
    if (index >= 0) matched(index, state) = 1.0;
    if (recovered != 0.0) {
      ++check.terms_found;
    } else {
      ++check.terms_missed;
    }
  }
  for (int j = 0; j < model.state_dim(); ++j) {
    for (int f = 0; f < library.size(); ++f) {
      const double c = model.coefficients()(f, j);
      if (c == 0.0 || matched(f, j) != 0.0) continue;
      check.coefficients.push_back({model.state_names()[j], names[f],
                                    truth.empty() ? std::nullopt : std::optional<double>(0.0), c});
      if (!truth.empty()) ++check.terms_spurious;
    }
  }
  if (!truth.empty()) {
    double worst = 0.0;
    for (const CoefficientRow& row : check.coefficients) {
      worst = std::max(worst, std::abs(row.recovered - *row.truth));
    }
    check.max_coefficient_error = worst;
  }
  check.prediction = Predict(model, task, tests, options.horizon_error);

  // The gate.
  GateResult& gate = check.gate;
  if (!truth.empty()) {
    if (*check.max_coefficient_error > options.coefficient_tolerance) {
      gate.reasons.push_back("largest coefficient error " + Describe(*check.max_coefficient_error) +
                             " exceeds " + Describe(options.coefficient_tolerance));
    }
    if (check.terms_spurious > 0 || check.terms_missed > 0) {
      gate.reasons.push_back(
          "support differs from the truth: " + std::to_string(check.terms_spurious) +
          " spurious, " + std::to_string(check.terms_missed) + " missed terms");
    }
  } else {
    const int reached = check.prediction.valid_horizon.value_or(
        static_cast<int>(check.prediction.multi_step_error.rows()) + 1);
    if (reached < min_horizon) {
      gate.reasons.push_back("the multi-step error passes " +
                             Describe(100 * options.horizon_error) + "% of the state range after " +
                             std::to_string(reached) + " steps; a policy needs at least " +
                             std::to_string(min_horizon) + " (the env's survival horizon)");
    }
  }
  if (!check.prediction.one_step_error.allFinite() ||
      check.prediction.one_step_error.maxCoeff() > options.horizon_error) {
    gate.reasons.push_back("one-step error " +
                           Describe(check.prediction.one_step_error.maxCoeff()) +
                           " of the state range exceeds " + Describe(options.horizon_error));
  }
  gate.passed = gate.reasons.empty();
  return check;
}

void CheckNames(const sysid::SparseModel& model, const envs::EnvSpec& spec) {
  if (model.time() != sysid::TimeKind::kDiscrete) {
    throw std::invalid_argument(
        "CheckModel: the model of " + spec.id +
        " is continuous; the gate checks discrete models x[k+1] = f(x[k], u[k])");
  }
  if (model.state_names() != spec.state_names || model.control_names().size() != 1 ||
      model.control_names()[0] != spec.control_name) {
    std::string expected;
    for (const std::string& name : spec.state_names) expected += name + ", ";
    throw std::invalid_argument("CheckModel: the model's states and control do not match " +
                                spec.id + ", which has the states " + expected +
                                "and the control " + spec.control_name);
  }
}

}  // namespace

void ValidationOptions::Validate() const {
  auto fail = [](const char* field, double value, const char* expected) {
    std::ostringstream message;
    message << "ValidationOptions::" << field << " = " << value << "; must be " << expected;
    throw std::invalid_argument(message.str());
  };
  if (test_rollouts_per_policy < 1)
    fail("test_rollouts_per_policy", test_rollouts_per_policy, ">= 1");
  if (max_test_steps < 0) fail("max_test_steps", max_test_steps, ">= 0");
  if (!(coefficient_tolerance > 0.0) || !std::isfinite(coefficient_tolerance)) {
    fail("coefficient_tolerance", coefficient_tolerance, "> 0");
  }
  if (!(horizon_error > 0.0 && horizon_error < 1.0))
    fail("horizon_error", horizon_error, "in (0, 1)");
  if (min_horizon < 0) fail("min_horizon", min_horizon, ">= 0");
}

const std::vector<std::string>& ValidatedEnvIds() { return envs::EnvIds(); }

ModelCheck CheckModel(const sysid::SparseModel& model, std::string_view env_name,
                      const ValidationOptions& options) {
  options.Validate();
  std::unique_ptr<envs::Env> env = envs::MakeEnv(env_name);
  CheckNames(model, env->spec());
  long cut = 0;
  const std::vector<Rollout> tests = TestRollouts(*env, options, &cut);
  // Only the envs without an exact model are judged by the survival horizon: elsewhere its 20
  // real episodes would be steps taken for nothing.
  long survival_steps = 0;
  const int min_horizon = options.min_horizon > 0 ? options.min_horizon
                          : env->task().TrueModel().empty()
                              ? SurvivalHorizon(*env, options.seed, &survival_steps)
                              : 0;
  ModelCheck check = CheckAgainst(model, env->task(), tests, options, min_horizon);
  check.prediction.transitions_at_limits = cut;
  check.survival_steps = survival_steps;
  check.real_steps = check.prediction.test_transitions + cut + survival_steps;
  return check;
}

namespace {

// One recipe on one rollout: the literal STLSQ fit, or best-subset selection. Named "paper" and
// "best-subset" (RecipeResult::name) after the recipes of ValidateEnv that use these fitters.
RecipeResult RunRecipe(AblationFitter fitter, const Rollout& rollout, const envs::Task& task,
                       const std::vector<Rollout>& tests, const ValidationOptions& options,
                       int min_horizon, Coverage coverage) {
  const envs::EnvSpec& spec = task.spec();
  const envs::EnvProtocol& protocol = envs::Protocol(spec.id);
  RecipeResult recipe;
  recipe.name = fitter == AblationFitter::kStlsq ? "paper" : "best-subset";
  const sysid::Trajectory trajectory = FittingTrajectory(rollout, spec, coverage);
  recipe.coverage = coverage;
  const sysid::Library library =
      sysid::LibraryFromSpec(protocol.library_spec, spec.state_names, {spec.control_name});
  sysid::FitOptions fit_options;
  fit_options.time = sysid::TimeKind::kDiscrete;
  fit_options.stlsq.threshold = protocol.fit_threshold;
  fit_options.stlsq.alpha = protocol.fit_ridge;
  fit_options.allow_rank_deficient = true;
  // The literal recipe's fit also gives the conditioning of the library on the data.
  const sysid::FitResult fit = sysid::FitModel(trajectory, library, fit_options);
  recipe.rank_deficient = fit.stlsq.status == sysid::StlsqStatus::kRankDeficient;
  recipe.rank = fit.stlsq.conditioning.rank;
  if (fitter == AblationFitter::kStlsq) {
    // STLSQ with the paper's threshold and PySINDy's ridge 0.05 on the whole library, even where
    // it is rank-deficient on these few samples.
    recipe.description = "STLSQ, threshold " + Number(protocol.fit_threshold) + ", ridge " +
                         Number(protocol.fit_ridge) +
                         ", unbiased refit, whole library (PySINDy's defaults with the paper's "
                         "threshold)";
    recipe.warnings = fit.warnings;
    recipe.model = fit.model;
  } else {
    // Best-subset selection by BIC (sysid::FitModel, FitMethod::kBestSubset): only full-rank
    // least-squares problems, then the threshold. The protocol's settings: the paper's threshold
    // where its claim is exact coefficients (Pendulum, MountainCar), none for the cart-poles (a
    // raw threshold depends on the control's unit); supports with κ ≳ 1e4 refused; up to 5 terms
    // of 18, 4 of the cart-pole library's 41 (envs/protocol.hpp says why).
    sysid::FitOptions subset_options = fit_options;
    subset_options.method = sysid::FitMethod::kBestSubset;
    subset_options.subset.max_terms = protocol.subset_max_terms;
    subset_options.subset.threshold = protocol.subset_threshold;
    subset_options.subset.rank_tolerance = protocol.subset_rank_tolerance;
    const bool thresholded = protocol.subset_threshold > 0.0;
    recipe.description = "best-subset selection (supports of up to " +
                         std::to_string(protocol.subset_max_terms) +
                         " terms per state, Bayesian information criterion, least squares on "
                         "unit-norm columns)" +
                         (thresholded ? ", then the threshold " + Number(protocol.subset_threshold)
                                      : std::string());
    recipe.model = sysid::FitModel(trajectory, library, subset_options).model;
  }
  recipe.check = CheckAgainst(*recipe.model, task, tests, options, min_horizon);
  return recipe;
}

// The real data of the protocol for one seed (options.seed), shared by ValidateEnv and
// RecipeAblation: the fresh test rollouts, the prediction gate's horizon, and the two fitting
// rollouts, the paper's and the gated recipe's (the project's).
struct ProtocolData {
  std::vector<Rollout> tests;
  long cut = 0;  // test transitions after a clip or wall, not scored
  int min_horizon = 0;
  // One fitting rollout per AblationExploration: the paper's, the project's and (when asked for)
  // the RL trainer's (EnvProtocol::training_exploration).
  struct Fitting {
    std::string policy;
    Rollout rollout;
    Coverage coverage;  // after_termination only; the rest is filled by the fit
  };
  Fitting paper, project, training;
  const Fitting& of(AblationExploration exploration) const {
    return exploration == AblationExploration::kPaper     ? paper
           : exploration == AblationExploration::kTraining ? training
                                                          : project;
  }
};

// Whether the env's training exploration differs from its validation exploration (the ablation
// then adds its rows).
bool TrainingExplorationDiffers(const envs::EnvProtocol& protocol) {
  return !protocol.training_exploration.empty() &&
         protocol.training_exploration != protocol.validation_exploration;
}

ProtocolData CollectProtocolData(envs::Env& env, const ValidationOptions& options,
                                 bool with_training = false) {
  const envs::Task& task = env.task();
  const envs::EnvProtocol& protocol = envs::Protocol(env.spec().id);
  ProtocolData data;
  data.min_horizon =
      options.min_horizon > 0 ? options.min_horizon : SurvivalHorizon(env, options.seed);
  data.tests = TestRollouts(env, options, &data.cut);

  // The paper's one real rollout (N_e = 1) of R steps, stepped on after a termination.
  data.paper.policy = protocol.validation_exploration;
  data.paper.rollout = RunRollout(env, data.paper.policy, options.seed, protocol.rollout_steps,
                                  /*continue_past_termination=*/true,
                                  &data.paper.coverage.after_termination);

  // The gated recipe's rollout: the same one, except for the approximate envs when the paper's
  // open-loop pushes end the episode within R steps (the pole falls in ~15 steps under them and
  // the rest of the rollout lies outside the small-angle region the library assumes): then a
  // rollout of the protocol's fallback exploration ("balance": noisy PD pushes toward the pole's
  // lean), with the same R and seed.
  if (task.TrueModel().empty() && data.paper.coverage.after_termination > 0 &&
      !protocol.validation_fallback_exploration.empty()) {
    data.project.policy = protocol.validation_fallback_exploration;
    data.project.rollout = RunRollout(env, data.project.policy, options.seed,
                                      protocol.rollout_steps, true,
                                      &data.project.coverage.after_termination);
  } else {
    data.project = data.paper;
  }
  if (with_training && TrainingExplorationDiffers(protocol)) {
    data.training.policy = protocol.training_exploration;
    data.training.rollout = RunRollout(env, data.training.policy, options.seed,
                                       protocol.rollout_steps, true,
                                       &data.training.coverage.after_termination);
  }
  return data;
}

// The recipe `fitter` on the rollout of `exploration`, checked on the seed's test rollouts.
RecipeResult RunOn(const ProtocolData& data, AblationExploration exploration,
                   AblationFitter fitter, const envs::Task& task,
                   const ValidationOptions& options) {
  const ProtocolData::Fitting& fitting = data.of(exploration);
  RecipeResult recipe = RunRecipe(fitter, fitting.rollout, task, data.tests, options,
                                  data.min_horizon, fitting.coverage);
  recipe.exploration = fitting.policy;
  recipe.check.prediction.transitions_at_limits = data.cut;
  return recipe;
}

// The lower median of `values` under `less`: the ⌈N/2⌉-th smallest. `values` is not empty.
template <typename T, typename Less>
T LowerMedian(std::vector<T> values, Less less) {
  std::sort(values.begin(), values.end(), less);
  return values[(values.size() - 1) / 2];
}

// The row's summary numbers from its seeds (AblationRow's definitions).
void Summarise(AblationRow& row) {
  std::vector<std::pair<std::string, int>> policies;  // in order of first use, with counts
  std::vector<int> nonzero;
  std::vector<double> errors;
  row.passed = 0;
  for (const AblationSeed& s : row.seeds) {
    const auto it = std::find_if(policies.begin(), policies.end(),
                                 [&](const auto& p) { return p.first == s.policy; });
    if (it == policies.end()) {
      policies.emplace_back(s.policy, 1);
    } else {
      ++it->second;
    }
    row.passed += s.passed;
    nonzero.push_back(s.num_nonzero);
    if (s.max_coefficient_error) errors.push_back(*s.max_coefficient_error);
  }
  row.policy.clear();
  for (const auto& [policy, count] : policies) {
    if (!row.policy.empty()) row.policy += ", ";
    row.policy += policy;
    if (policies.size() > 1) {
      row.policy += " on " + std::to_string(count) + (count == 1 ? " seed" : " seeds");
    }
  }
  row.median_nonzero = LowerMedian(nonzero, std::less<int>());
  if (!errors.empty()) row.median_max_coefficient_error = LowerMedian(errors, std::less<double>());
  // h_s: the valid horizon, or horizons_evaluated + 1 when the error never passed.
  const auto reached = [](const AblationSeed& s) {
    return s.valid_horizon.value_or(s.horizons_evaluated + 1);
  };
  const auto shorter = [&](const AblationSeed& a, const AblationSeed& b) {
    return reached(a) < reached(b);
  };
  const AblationSeed median = LowerMedian(row.seeds, shorter);
  row.median_horizon = median.valid_horizon.value_or(median.horizons_evaluated);
  row.median_never_passed = !median.valid_horizon.has_value();
  const AblationSeed shortest = *std::min_element(row.seeds.begin(), row.seeds.end(), shorter);
  row.min_horizon = shortest.valid_horizon.value_or(shortest.horizons_evaluated);
  row.min_never_passed = !shortest.valid_horizon.has_value();
}

}  // namespace

EnvValidation ValidateEnv(std::string_view env_name, const ValidationOptions& options) {
  options.Validate();
  std::unique_ptr<envs::Env> env = envs::MakeEnv(env_name);
  const envs::EnvSpec& spec = env->spec();
  const envs::Task& task = env->task();
  const envs::EnvProtocol& protocol = envs::Protocol(spec.id);
  EnvValidation result;
  result.env_id = spec.id;
  result.library_spec = protocol.library_spec;
  result.policy = protocol.validation_exploration;
  result.rollout_steps = protocol.rollout_steps;
  result.paper_parameters = protocol.paper_parameters;
  result.paper_nonzero = protocol.paper_nonzero;
  result.fit_threshold = protocol.fit_threshold;
  const ProtocolData data = CollectProtocolData(*env, options);
  result.min_horizon = data.min_horizon;
  // The literal recipe: STLSQ on the paper's rollout; the gated one: best-subset selection on the
  // project's (the paper's, or for the cart-poles the fallback's).
  result.paper = RunOn(data, AblationExploration::kPaper, AblationFitter::kStlsq, task, options);
  result.gated =
      RunOn(data, AblationExploration::kProject, AblationFitter::kBestSubset, task, options);
  return result;
}

const char* ToString(AblationExploration exploration) {
  switch (exploration) {
    case AblationExploration::kPaper: return "paper";
    case AblationExploration::kProject: return "project";
    case AblationExploration::kTraining: return "training";
  }
  return "?";
}

const char* ToString(AblationFitter fitter) {
  return fitter == AblationFitter::kStlsq ? "STLSQ" : "best-subset";
}

std::vector<AblationRow> RecipeAblation(std::string_view env_name, int seeds,
                                        const ValidationOptions& options) {
  options.Validate();
  if (seeds < 1) {
    throw std::invalid_argument("RecipeAblation: seeds = " + std::to_string(seeds) +
                                "; must be >= 1");
  }
  std::unique_ptr<envs::Env> env = envs::MakeEnv(env_name);
  const envs::Task& task = env->task();
  const bool training = TrainingExplorationDiffers(envs::Protocol(env->spec().id));
  std::vector<AblationExploration> explorations = {AblationExploration::kPaper,
                                                   AblationExploration::kProject};
  if (training) explorations.push_back(AblationExploration::kTraining);
  std::vector<AblationRow> rows;
  for (AblationExploration exploration : explorations) {
    for (AblationFitter fitter : {AblationFitter::kStlsq, AblationFitter::kBestSubset}) {
      AblationRow row;
      row.env_id = env->spec().id;
      row.exploration = exploration;
      row.fitter = fitter;
      rows.push_back(row);
    }
  }
  bool same = true;
  for (int i = 0; i < seeds; ++i) {
    ValidationOptions seed_options = options;
    seed_options.seed = options.seed + static_cast<std::uint64_t>(i);
    const ProtocolData data = CollectProtocolData(*env, seed_options, training);
    same = same && data.project.policy == data.paper.policy;
    for (AblationRow& row : rows) {
      const RecipeResult recipe = RunOn(data, row.exploration, row.fitter, task, seed_options);
      AblationSeed outcome;
      outcome.seed = seed_options.seed;
      outcome.policy = recipe.exploration;
      outcome.passed = recipe.check.gate.passed;
      outcome.num_nonzero = recipe.check.num_nonzero;
      outcome.max_coefficient_error = recipe.check.max_coefficient_error;
      outcome.valid_horizon = recipe.check.prediction.valid_horizon;
      outcome.horizons_evaluated =
          static_cast<int>(recipe.check.prediction.multi_step_error.rows());
      row.seeds.push_back(outcome);
    }
  }
  for (AblationRow& row : rows) {
    // (A training row is other data by construction.)
    row.same_as_paper = row.exploration != AblationExploration::kTraining && same;
    Summarise(row);
  }
  return rows;
}

}  // namespace validation

namespace validation {
namespace {

// Adds N(0, (level·std(x_i))²) to every column of x.
Eigen::MatrixXd AddNoise(const Eigen::MatrixXd& x, double level, std::mt19937_64& rng) {
  Eigen::MatrixXd noisy = x;
  if (level == 0.0) return noisy;
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int i = 0; i < x.cols(); ++i) {
    const double mean = x.col(i).mean();
    const double sd = std::sqrt((x.col(i).array() - mean).square().sum() /
                                std::max<Eigen::Index>(1, x.rows() - 1));
    for (int k = 0; k < x.rows(); ++k) noisy(k, i) += level * sd * normal(rng);
  }
  return noisy;
}

void ScoreRow(const Eigen::MatrixXd& recovered, const Eigen::MatrixXd& truth, NoiseRow& row) {
  row.max_error = (recovered - truth).cwiseAbs().maxCoeff();
  row.relative_error = (recovered - truth).norm() / truth.norm();
  row.worst_relative = 0.0;
  for (int i = 0; i < truth.rows(); ++i) {
    for (int j = 0; j < truth.cols(); ++j) {
      const bool t = truth(i, j) != 0.0, r = recovered(i, j) != 0.0;
      row.found += t && r;
      row.spurious += !t && r;
      row.missed += t && !r;
      if (t) {
        row.worst_relative = std::max(row.worst_relative,
                                      std::abs(recovered(i, j) - truth(i, j)) / std::abs(truth(i, j)));
      }
    }
  }
}

// One fit of a recipe ("paper": STLSQ with `threshold` and ridge 0.05; "best-subset": with
// `subset`), scored into `row`; an automatic differentiator is named with what it chose.
void FitRecipe(const sysid::Trajectory& data, const sysid::Library& library,
               const sysid::FitOptions& base, double threshold,
               const sysid::SubsetSelectionOptions& subset, const Eigen::MatrixXd& truth,
               const std::string& recipe, NoiseRow& row) {
  row.recipe = recipe;
  try {
    sysid::FitOptions options = base;
    options.stlsq.threshold = threshold;
    options.stlsq.alpha = 0.05;
    options.allow_rank_deficient = true;
    if (recipe == "best-subset") {
      options.method = sysid::FitMethod::kBestSubset;
      options.subset = subset;
    }
    const sysid::FitResult fit = sysid::FitModel(data, library, options);
    if (!options.weak && options.time == sysid::TimeKind::kContinuous &&
        base.derivative.method == sysid::DerivativeOptions::Method::kAuto) {
      row.derivative = "auto (" + sysid::ToString(fit.derivative.options) + ")";
    }
    ScoreRow(fit.model.coefficients(), truth, row);
  } catch (const std::exception& e) {
    row.failed = true;
    row.note = e.what();
  }
}

// Fits one trajectory by both recipes and appends their rows.
void FitBoth(const sysid::Trajectory& data, const sysid::Library& library,
             const sysid::FitOptions& base, double threshold,
             const sysid::SubsetSelectionOptions& subset, const Eigen::MatrixXd& truth,
             NoiseRow row, std::vector<NoiseRow>& rows) {
  for (const char* recipe : {"paper", "best-subset"}) {
    NoiseRow out = row;
    FitRecipe(data, library, base, threshold, subset, truth, recipe, out);
    rows.push_back(out);
  }
}

// A recorded system with its true coefficients on a library.
struct KnownSystem {
  sysid::Trajectory clean;
  sysid::Library library;
  Eigen::MatrixXd truth;
};

// Lorenz: two trajectories of 10 s sampled every 0.002 s (RK4 with 8 steps per sample).
KnownSystem Lorenz() {
  integrators::FunctionOde lorenz(
      3, 0,
      [](double, const Eigen::Ref<const Eigen::VectorXd>& x,
         const Eigen::Ref<const Eigen::VectorXd>&, Eigen::Ref<Eigen::VectorXd> dxdt) {
        dxdt[0] = 10.0 * (x[1] - x[0]);
        dxdt[1] = x[0] * (28.0 - x[2]) - x[1];
        dxdt[2] = x[0] * x[1] - 8.0 / 3.0 * x[2];
      });
  const int samples = 5001;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(samples, 0.0, 10.0);
  integrators::Rk4Options rk4;
  rk4.max_step = 2.5e-4;
  KnownSystem system;
  system.clean.source = "Lorenz";
  system.clean.state_names = {"x", "y", "z"};
  for (const Eigen::Vector3d& x0 : {Eigen::Vector3d(-8.0, 7.0, 27.0), Eigen::Vector3d(2.0, -3.0, 15.0)}) {
    const integrators::SimulationResult run =
        integrators::Rk4Integrator(rk4).Integrate(lorenz, x0, times, Eigen::MatrixXd(samples, 0));
    sysid::Episode episode;
    episode.t = run.times;
    episode.x = run.states;
    episode.u.resize(samples, 0);
    episode.id = static_cast<double>(system.clean.episodes.size());
    system.clean.episodes.push_back(std::move(episode));
  }
  system.library = sysid::LibraryFromSpec("poly:2", system.clean.state_names, {});
  const sysid::Library& l = system.library;
  system.truth = Eigen::MatrixXd::Zero(l.size(), 3);
  system.truth(l.IndexOf("x"), 0) = -10.0;
  system.truth(l.IndexOf("y"), 0) = 10.0;
  system.truth(l.IndexOf("x"), 1) = 28.0;
  system.truth(l.IndexOf("y"), 1) = -1.0;
  system.truth(l.IndexOf("x*z"), 1) = -1.0;
  system.truth(l.IndexOf("z"), 2) = -8.0 / 3.0;
  system.truth(l.IndexOf("x*y"), 2) = 1.0;
  return system;
}

// x' = v, v' = −4x − 0.5v + 2u under a force held for 0.25 s at levels uniform in [−1, 1]
// (seed 5): two episodes of 20 s sampled every 0.01 s, RK4 with 10 steps per sample.
KnownSystem ForcedOscillator() {
  integrators::FunctionOde oscillator(
      2, 1,
      [](double, const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
         Eigen::Ref<Eigen::VectorXd> dxdt) {
        dxdt[0] = x[1];
        dxdt[1] = -4.0 * x[0] - 0.5 * x[1] + 2.0 * u[0];
      });
  const int samples = 2001;
  const Eigen::VectorXd times = Eigen::VectorXd::LinSpaced(samples, 0.0, 20.0);
  integrators::Rk4Options rk4;
  rk4.max_step = 1e-3;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> level(-1.0, 1.0);
  KnownSystem system;
  system.clean.source = "forced oscillator";
  system.clean.state_names = {"x", "v"};
  system.clean.control_names = {"u"};
  for (int e = 0; e < 2; ++e) {
    Eigen::MatrixXd u(samples, 1);
    double held = level(rng);
    for (int k = 0; k < samples; ++k) {
      if (k % 25 == 0) held = level(rng);
      u(k, 0) = held;
    }
    Eigen::VectorXd x0(2);
    x0 << (e == 0 ? 1.0 : -0.5), 0.0;
    const integrators::SimulationResult run =
        integrators::Rk4Integrator(rk4).Integrate(oscillator, x0, times, u);
    sysid::Episode episode;
    episode.t = run.times;
    episode.x = run.states;
    episode.u = u;
    episode.id = e;
    system.clean.episodes.push_back(std::move(episode));
  }
  system.library = sysid::LibraryFromSpec("poly:2", system.clean.state_names, {"u"});
  const sysid::Library& l = system.library;
  system.truth = Eigen::MatrixXd::Zero(l.size(), 2);
  system.truth(l.IndexOf("v"), 0) = 1.0;
  system.truth(l.IndexOf("x"), 1) = -4.0;
  system.truth(l.IndexOf("v"), 1) = -0.5;
  system.truth(l.IndexOf("u"), 1) = 2.0;
  return system;
}

// The trajectory with noise of σ = level·std(x_i) over all its samples, drawn from `rng`.
sysid::Trajectory WithNoise(const sysid::Trajectory& clean, double level, std::mt19937_64& rng) {
  sysid::Trajectory noisy = clean;
  if (level == 0.0) return noisy;
  const Eigen::MatrixXd all = clean.StackedStates();
  const Eigen::RowVectorXd mean = all.colwise().mean();
  const Eigen::RowVectorXd sd =
      ((all.rowwise() - mean).colwise().squaredNorm() / static_cast<double>(all.rows())).cwiseSqrt();
  std::normal_distribution<double> normal(0.0, 1.0);
  for (sysid::Episode& e : noisy.episodes) {
    for (Eigen::Index j = 0; j < e.x.cols(); ++j) {
      for (Eigen::Index i = 0; i < e.x.rows(); ++i) e.x(i, j) += level * sd[j] * normal(rng);
    }
  }
  return noisy;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  return n == 0 ? 0.0 : (n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]));
}

}  // namespace

std::vector<NoiseRow> NoiseRobustness(std::uint64_t seed) {
  const std::vector<double> levels = {0.0, 0.001, 0.01, 0.05, 0.1, 0.2};
  std::vector<NoiseRow> rows;
  std::mt19937_64 rng(seed ^ 0x6e6f697365ULL);

  // Pendulum-v1, discrete: the protocol's library, threshold and rank tolerance (the gate's).
  std::unique_ptr<envs::Env> env = envs::MakeEnv("Pendulum-v1");
  const envs::EnvSpec& spec = env->spec();
  const envs::EnvProtocol& protocol = envs::Protocol(spec.id);
  const sysid::Library pendulum_library =
      sysid::LibraryFromSpec(protocol.library_spec, spec.state_names, {spec.control_name});
  sysid::SubsetSelectionOptions subset;
  subset.max_terms = protocol.subset_max_terms;
  subset.threshold = protocol.subset_threshold;
  subset.rank_tolerance = protocol.subset_rank_tolerance;
  Eigen::MatrixXd pendulum_truth = Eigen::MatrixXd::Zero(pendulum_library.size(), 2);
  for (const envs::TrueTerm& term : env->task().TrueModel()) {
    pendulum_truth(pendulum_library.IndexOf(term.term), term.state == spec.state_names[0] ? 0 : 1) =
        term.coefficient;
  }
  for (int steps : {20, 200}) {
    const Rollout clean = RunRollout(*env, "random", seed, steps);
    for (double level : levels) {
      Rollout noisy = clean;
      noisy.x = AddNoise(clean.x, level, rng);
      // The clipped transitions as a user finds them: measured states within 3σ̂ of a bound.
      const Eigen::VectorXd margin = 3.0 * sysid::EstimateNoiseLevel(noisy.x);
      Coverage coverage;
      const sysid::Trajectory data = FittingTrajectory(noisy, spec, coverage, &margin);
      NoiseRow row;
      row.system = "Pendulum-v1 (discrete, R = " + std::to_string(steps) + ")";
      row.derivative = "none";
      row.noise = level;
      sysid::FitOptions options;
      options.time = sysid::TimeKind::kDiscrete;
      FitBoth(data, pendulum_library, options, protocol.fit_threshold, subset, pendulum_truth, row,
              rows);
    }
  }

  // Lorenz, continuous. Best-subset: supports of up to 5 terms (the default), threshold 0.1 as
  // STLSQ's, and the gate's rank tolerance.
  const KnownSystem lorenz = Lorenz();
  sysid::SubsetSelectionOptions lorenz_subset;
  lorenz_subset.threshold = 0.1;
  lorenz_subset.rank_tolerance = protocol.subset_rank_tolerance;
  for (double level : levels) {
    const sysid::Trajectory data = WithNoise(lorenz.clean, level, rng);
    for (const char* method : {"fd2", "fd4", "savgol:9:3", "savgol:25:3", "auto", "weak"}) {
      NoiseRow row;
      row.system = "Lorenz (continuous)";
      row.noise = level;
      sysid::FitOptions options;
      options.time = sysid::TimeKind::kContinuous;
      if (std::string(method) == "weak") {
        options.weak = true;
        row.derivative = "weak form";
      } else {
        options.derivative = sysid::ParseDerivativeSpec(method);
        row.derivative = method;
      }
      FitBoth(data, lorenz.library, options, 0.1, lorenz_subset, lorenz.truth, row, rows);
    }
  }
  return rows;
}

std::vector<NoiseSummaryRow> NoiseSeedStudy(int seeds) {
  struct Recipe {
    std::string name;
    double threshold, noise_threshold;
    bool subset;
  };
  const std::vector<std::pair<std::string, KnownSystem>> systems = {
      {"Lorenz", Lorenz()}, {"forced oscillator", ForcedOscillator()}};
  std::vector<NoiseSummaryRow> out;
  for (const auto& [name, system] : systems) {
    const bool lorenz = name == "Lorenz";
    const std::vector<Recipe> recipes = {
        {"STLSQ 0.1", 0.1, 0.0, false},
        {lorenz ? "STLSQ 0.5 + 3 SE" : "STLSQ 0.1 + 3 SE", lorenz ? 0.5 : 0.1, 3.0, false},
        {"best-subset", 0.1, 0.0, true}};
    sysid::SubsetSelectionOptions subset;
    subset.threshold = 0.1;
    for (double level : {0.01, 0.05, 0.1, 0.2}) {
      // The same draws for every method and recipe.
      std::vector<sysid::Trajectory> draws;
      for (int d = 0; d < seeds; ++d) {
        std::mt19937_64 rng(0x5eed0000ULL + static_cast<std::uint64_t>(d));
        draws.push_back(WithNoise(system.clean, level, rng));
      }
      for (const char* method : {"auto", "weak form"}) {
        for (const Recipe& recipe : recipes) {
          NoiseSummaryRow row{name, method, recipe.name, level, seeds};
          std::vector<double> worst, frobenius;
          for (const sysid::Trajectory& data : draws) {
            sysid::FitOptions options;
            options.weak = std::string(method) == "weak form";
            options.stlsq.noise_threshold = recipe.noise_threshold;
            NoiseRow scored;
            FitRecipe(data, system.library, options, recipe.threshold, subset, system.truth,
                      recipe.subset ? "best-subset" : "paper", scored);
            if (scored.failed) continue;
            row.support_right += scored.spurious == 0 && scored.missed == 0;
            // A dropped term counts as 100% off.
            worst.push_back(scored.missed > 0 ? 1.0 : scored.worst_relative);
            frobenius.push_back(scored.relative_error);
          }
          row.draws = static_cast<int>(worst.size());
          row.worst_relative_median = Median(worst);
          row.relative_error_median = Median(frobenius);
          row.worst_relative_max = worst.empty() ? 0.0 : *std::max_element(worst.begin(), worst.end());
          row.relative_error_max =
              frobenius.empty() ? 0.0 : *std::max_element(frobenius.begin(), frobenius.end());
          out.push_back(row);
        }
      }
    }
  }
  return out;
}

namespace {

using nlohmann::json;

json Nullable(const std::optional<double>& value) { return value ? json(*value) : json(nullptr); }

std::vector<double> Values(const Eigen::VectorXd& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

// One recipe as `sindy validate --json` reports it.
json RecipeJson(const RecipeResult& recipe) {
  const ModelCheck& check = recipe.check;
  json coefficients = json::array();
  for (const CoefficientRow& row : check.coefficients) {
    coefficients.push_back({{"state", row.state},
                            {"term", row.term},
                            {"true", Nullable(row.truth)},
                            {"recovered", row.recovered}});
  }
  std::vector<double> worst;  // the worst state's error at each horizon
  for (Eigen::Index h = 0; h < check.prediction.multi_step_error.rows(); ++h) {
    worst.push_back(check.prediction.multi_step_error.row(h).maxCoeff());
  }
  return {{"recipe", recipe.name},
          {"description", recipe.description},
          {"passed", check.gate.passed},
          {"reasons", check.gate.reasons},
          {"rank_deficient", recipe.rank_deficient},
          {"rank", recipe.rank},
          {"P", check.num_parameters},
          {"P_nonzero", check.num_nonzero},
          {"max_coefficient_error", Nullable(check.max_coefficient_error)},
          {"support",
           {{"found", check.terms_found},
            {"spurious", check.terms_spurious},
            {"missed", check.terms_missed}}},
          {"one_step_error", Values(check.prediction.one_step_error)},
          {"multi_step_error", worst},
          {"valid_horizon",
           check.prediction.valid_horizon ? json(*check.prediction.valid_horizon) : json(nullptr)},
          {"coefficients", coefficients}};
}

json CoverageJson(const Coverage& coverage) {
  return {{"low", Values(coverage.low)},
          {"high", Values(coverage.high)},
          {"samples", coverage.samples},
          {"excluded", coverage.excluded},
          {"after_termination", coverage.after_termination}};
}

json EnvJson(const EnvValidation& v) {
  json env = RecipeJson(v.gated);
  env["paper_table1"] = {{"P", v.paper_parameters}, {"P_nonzero", v.paper_nonzero}};
  env["rollout_steps"] = v.rollout_steps;
  env["policy"] = v.policy;
  env["library"] = v.library_spec;
  // The prediction gate applies to the envs without an exact model only.
  env["min_horizon"] = v.gated.check.max_coefficient_error ? json(nullptr) : json(v.min_horizon);
  env["coverage"] = CoverageJson(v.gated.coverage);
  env["literal_recipe"] = RecipeJson(v.paper);
  env["literal_recipe"]["coverage"] = CoverageJson(v.paper.coverage);
  return env;
}

json AblationRowJson(const AblationRow& row) {
  json seeds = json::array();
  for (const AblationSeed& s : row.seeds) {
    seeds.push_back({{"seed", s.seed},
                     {"policy", s.policy},
                     {"passed", s.passed},
                     {"P_nonzero", s.num_nonzero},
                     {"max_coefficient_error", Nullable(s.max_coefficient_error)},
                     {"valid_horizon", s.valid_horizon ? json(*s.valid_horizon) : json(nullptr)},
                     {"horizons_evaluated", s.horizons_evaluated}});
  }
  return {{"env", row.env_id},
          {"exploration", ToString(row.exploration)},
          {"policy", row.policy},
          {"same_as_paper", row.same_as_paper},
          {"fitter", ToString(row.fitter)},
          {"passed", row.passed},
          {"seeds", row.seeds.size()},
          {"median_P_nonzero", row.median_nonzero},
          {"median_max_coefficient_error", Nullable(row.median_max_coefficient_error)},
          {"median_valid_horizon", row.median_horizon},
          {"median_never_passed", row.median_never_passed},
          {"min_valid_horizon", row.min_horizon},
          {"min_never_passed", row.min_never_passed},
          {"per_seed", seeds}};
}

}  // namespace

std::string ValidationReportJson(const std::vector<EnvValidation>& results, std::uint64_t seed) {
  nlohmann::json report = {{"passed", true}, {"seed", seed}, {"envs", nlohmann::json::object()}};
  for (const EnvValidation& v : results) {
    report["envs"][v.env_id] = EnvJson(v);
    if (!v.passed()) report["passed"] = false;
  }
  return report.dump();
}

std::string RecipeAblationJson(const std::vector<AblationRow>& rows) {
  nlohmann::json seeds = nlohmann::json::array();
  if (!rows.empty()) {
    for (const AblationSeed& s : rows.front().seeds) seeds.push_back(s.seed);
  }
  nlohmann::json out = {{"seeds", seeds}, {"rows", nlohmann::json::array()}};
  for (const AblationRow& row : rows) out["rows"].push_back(AblationRowJson(row));
  return out.dump();
}

}  // namespace validation
