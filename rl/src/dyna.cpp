#include "rl/dyna.hpp"

#include <zlib.h>

#include <algorithm>
#include <cassert>
#include <cstring>
#include <chrono>
#include <cmath>
#include <istream>
#include <limits>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "envs/protocol.hpp"
#include "integrators/rk4.hpp"
#include "rl/metrics.hpp"
#include "sysid/files.hpp"
#include "sysid/metrics.hpp"

namespace rl {

namespace {

constexpr double kBlowUp = 1e6;  // |x| beyond this ends a model rollout as non-finite
constexpr char kMagic[8] = {'S', 'I', 'N', 'D', 'Y', 'R', 'L', '4'};
// Version 3 (no update count, no MBPO state before the end marker), version 2 (no gate real steps before the end marker) and version 1 (no pending-real flag
// either) are still read.
constexpr char kMagicV3[8] = {'S', 'I', 'N', 'D', 'Y', 'R', 'L', '3'};
constexpr char kMagicV2[8] = {'S', 'I', 'N', 'D', 'Y', 'R', 'L', '2'};
constexpr char kMagicV1[8] = {'S', 'I', 'N', 'D', 'Y', 'R', 'L', '1'};

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void WriteString(std::ostream& out, const std::string& text) {
  WritePod(out, static_cast<long>(text.size()));
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
}
std::string ReadString(std::istream& in) {
  long size = 0;
  ReadPod(in, size);
  if (size < 0 || size > (1L << 30)) throw std::runtime_error("checkpoint: bad string length");
  std::string text(static_cast<std::size_t>(size), '\0');
  ReadBytes(in, text.data(), text.size());
  return text;
}
void WriteMatrixD(std::ostream& out, const Eigen::MatrixXd& m) {
  WritePod(out, static_cast<long>(m.rows()));
  WritePod(out, static_cast<long>(m.cols()));
  out.write(reinterpret_cast<const char*>(m.data()),
            static_cast<std::streamsize>(sizeof(double) * m.size()));
}
void ReadMatrixD(std::istream& in, Eigen::MatrixXd& m) {
  long rows = 0, cols = 0;
  ReadPod(in, rows);
  ReadPod(in, cols);
  if (rows < 0 || cols < 0 || rows * cols > (1L << 32)) {
    throw std::runtime_error("checkpoint: bad matrix size");
  }
  m.resize(rows, cols);
  ReadBytes(in, reinterpret_cast<char*>(m.data()), sizeof(double) * m.size());
}

}  // namespace

bool ModelRegion::Contains(const Eigen::Ref<const Eigen::VectorXd>& state) const {
  return (state.array() >= low.array()).all() && (state.array() <= high.array()).all();
}

ModelRegion DataRegion(const Eigen::MatrixXd& states, const envs::Task& task, double margin,
                       std::uint64_t seed, const sysid::SparseModel* model) {
  const int n = task.spec().state_dim();
  if (!(margin >= 0.0)) {
    throw std::invalid_argument("DataRegion: margin = " + std::to_string(margin) +
                                "; must be >= 0");
  }
  if (states.cols() != n) {
    throw std::invalid_argument("DataRegion: states have " + std::to_string(states.cols()) +
                                " columns; " + task.spec().id + " has " + std::to_string(n) +
                                " state variables");
  }
  Eigen::VectorXd low = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  Eigen::VectorXd high = -low;
  if (states.rows() > 0) {
    low = states.colwise().minCoeff().transpose();
    high = states.colwise().maxCoeff().transpose();
  }
  std::mt19937_64 rng(seed);
  Eigen::VectorXd draw(n);
  for (int k = 0; k < 1000; ++k) {
    task.SampleInitialState(rng, draw);
    low = low.cwiseMin(draw);
    high = high.cwiseMax(draw);
  }
  ModelRegion region;
  const Eigen::VectorXd width = (high - low).cwiseMax(1e-9);
  region.low = low - margin * width;
  region.high = high + margin * width;
  if (model == nullptr || states.rows() == 0) return region;
  // The controls to probe: every choice of a Discrete space, else low, middle and high.
  const envs::ActionSpace& space = task.spec().action_space;
  std::vector<Eigen::VectorXd> actions;
  if (space.type == envs::ActionType::kDiscrete) {
    for (int a = 0; a < space.num_choices; ++a) actions.push_back(Eigen::VectorXd::Constant(1, a));
  } else {
    actions = {space.low, 0.5 * (space.low + space.high), space.high};
  }
  Eigen::VectorXd control(1);
  Eigen::MatrixXd jacobian(n, n);
  Eigen::VectorXd read = Eigen::VectorXd::Zero(n);  // max |∂ increment / ∂ x_j|
  for (const Eigen::VectorXd& action : actions) {
    task.ActionToControl(action, control);
    for (long k = 0; k < states.rows(); ++k) {
      const Eigen::VectorXd x = states.row(k).transpose();
      model->Jacobian(x.data(), control.data(), jacobian);
      if (model->time() == sysid::TimeKind::kDiscrete) jacobian -= Eigen::MatrixXd::Identity(n, n);
      read = read.cwiseMax(jacobian.cwiseAbs().colwise().maxCoeff().transpose());
    }
  }
  for (int j = 0; j < n; ++j) {
    if (read[j] <= 1e-9) {
      region.low[j] = -std::numeric_limits<double>::infinity();
      region.high[j] = std::numeric_limits<double>::infinity();
    }
  }
  return region;
}

const char* ToString(ModelStepStatus status) {
  switch (status) {
    case ModelStepStatus::kOk: return "ok";
    case ModelStepStatus::kLeftRegion: return "left_region";
    case ModelStepStatus::kNonFinite: return "non_finite";
    case ModelStepStatus::kAtLimit: return "at_limit";
  }
  return "?";
}
std::ostream& operator<<(std::ostream& os, ModelStepStatus status) { return os << ToString(status); }

LearnedModelEnv::LearnedModelEnv(const envs::Task& task, const sysid::SparseModel& model,
                                 ModelRegion region)
    : task_(&task), model_(&model), region_(std::move(region)) {
  const envs::EnvSpec& spec = task.spec();
  if (model.state_names() != spec.state_names) {
    std::ostringstream message;
    message << "LearnedModelEnv: the model's states (";
    for (const auto& name : model.state_names()) message << ' ' << name;
    message << " ) are not " << spec.id << "'s state variables (";
    for (const auto& name : spec.state_names) message << ' ' << name;
    message << " )";
    throw std::invalid_argument(message.str());
  }
  if (model.control_names() != std::vector<std::string>{spec.control_name}) {
    throw std::invalid_argument("LearnedModelEnv: the model's controls must be exactly '" +
                                spec.control_name + "'");
  }
  const int n = spec.state_dim();
  if (region_.low.size() != n || region_.high.size() != n) {
    throw std::invalid_argument("LearnedModelEnv: the region has the wrong dimension");
  }
  state_.setZero(n);
  next_.setZero(n);
  control_.setZero(1);
  scratch_.setZero(n);
  work_.Resize(n);
}

void LearnedModelEnv::Reset(std::mt19937_64& rng) { task_->SampleInitialState(rng, state_); }

void LearnedModelEnv::ResetToState(const Eigen::Ref<const Eigen::VectorXd>& state) {
  task_->CheckState(state, "LearnedModelEnv::ResetToState state");
  state_ = state;
}

void ModelStepWork::Resize(Eigen::Index n) { stages.setZero(5 * n); }

void StepModel(const sysid::SparseModel& model, const Eigen::VectorXd& x, const double* u,
               double h, ModelStepWork& work, Eigen::VectorXd& x_next) {
  assert(&x != &x_next);
  assert(work.stages.size() == 5 * x.size() && x_next.size() == x.size());
  if (model.time() == sysid::TimeKind::kDiscrete) {
    model.Evaluate(x.data(), u, x_next.data());
    return;
  }
  // The control is held over the step: every stage sees u.
  x_next = x;
  integrators::Rk4Step(static_cast<int>(x.size()), h, x_next.data(), work.stages.data(),
                       [&model, u](integrators::Rk4Stage, const double* state, double* dxdt) {
                         model.Evaluate(state, u, dxdt);
                         return true;
                       });
}

ModelStepStatus LearnedModelEnv::Step(const Eigen::Ref<const Eigen::VectorXd>& env_action,
                                      double& reward, bool& terminated) {
  task_->ActionToControl(env_action, control_);
  StepModel(*model_, state_, control_.data(), task_->spec().dt, work_, next_);
  if (!next_.allFinite() || next_.cwiseAbs().maxCoeff() > kBlowUp) {
    return ModelStepStatus::kNonFinite;
  }
  if (task_->StateLimitsExact()) {
    task_->ApplyStateLimits(next_);
  } else {
    scratch_ = next_;
    task_->ApplyStateLimits(next_);
    if (next_ != scratch_) return ModelStepStatus::kAtLimit;
  }
  if (!region_.Contains(next_)) return ModelStepStatus::kLeftRegion;
  reward = task_->Reward(state_, env_action, next_);
  terminated = task_->Terminated(next_);
  state_.swap(next_);
  return ModelStepStatus::kOk;
}

void LearnedModelEnv::Observe(Eigen::Ref<Eigen::VectorXd> observation) const {
  task_->Observe(state_, observation);
}

ModelGate FreeRunGate(const envs::Task& task, double min_fit_percent) {
  return [&task, min_fit_percent](const sysid::SparseModel& model,
                                  const sysid::Trajectory& data) -> GateDecision {
    const int n = task.spec().state_dim();
    std::ostringstream report;
    bool accepted = true;
    report.precision(4);
    for (std::size_t e = 0; e < data.episodes.size(); ++e) {
      const sysid::Episode& episode = data.episodes[e];
      const long samples = episode.num_samples();
      if (samples < 2) continue;
      Eigen::MatrixXd predicted(samples, n);
      predicted.row(0) = episode.x.row(0);
      long diverged_at = -1;
      ModelStepWork work;
      work.Resize(n);
      Eigen::VectorXd x(n), next(n);
      for (long k = 0; k + 1 < samples; ++k) {
        // The recorded control is the env's; step the model with it directly, over the recorded
        // interval.
        assert(episode.u.cols() == 1);  // the row's control is then contiguous
        x = predicted.row(k).transpose();
        StepModel(model, x, episode.u.row(k).data(), episode.t[k + 1] - episode.t[k], work, next);
        if (!next.allFinite() || next.cwiseAbs().maxCoeff() > kBlowUp) {
          diverged_at = k + 1;
          break;
        }
        task.ApplyStateLimits(next);
        predicted.row(k + 1) = next.transpose();
      }
      if (diverged_at >= 0) {
        accepted = false;
        report << "episode " << e << ": the free run blew up at sample " << diverged_at << "; ";
        continue;
      }
      for (int i = 0; i < n; ++i) {
        const Eigen::VectorXd measured = episode.x.col(i);
        const Eigen::VectorXd free_run = predicted.col(i);
        const double spread = measured.maxCoeff() - measured.minCoeff();
        if (spread == 0.0) {
          const double error = (measured - free_run).cwiseAbs().maxCoeff();
          if (error > 1e-6) {
            accepted = false;
            report << "episode " << e << " state " << task.spec().state_names[i]
                   << ": constant in the data but the free run departs by " << error << "; ";
          }
          continue;
        }
        const double fit = sysid::FitPercent(measured, free_run);
        report << "episode " << e << " " << task.spec().state_names[i] << " free-run fit " << fit
               << "%; ";
        if (!(fit >= min_fit_percent)) accepted = false;
      }
    }
    std::ostringstream reason;
    reason << (accepted ? "accepted" : "rejected") << " by the free-run gate (every state's fit >= "
           << min_fit_percent << "%): " << report.str();
    return GateDecision{accepted, reason.str()};
  };
}

EvaluationResult EvaluatePolicy(Agent& agent, envs::Env& env, int episodes, std::uint64_t seed) {
  EvaluationResult result;
  const int obs_dim = env.spec().observation_dim();
  Eigen::VectorXd observation(obs_dim), stored(agent.stored_action_dim()),
      action(env.spec().action_dim());
  for (int k = 0; k < episodes; ++k) {
    env.Reset(seed + static_cast<std::uint64_t>(k));
    env.Observe(observation);
    double total = 0.0;
    while (true) {
      agent.Act(observation, true, stored, action);
      const envs::StepResult step = env.Step(action, observation);
      total += step.reward;
      if (step.terminated || step.truncated) break;
    }
    result.returns.push_back(total);
  }
  // Plain sums in episode order: an Eigen reduction over the vector's heap memory would order its
  // terms by the address's alignment, so the same run could differ in the last digit.
  double sum = 0.0;
  for (const double r : result.returns) sum += r;
  result.mean = sum / static_cast<double>(result.returns.size());
  double squares = 0.0;
  for (const double r : result.returns) squares += (r - result.mean) * (r - result.mean);
  result.std = std::sqrt(squares / static_cast<double>(result.returns.size()));
  return result;
}

const char* ToString(AgentKind kind) {
  switch (kind) {
    case AgentKind::kSac: return "sac";
    case AgentKind::kDynaSindy: return "dyna-sindy";
    case AgentKind::kMbpo: return "mbpo";
  }
  return "?";
}

const char* ToString(TrainStatus status) {
  switch (status) {
    case TrainStatus::kRunning: return "running";
    case TrainStatus::kFinished: return "finished";
    case TrainStatus::kModelRejected: return "model_rejected";
    case TrainStatus::kStopped: return "stopped";
  }
  return "?";
}

std::ostream& operator<<(std::ostream& os, TrainStatus status) { return os << ToString(status); }
std::ostream& operator<<(std::ostream& os, AgentKind kind) { return os << ToString(kind); }

void DynaOptions::Validate() const {
  auto fail = [](const char* field, double value, const char* expected) {
    std::ostringstream message;
    message << "DynaOptions::" << field << " = " << value << "; must be " << expected;
    throw std::invalid_argument(message.str());
  };
  if (exploration_rollouts < 1) fail("exploration_rollouts", exploration_rollouts, ">= 1");
  if (exploration_steps < 2) fail("exploration_steps", exploration_steps, ">= 2");
  if (max_real_rollouts < -1) fail("max_real_rollouts", max_real_rollouts, ">= -1 (-1: no limit)");
  if (model_episodes_per_real < 0) {
    fail("model_episodes_per_real", model_episodes_per_real, ">= 0 (0: never)");
  }
  if (!(region_margin >= 0.0) || !std::isfinite(region_margin)) {
    fail("region_margin", region_margin, ">= 0");
  }
  exploration.Validate();
  fit_options().Validate();
  fit.subset.Validate();
}

sysid::FitOptions DynaOptions::fit_options() const {
  sysid::FitOptions options = fit;
  options.method = fit_method;
  return options;
}

void TrainOptions::Validate() const {
  auto fail = [](const char* field, double value, const char* expected) {
    std::ostringstream message;
    message << "TrainOptions::" << field << " = " << value << "; must be " << expected;
    throw std::invalid_argument(message.str());
  };
  sac.Validate();
  if (agent == AgentKind::kDynaSindy) dyna.Validate();
  if (agent == AgentKind::kMbpo) mbpo.Validate();
  if (total_steps < 1) fail("total_steps", total_steps, ">= 1");
  if (learning_starts < 0) fail("learning_starts", learning_starts, ">= 0");
  if (updates_per_step < 1) fail("updates_per_step", updates_per_step, ">= 1");
  if (train_frequency < 1) fail("train_frequency", train_frequency, ">= 1");
  if (sac.use_sde && policy_noise_correlation != 0.0) {
    fail("policy_noise_correlation", policy_noise_correlation,
         "0 with gSDE exploration (sac.use_sde: the noise is the exploration matrix's)");
  }
  if (replay_capacity < 1) fail("replay_capacity", replay_capacity, ">= 1");
  if (!(warmup_correlation >= 0.0 && warmup_correlation < 1.0)) {
    fail("warmup_correlation", warmup_correlation, "in [0, 1)");
  }
  if (!(policy_noise_correlation >= 0.0 && policy_noise_correlation < 1.0)) {
    fail("policy_noise_correlation", policy_noise_correlation, "in [0, 1)");
  }
  if (eval_interval < 1) fail("eval_interval", eval_interval, ">= 1");
  if (eval_episodes < 1) fail("eval_episodes", eval_episodes, ">= 1");
  if (return_threshold && !std::isfinite(*return_threshold)) {
    fail("return_threshold", *return_threshold, "finite");
  }
}

DynaOptions PaperDynaOptions(const envs::EnvSpec& spec) {
  const envs::EnvProtocol& protocol = envs::Protocol(spec.id);
  DynaOptions options;
  options.library = protocol.library_spec;
  options.exploration_steps = protocol.rollout_steps;
  options.exploration.kind = protocol.training_exploration;
  options.region_margin = protocol.region_margin;
  options.fit.time = sysid::TimeKind::kDiscrete;
  options.fit.stlsq.threshold = protocol.fit_threshold;
  options.fit.stlsq.alpha = protocol.fit_ridge;
  options.fit.allow_rank_deficient = true;
  options.fit.subset.max_terms = protocol.subset_max_terms;
  options.fit.subset.threshold = protocol.subset_threshold;
  options.fit.subset.rank_tolerance = protocol.subset_rank_tolerance;
  return options;
}

TrainOptions EnvTrainOptions(const envs::EnvSpec& spec, AgentKind agent) {
  TrainOptions options;
  options.agent = agent;
  options.dyna = PaperDynaOptions(spec);
  options.dyna.fit_method = DynaFitMethod::kBestSubset;
  const envs::EnvProtocol& protocol = envs::Protocol(spec.id);
  options.return_threshold = protocol.comparison_threshold;
  // The protocol's run lengths (the sweep's budgets, which leave the policy solved).
  const long steps = agent == AgentKind::kDynaSindy ? protocol.dyna_steps
                     : agent == AgentKind::kSac     ? protocol.sac_steps
                                                    : protocol.mbpo_steps;
  if (steps > 0) options.total_steps = steps;
  if (spec.id == "CartPole-v1") {
    options.sac.gamma = 0.995;
    options.sac.target_entropy = 0.7 * std::log(static_cast<double>(spec.action_space.num_choices));
  }
  if (agent == AgentKind::kMbpo) {
    // MBPO's published settings (the model and loop defaults of MbpoOptions) with G = 20 SAC
    // updates per real step; its InvertedPendulum config: epochs of 250 steps, rollouts of
    // length 1 throughout ([1, 15, 1, 1]), G = 10, target entropy −0.05 and 500 initial random
    // steps. MBPO published no config for Pendulum or MountainCar: they keep the default loop
    // (epochs of 1000 steps, the [20, 150, 1, 15] schedule, which stays at length 1 for the
    // first 20,000 steps) and the SAC baseline's 1000 warm-up steps.
    options.updates_per_step = 20;
    if (spec.id == "InvertedPendulum-v4") {
      options.mbpo.epoch_length = 250;
      options.mbpo.schedule = {1, 15, 1, 1};
      options.updates_per_step = 10;
      options.sac.target_entropy = -0.05;
      options.learning_starts = 500;
    }
  }
  if (spec.id == "MountainCarContinuous-v0" && agent == AgentKind::kDynaSindy) {
    options.warmup_correlation = 0.95;
    options.learning_starts = 5000;
    options.policy_noise_correlation = 0.9;
  }
  return options;
}

std::optional<TrainOptions> RlZooSacOptions(const envs::EnvSpec& spec) {
  TrainOptions options = EnvTrainOptions(spec, AgentKind::kSac);
  if (spec.id == "Pendulum-v1") {
    options.sac.learning_rate = 1e-3;
    options.learning_starts = 100;
    options.total_steps = 20000;  // the zoo's n_timesteps
    return options;
  }
  if (spec.id == "MountainCarContinuous-v0") {
    options.sac.learning_rate = 3e-4;
    options.sac.hidden = {64, 64};
    options.sac.batch_size = 512;
    options.sac.gamma = 0.9999;
    options.sac.tau = 0.01;
    options.sac.auto_entropy = false;
    options.sac.initial_alpha = 0.1;
    options.sac.use_sde = true;
    options.sac.log_std_init = -3.67;
    options.replay_capacity = 50000;
    options.train_frequency = 32;
    options.updates_per_step = 32;
    options.learning_starts = 0;
    options.total_steps = 50000;  // the zoo's n_timesteps
    return options;
  }
  return std::nullopt;
}

Trainer::Trainer(std::unique_ptr<envs::Env> env, const TrainOptions& options, std::uint64_t seed,
                 ModelGate gate)
    : env_(std::move(env)), options_(options), seed_(seed), gate_(std::move(gate)), rng_(seed) {
  options_.Validate();
  task_ = &env_->task();
  const envs::EnvSpec& spec = task_->spec();
  eval_env_ = envs::MakeEnv(spec.id, env_->effects());
  threshold_ = options_.return_threshold
                   ? options_.return_threshold
                   : std::optional<double>(envs::Protocol(spec.id).comparison_threshold);
  if (options_.agent == AgentKind::kMbpo && spec.action_space.type != envs::ActionType::kBox) {
    throw std::invalid_argument("--agent mbpo: " + spec.id +
                                " has discrete actions; MBPO here needs a Box action space");
  }
  if (spec.action_space.type == envs::ActionType::kDiscrete) {
    agent_ = std::make_unique<DiscreteSac>(spec.observation_dim(), spec.action_space.num_choices,
                                           options_.sac, rng_());
  } else {
    agent_ = std::make_unique<Sac>(spec.observation_dim(), spec.action_space.low,
                                   spec.action_space.high, options_.sac, rng_());
  }
  warmup_noise_ = CorrelatedUniform(spec.action_dim(), options_.warmup_correlation);
  policy_noise_ = CorrelatedUniform(spec.action_dim(), options_.policy_noise_correlation);
  replay_ = ReplayBuffer(options_.replay_capacity, spec.observation_dim(),
                         agent_->stored_action_dim());
  sindy_data_.source = "the real rollouts of dyna-sindy";
  sindy_data_.state_names = spec.state_names;
  sindy_data_.control_names = {spec.control_name};
  if (!gate_) gate_ = FreeRunGate(*task_);
  if (options_.agent == AgentKind::kMbpo) {
    // Inputs [observation; stored action], outputs [Δobservation; reward].
    GaussianEnsembleOptions ensemble = options_.mbpo.ensemble;
    ensemble.seed = rng_();
    const int obs = spec.observation_dim(), act = agent_->stored_action_dim();
    ensemble_ = std::make_unique<GaussianEnsemble>(obs + act, obs + 1, ensemble);
    rollout_length_ = RolloutLength(0, options_.mbpo.schedule);
    model_replay_ = ReplayBuffer(ModelBufferCapacity(options_.mbpo, rollout_length_), obs, act);
  }
  // Fails early on a library that does not parse.
  if (options_.agent == AgentKind::kDynaSindy) {
    (void)sysid::LibraryFromSpec(options_.dyna.library, spec.state_names, {spec.control_name});
  }
}

double Trainer::wall_seconds() const {
  return wall_before_ + (session_start_ > 0.0 ? Now() - session_start_ : 0.0);
}

namespace {
ThresholdCrossings CurveCrossings(const std::vector<CurvePoint>& curve, double threshold) {
  std::vector<double> returns;
  returns.reserve(curve.size());
  for (const CurvePoint& point : curve) returns.push_back(point.return_mean);
  return FindThresholdCrossings(returns, threshold);
}
}  // namespace

std::optional<long> Trainer::RealStepsToThreshold() const {
  if (!threshold_) return std::nullopt;
  const ThresholdCrossings crossings = CurveCrossings(curve_, *threshold_);
  if (!crossings.first_crossing) return std::nullopt;
  return curve_[*crossings.first_crossing].real_steps;
}

std::optional<long> Trainer::RealStepsToStaySolved() const {
  if (!threshold_) return std::nullopt;
  const ThresholdCrossings crossings = CurveCrossings(curve_, *threshold_);
  if (!crossings.stays_solved) return std::nullopt;
  return curve_[*crossings.stays_solved].real_steps;
}

void Trainer::Evaluate() {
  // The same start states at every checkpoint of a run: seeds derived from the run's seed.
  const std::uint64_t base = 1'000'000'007ULL + 1000ULL * seed_;
  const EvaluationResult result =
      EvaluatePolicy(*agent_, *eval_env_, options_.eval_episodes, base);
  curve_.push_back({real_steps_, model_steps_, result.mean, result.std, wall_seconds()});
  ++evaluations_;
}

void Trainer::Train() {
  if (training_steps_ < options_.learning_starts || replay_.size() < 1) return;
  if (training_steps_ % options_.train_frequency != 0) return;
  for (int k = 0; k < options_.updates_per_step; ++k) {
    if (options_.agent == AgentKind::kMbpo) {
      SampleMixed(replay_, model_replay_, options_.sac.batch_size, options_.mbpo.real_ratio, rng_,
                  real_part_, model_part_, batch_);
    } else {
      replay_.Sample(options_.sac.batch_size, rng_, batch_);
    }
    agent_->Update(batch_);
    ++updates_;
  }
}

void Trainer::TrainModelAndRollout() {
  const MbpoOptions& mbpo = options_.mbpo;
  const long n = replay_.size();
  // The ensemble's holdout needs ⌊n · fraction⌋ >= 1 sample and leaves one to train on.
  if (std::floor(n * mbpo.ensemble.holdout_fraction) < 1.0 || n < 2) return;
  const int obs = replay_.obs_dim(), act = replay_.action_dim();
  MatrixF inputs(obs + act, n), targets(obs + 1, n);
  inputs.topRows(obs) = replay_.observations();
  inputs.bottomRows(act) = replay_.actions();
  targets.topRows(obs) = replay_.next_observations() - replay_.observations();
  targets.row(obs) = replay_.rewards().transpose();
  const EnsembleTrainStats stats = ensemble_->Train(inputs, targets, mbpo.max_model_epochs);
  ++model_trainings_;
  model_epochs_ += stats.epochs;
  double elite_mse = 0.0;
  for (int e : ensemble_->elites()) elite_mse += stats.holdout_mse[e];
  model_holdout_mse_ = elite_mse / static_cast<double>(ensemble_->elites().size());

  const int epoch = static_cast<int>((training_steps_ - options_.learning_starts) /
                                     mbpo.epoch_length);
  const int length = RolloutLength(epoch, mbpo.schedule);
  if (length != rollout_length_) {
    model_replay_.Resize(ModelBufferCapacity(mbpo, length));
    rollout_length_ = length;
  }
  Sac& sac = static_cast<Sac&>(*agent_);  // the constructor refused Discrete actions
  std::normal_distribution<float> normal(0.0f, 1.0f);
  MatrixF noise;
  VectorF log_prob;
  const RolloutPolicy policy = [&](const MatrixF& states, MatrixF& actions) {
    noise.resize(act, states.cols());
    for (long i = 0; i < noise.size(); ++i) noise.data()[i] = normal(rng_);
    sac.SampleAction(states, noise, actions, log_prob);
  };
  const envs::Task& task = *task_;
  Eigen::VectorXd next_double(obs);  // reused: no allocation per transition
  const TerminationFunction terminated = [&](const Eigen::Ref<const VectorF>&,
                                             const Eigen::Ref<const VectorF>&,
                                             const Eigen::Ref<const VectorF>& next) {
    next_double = next.cast<double>();
    return task.ObservationTerminated(next_double);
  };
  // In chunks, so that the networks' activations stay small (10,000 columns: ~20 MB a layer).
  constexpr long kChunk = 10000;
  for (long done = 0; done < mbpo.rollout_batch_size; done += kChunk) {
    const int count = static_cast<int>(std::min(kChunk, mbpo.rollout_batch_size - done));
    replay_.Sample(count, rng_, starts_);
    const ModelTransitions transitions =
        BranchedRollouts(*ensemble_, starts_.observations, length, policy, terminated, rng_);
    transitions.AddTo(model_replay_);
    model_steps_ += transitions.size();
  }
}

void Trainer::AfterTrainingStep() {
  ++training_steps_;
  Train();
  if (training_steps_ % options_.eval_interval == 0) Evaluate();
}

void Trainer::RealEpisode(bool exploration, Progress& progress) {
  const envs::EnvSpec& spec = task_->spec();
  const int obs_dim = spec.observation_dim();
  env_->Reset(rng_());
  Eigen::VectorXd observation(obs_dim), next(obs_dim), stored(agent_->stored_action_dim()),
      action(spec.action_dim());
  env_->Observe(observation);
  std::vector<Eigen::VectorXd> states{env_->state()};
  std::vector<double> controls;
  double total = 0.0;
  std::optional<envs::ExplorationPolicy> policy;
  if (exploration && options_.dyna.exploration.kind != "random") {
    policy.emplace(spec, options_.dyna.exploration, rng_(), 0x64796eU);
  }
  for (int k = 0;; ++k) {
    if (options_.agent == AgentKind::kMbpo && !exploration &&
        training_steps_ >= options_.learning_starts &&
        (training_steps_ - options_.learning_starts) % options_.mbpo.model_train_interval == 0) {
      TrainModelAndRollout();
    }
    if (policy) {
      policy->Act(k, env_->state(), action);
      agent_->StoredAction(action, stored);
    } else if (exploration) {
      agent_->RandomAction(stored, action);
    } else if (training_steps_ < options_.learning_starts) {
      WarmupAction(k == 0, stored, action);
    } else {
      PolicyAction(k, observation, stored, action);
    }
    controls.push_back(task_->Control(action)[0]);
    const envs::StepResult step = env_->Step(action, next);
    ++real_steps_;
    total += step.reward;
    const bool cut = exploration && k + 1 >= options_.dyna.exploration_steps;
    // Exploration steps are real data too: they join the replay buffer (not the step budget).
    replay_.Add(observation, stored, step.reward, next, step.terminated, step.truncated || cut);
    states.push_back(env_->state());
    observation = next;
    if (!exploration) AfterTrainingStep();
    if (step.terminated || step.truncated || cut) break;
    if (!exploration && training_steps_ >= options_.total_steps) break;
  }
  if (options_.agent == AgentKind::kDynaSindy) {
    // The SINDy data: the rollout split at every transition into a clip or wall (dropped: it left
    // the smooth dynamics, e.g. MountainCar's inelastic left wall), as validation fits it.
    const long samples = static_cast<long>(states.size());
    long begin = 0;
    const auto flush = [&](long end) {  // samples begin..end (inclusive) form one episode
      if (end - begin < 1) return;
      sysid::Episode episode;
      const long rows = end - begin + 1;
      episode.t.resize(rows);
      episode.x.resize(rows, spec.state_dim());
      episode.u.resize(rows, 1);
      for (long r = 0; r < rows; ++r) {
        const long k = begin + r;
        episode.t[r] = static_cast<double>(k) * spec.dt;
        episode.x.row(r) = states[k].transpose();
        episode.u(r, 0) = controls[std::min<long>(k, samples - 2)];
      }
      episode.id = static_cast<double>(sindy_data_.episodes.size());
      sindy_data_.episodes.push_back(std::move(episode));
    };
    for (long k = 0; k + 1 < samples; ++k) {
      if (spec.AtStateLimit(states[k + 1])) {
        flush(k);
        begin = k + 1;
      }
    }
    flush(samples - 1);
  }
  if (exploration) {
    ++exploration_done_;
  } else {
    ++real_rollouts_done_;
  }
  progress.last_episode_return = total;
  progress.last_episode_real = true;
}

void Trainer::WarmupAction(bool episode_start, Eigen::Ref<Eigen::VectorXd> stored,
                           Eigen::Ref<Eigen::VectorXd> action) {
  if (options_.warmup_correlation == 0.0) {
    agent_->RandomAction(stored, action);
    return;
  }
  const envs::ActionSpace& space = task_->spec().action_space;
  if (episode_start) warmup_noise_.Start(rng_);
  const Eigen::VectorXd& unit = warmup_noise_.Next(rng_);
  if (space.type == envs::ActionType::kDiscrete) {
    action[0] = std::min(std::floor(unit[0] * space.num_choices), space.num_choices - 1.0);
  } else {
    action = space.low.array() + (space.high - space.low).array() * unit.array();
  }
  agent_->StoredAction(action, stored);
}

void Trainer::PolicyAction(int k, const Eigen::VectorXd& observation,
                           Eigen::Ref<Eigen::VectorXd> stored, Eigen::Ref<Eigen::VectorXd> action) {
  // gSDE: a new exploration matrix at the start of every training block (SB3's rollout
  // collection of train_freq steps).
  if (options_.sac.use_sde && training_steps_ % options_.train_frequency == 0) {
    agent_->ResetExplorationNoise();
  }
  if (options_.policy_noise_correlation == 0.0) {
    agent_->Act(observation, false, stored, action);
    return;
  }
  // Restarted at every episode, and at the run's first policy step (which may fall mid-episode).
  if (k == 0 || training_steps_ == options_.learning_starts) policy_noise_.Start(rng_);
  policy_noise_.Next(rng_);
  agent_->ActWithNoise(observation, policy_noise_.epsilon(), stored, action);
}

void Trainer::ModelEpisode(Progress& progress) {
  const envs::EnvSpec& spec = task_->spec();
  const int obs_dim = spec.observation_dim();
  Eigen::VectorXd observation(obs_dim), next(obs_dim), stored(agent_->stored_action_dim()),
      action(spec.action_dim());
  model_env_->Reset(rng_);
  model_env_->Observe(observation);
  double total = 0.0;
  const bool policy_acted = training_steps_ >= options_.learning_starts;
  for (int k = 0; k < env_->max_episode_steps(); ++k) {
    if (training_steps_ < options_.learning_starts) {
      WarmupAction(k == 0, stored, action);
    } else {
      PolicyAction(k, observation, stored, action);
    }
    double reward = 0.0;
    bool terminated = false;
    if (model_env_->Step(action, reward, terminated) != ModelStepStatus::kOk) {
      // The model left the data region or blew up: the transition is discarded, the episode ends
      // (the previous transition was stored as not done, so its target bootstraps).
      ++cut_episodes_;
      break;
    }
    ++model_steps_;
    total += reward;
    model_env_->Observe(next);
    const bool truncated = k + 1 >= env_->max_episode_steps();
    replay_.Add(observation, stored, reward, next, terminated, truncated);
    observation = next;
    AfterTrainingStep();
    if (terminated || training_steps_ >= options_.total_steps) break;
  }
  ++model_episodes_;
  // Only the policy's episodes count toward the next real rollout, not the warm-up's.
  if (policy_acted) ++model_episodes_since_real_;
  if (policy_acted && options_.dyna.real_when_model_solved && threshold_ && total >= *threshold_) {
    real_pending_ = true;
  }
  progress.last_episode_return = total;
  progress.last_episode_real = false;
}

void Trainer::Fit() {
  const envs::EnvSpec& spec = task_->spec();
  const sysid::Library library =
      sysid::LibraryFromSpec(options_.dyna.library, spec.state_names, {spec.control_name});
  // STLSQ or best-subset selection (sysid::FitMethod), R² from the chosen method's residuals.
  const sysid::FitResult fit = sysid::FitModel(sindy_data_, library, options_.dyna.fit_options());
  const bool subset = options_.dyna.fit_method == DynaFitMethod::kBestSubset;
  const GateDecision decision = gate_(fit.model, sindy_data_);
  std::ostringstream report;
  report << "SINDy fit (" << sysid::ToString(fit.model.time()) << " time, library "
         << options_.dyna.library << ", " << library.size() << " terms, ";
  if (subset) {
    report << "best-subset selection, supports of up to " << options_.dyna.fit.subset.max_terms
           << " terms, BIC, threshold " << options_.dyna.fit.subset.threshold;
  } else {
    report << "STLSQ threshold " << options_.dyna.fit.stlsq.threshold;
  }
  report << ") on " << fit.num_samples << " samples of "
         << sindy_data_.episodes.size() << " real episode(s), " << real_steps_
         << " real steps:\n"
         << fit.model.Equations() << "\n";
  report << "R^2:";
  for (int i = 0; i < fit.r_squared.size(); ++i) {
    report << ' ' << spec.state_names[i] << ' ' << fit.r_squared[i];
  }
  report << "\nnon-zero coefficients: " << fit.model.num_nonzero() << "\n";
  for (const std::string& warning : fit.warnings) report << "warning: " << warning << "\n";
  report << "gate: " << decision.reason << "\n";
  // The gate's steps on the real env are real steps of the run, whatever its verdict.
  real_steps_ += decision.real_steps;
  gate_real_steps_ += decision.real_steps;
  if (decision.real_steps > 0) {
    report << "the gate took " << decision.real_steps << " real steps; the run has taken "
           << real_steps_ << " real steps so far (" << gate_real_steps_ << " of them the gate's)\n";
  }
  bool use = decision.accepted;
  if (!decision.accepted) {
    if (options_.dyna.force_unvalidated) {
      report << "the model was NOT validated; training on it anyway (forced)\n";
      model_forced_ = true;
      use = true;
    } else if (model_) {
      report << "the refit was refused; training continues on the previous model\n";
    } else {
      report << "the model was refused: nothing was trained on it (force it to train anyway)\n";
      rejected_ = true;
    }
  }
  gate_report_ += report.str();
  if (!use) return;
  model_ = std::make_unique<sysid::SparseModel>(fit.model);
  const ModelRegion region = DataRegion(sindy_data_.StackedStates(), *task_,
                                        options_.dyna.region_margin, seed_, model_.get());
  model_env_ = std::make_unique<LearnedModelEnv>(*task_, *model_, region);
  std::ostringstream box;
  box << "model rollouts are cut outside the data region (margin " << options_.dyna.region_margin
      << " widths per side):";
  for (int i = 0; i < spec.state_dim(); ++i) {
    box << ' ' << spec.state_names[i] << " [" << region.low[i] << ", " << region.high[i] << "]";
  }
  gate_report_ += box.str() + "\n";
}

TrainStatus Trainer::Run(const std::atomic<bool>* should_stop,
                         const std::function<void(const Progress&)>& progress) {
  session_start_ = Now();
  Progress report;
  auto notify = [&] {
    report.real_steps = real_steps_;
    report.model_steps = model_steps_;
    report.training_steps = training_steps_;
    report.wall_seconds = wall_seconds();
    if (progress) progress(report);
  };
  while (true) {
    if (rejected_) return TrainStatus::kModelRejected;
    if (training_steps_ >= options_.total_steps) {
      if (curve_.empty() || curve_.back().real_steps != real_steps_ ||
          curve_.back().model_steps != model_steps_) {
        Evaluate();
      }
      return TrainStatus::kFinished;
    }
    if (should_stop != nullptr && should_stop->load()) return TrainStatus::kStopped;
    if (options_.agent == AgentKind::kDynaSindy &&
        exploration_done_ < options_.dyna.exploration_rollouts) {
      RealEpisode(true, report);
      if (exploration_done_ == options_.dyna.exploration_rollouts) Fit();
      notify();
      continue;
    }
    if (evaluations_ == 0) Evaluate();  // the untrained policy (after the SINDy data for Dyna)
    if (options_.agent == AgentKind::kSac || options_.agent == AgentKind::kMbpo) {
      RealEpisode(false, report);
    } else if (((options_.dyna.model_episodes_per_real > 0 &&
                 model_episodes_since_real_ >= options_.dyna.model_episodes_per_real) ||
                real_pending_) &&
               (options_.dyna.max_real_rollouts < 0 ||
                real_rollouts_done_ < options_.dyna.max_real_rollouts)) {
      RealEpisode(false, report);
      model_episodes_since_real_ = 0;
      real_pending_ = false;
      if (options_.dyna.refit) Fit();
    } else {
      ModelEpisode(report);
    }
    notify();
  }
}

void Trainer::Write(std::ostream& out) const {
  out.write(kMagic, sizeof(kMagic));
  WritePod(out, seed_);
  WritePod(out, static_cast<int>(options_.agent));
  WriteRng(out, rng_);
  agent_->Write(out);
  replay_.Write(out);
  WritePod(out, real_steps_);
  WritePod(out, model_steps_);
  WritePod(out, training_steps_);
  WritePod(out, model_episodes_);
  WritePod(out, cut_episodes_);
  WritePod(out, evaluations_);
  WritePod(out, exploration_done_);
  WritePod(out, model_episodes_since_real_);
  WritePod(out, static_cast<char>(model_forced_));
  WritePod(out, static_cast<char>(rejected_));
  WritePod(out, wall_seconds());
  WritePod(out, static_cast<long>(curve_.size()));
  for (const CurvePoint& point : curve_) WritePod(out, point);
  WriteString(out, gate_report_);
  WritePod(out, static_cast<long>(sindy_data_.episodes.size()));
  for (const sysid::Episode& episode : sindy_data_.episodes) {
    WriteMatrixD(out, episode.t);
    WriteMatrixD(out, episode.x);
    WriteMatrixD(out, episode.u);
    WritePod(out, episode.id);
  }
  WritePod(out, static_cast<char>(model_ != nullptr));
  if (model_) {
    WriteString(out, model_->ToJson());
    WriteMatrixD(out, model_env_->region().low);
    WriteMatrixD(out, model_env_->region().high);
  }
  WritePod(out, static_cast<char>(real_pending_));
  WritePod(out, real_rollouts_done_);
  WritePod(out, gate_real_steps_);
  WritePod(out, updates_);
  if (options_.agent == AgentKind::kMbpo) {
    ensemble_->Write(out);
    model_replay_.Write(out);
    WritePod(out, rollout_length_);
    WritePod(out, model_trainings_);
    WritePod(out, model_epochs_);
    WritePod(out, model_holdout_mse_);
  }
  out.write(kMagic, sizeof(kMagic));
}

namespace {
constexpr char kCheckpointMagic[8] = {'S', 'I', 'N', 'D', 'Y', 'C', 'K', '1'};
constexpr std::size_t kCheckpointHeader = sizeof(kCheckpointMagic) + 8 + 4;

std::uint32_t Crc32(std::string_view bytes) {
  uLong crc = crc32(0L, Z_NULL, 0);
  // zlib takes at most uInt bytes at a time.
  for (std::size_t at = 0; at < bytes.size();) {
    const std::size_t count = std::min<std::size_t>(bytes.size() - at, 1u << 30);
    crc = crc32(crc, reinterpret_cast<const Bytef*>(bytes.data() + at), static_cast<uInt>(count));
    at += count;
  }
  return static_cast<std::uint32_t>(crc);
}
}  // namespace

void Trainer::WriteCheckpoint(const std::filesystem::path& path) const {
  std::ostringstream body(std::ios::binary);
  Write(body);
  const std::string bytes = body.str();
  std::string file(kCheckpointMagic, sizeof(kCheckpointMagic));
  const std::uint64_t length = bytes.size();
  const std::uint32_t crc = Crc32(bytes);
  file.append(reinterpret_cast<const char*>(&length), sizeof(length));
  file.append(reinterpret_cast<const char*>(&crc), sizeof(crc));
  file.append(bytes);
  sysid::WriteFileAtomically(path, file);
}

void Trainer::ReadCheckpoint(const std::filesystem::path& path) {
  // A binary file of the tool's own: no line limit, and as large as a replay buffer gets.
  sysid::InputLimits limits;
  limits.max_bytes = std::size_t{64} << 30;
  limits.max_line_bytes = limits.max_bytes;
  const std::string file = sysid::ReadFileBounded(path, limits);
  std::string_view body = file;
  if (file.size() >= sizeof(kCheckpointMagic) &&
      std::equal(kCheckpointMagic, kCheckpointMagic + sizeof(kCheckpointMagic), file.data())) {
    if (file.size() < kCheckpointHeader) {
      throw std::runtime_error(path.string() + ": corrupt checkpoint (truncated header)");
    }
    std::uint64_t length = 0;
    std::uint32_t stored = 0;
    std::memcpy(&length, file.data() + sizeof(kCheckpointMagic), sizeof(length));
    std::memcpy(&stored, file.data() + sizeof(kCheckpointMagic) + sizeof(length), sizeof(stored));
    body = std::string_view(file).substr(kCheckpointHeader);
    if (body.size() != length) {
      throw std::runtime_error(path.string() + ": corrupt checkpoint (" +
                               std::to_string(body.size()) + " bytes of body, the header says " +
                               std::to_string(length) + "); not resumed");
    }
    const std::uint32_t computed = Crc32(body);
    if (computed != stored) {
      std::ostringstream message;
      message << path.string() << ": corrupt checkpoint (crc32 " << std::hex << computed
              << ", stored " << stored << "); not resumed";
      throw std::runtime_error(message.str());
    }
  }
  std::istringstream in(std::string(body), std::ios::binary);
  try {
    Read(in);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  }
}

void Trainer::Read(std::istream& in) {
  char magic[sizeof(kMagic)];
  ReadBytes(in, magic, sizeof(magic));
  const bool v1 = std::equal(magic, magic + sizeof(magic), kMagicV1);
  const bool v2 = std::equal(magic, magic + sizeof(magic), kMagicV2);
  const bool v3 = std::equal(magic, magic + sizeof(magic), kMagicV3);
  if (!v1 && !v2 && !v3 && !std::equal(magic, magic + sizeof(magic), kMagic)) {
    throw std::runtime_error("checkpoint: not a sindy training checkpoint");
  }
  std::uint64_t seed = 0;
  int agent = 0;
  ReadPod(in, seed);
  ReadPod(in, agent);
  if (seed != seed_ || agent != static_cast<int>(options_.agent)) {
    throw std::runtime_error("checkpoint: written by a run with another seed or agent");
  }
  ReadRng(in, rng_);
  agent_->Read(in);
  replay_.Read(in);
  ReadPod(in, real_steps_);
  ReadPod(in, model_steps_);
  ReadPod(in, training_steps_);
  ReadPod(in, model_episodes_);
  ReadPod(in, cut_episodes_);
  ReadPod(in, evaluations_);
  ReadPod(in, exploration_done_);
  ReadPod(in, model_episodes_since_real_);
  char flag = 0;
  ReadPod(in, flag);
  model_forced_ = flag != 0;
  ReadPod(in, flag);
  rejected_ = flag != 0;
  ReadPod(in, wall_before_);
  session_start_ = 0.0;
  long count = 0;
  ReadPod(in, count);
  if (count < 0 || count > 100'000'000) throw std::runtime_error("checkpoint: bad curve length");
  curve_.resize(static_cast<std::size_t>(count));
  for (CurvePoint& point : curve_) ReadPod(in, point);
  gate_report_ = ReadString(in);
  ReadPod(in, count);
  if (count < 0 || count > 100'000'000) throw std::runtime_error("checkpoint: bad episode count");
  sindy_data_.episodes.assign(static_cast<std::size_t>(count), {});
  for (sysid::Episode& episode : sindy_data_.episodes) {
    Eigen::MatrixXd t;
    ReadMatrixD(in, t);
    episode.t = t.col(0);
    ReadMatrixD(in, episode.x);
    ReadMatrixD(in, episode.u);
    ReadPod(in, episode.id);
  }
  ReadPod(in, flag);
  model_.reset();
  model_env_.reset();
  if (flag != 0) {
    model_ = std::make_unique<sysid::SparseModel>(
        sysid::SparseModel::FromJson(ReadString(in), "checkpoint"));
    ModelRegion region;
    Eigen::MatrixXd low, high;
    ReadMatrixD(in, low);
    ReadMatrixD(in, high);
    region.low = low.col(0);
    region.high = high.col(0);
    model_env_ = std::make_unique<LearnedModelEnv>(*task_, *model_, region);
  }
  real_pending_ = false;
  // Version 1 kept one SINDy episode per real rollout.
  real_rollouts_done_ =
      static_cast<long>(sindy_data_.episodes.size()) - static_cast<long>(exploration_done_);
  if (!v1) {
    ReadPod(in, flag);
    real_pending_ = flag != 0;
    ReadPod(in, real_rollouts_done_);
  }
  gate_real_steps_ = 0;  // versions 1 and 2 did not count the gate's steps
  if (!v1 && !v2) ReadPod(in, gate_real_steps_);
  updates_ = 0;  // versions 1 to 3 did not count the updates (nor knew MBPO)
  if (!v1 && !v2 && !v3) {
    ReadPod(in, updates_);
    if (options_.agent == AgentKind::kMbpo) {
      ensemble_->Read(in);
      model_replay_.Read(in);
      ReadPod(in, rollout_length_);
      ReadPod(in, model_trainings_);
      ReadPod(in, model_epochs_);
      ReadPod(in, model_holdout_mse_);
    }
  }
  ReadBytes(in, magic, sizeof(magic));
  const char* end = v1 ? kMagicV1 : v2 ? kMagicV2 : v3 ? kMagicV3 : kMagic;
  if (!std::equal(magic, magic + sizeof(magic), end)) {
    throw std::runtime_error("checkpoint: corrupt (the end marker is missing)");
  }
}

}  // namespace rl
