// Tests of rl/dyna.hpp: the learned-model env against the true env, the model step, the data
// region and the rollout cut-off, the validation gate, checkpoint/resume, the per-env defaults
// read from envs::Protocol, and (integration) Dyna-SINDy on Pendulum beating the random policy on
// the real env.
#include "rl/dyna.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <map>
#include <memory>
#include <sstream>

#include "envs/protocol.hpp"
#include "integrators/rk4.hpp"
#include "sysid/metrics.hpp"
#include "test_util.hpp"

namespace {

// The exact discrete model of an env, from its TrueModel terms, optionally with one coefficient
// scaled (a wrong model).
sysid::SparseModel TrueSparseModel(const envs::Task& task, const std::string& wrong_term = "",
                                   double factor = 1.0) {
  const envs::EnvSpec& spec = task.spec();
  std::vector<std::string> terms;
  std::map<std::string, int> index;
  for (const envs::TrueTerm& t : task.TrueModel()) {
    if (!index.count(t.term)) {
      index[t.term] = static_cast<int>(terms.size());
      terms.push_back(t.term);
    }
  }
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(static_cast<long>(terms.size()), spec.state_dim());
  for (const envs::TrueTerm& t : task.TrueModel()) {
    const int column = static_cast<int>(
        std::find(spec.state_names.begin(), spec.state_names.end(), t.state) -
        spec.state_names.begin());
    xi(index[t.term], column) = t.coefficient * (t.term == wrong_term ? factor : 1.0);
  }
  return sysid::SparseModel(sysid::TimeKind::kDiscrete, spec.dt, spec.state_names,
                            {spec.control_name}, sysid::Library::FromStrings(terms), xi);
}

rl::ModelRegion Unbounded(int n) {
  rl::ModelRegion region;
  region.low = Eigen::VectorXd::Constant(n, -1e300);
  region.high = Eigen::VectorXd::Constant(n, 1e300);
  return region;
}

// A fast configuration for tests: small networks, short evaluations.
rl::TrainOptions SmallOptions(const envs::EnvSpec& spec) {
  rl::TrainOptions options;
  options.sac.hidden = {64, 64};
  options.sac.batch_size = 128;
  options.dyna = rl::PaperDynaOptions(spec);
  options.total_steps = 3000;
  options.learning_starts = 200;
  options.eval_interval = 1000;
  options.eval_episodes = 5;
  return options;
}

// Tiny networks and evaluations for the checkpoint tests: the point is the bookkeeping.
rl::TrainOptions TinyOptions(const envs::EnvSpec& spec, long total_steps, long learning_starts,
                             long eval_interval) {
  rl::TrainOptions options = SmallOptions(spec);
  options.total_steps = total_steps;
  options.learning_starts = learning_starts;
  options.eval_interval = eval_interval;
  options.eval_episodes = 2;
  options.sac.hidden = {16, 16};
  options.sac.batch_size = 32;
  return options;
}

// MBPO at test scale: small networks and ensemble, 300 start states per rollout round.
rl::TrainOptions TinyMbpoOptions(const envs::EnvSpec& spec, long total_steps) {
  rl::TrainOptions options = TinyOptions(spec, total_steps, 100, 350);
  options.agent = rl::AgentKind::kMbpo;
  options.updates_per_step = 2;
  options.mbpo.rollout_batch_size = 300;
  options.mbpo.ensemble.members = 3;
  options.mbpo.ensemble.elites = 2;
  options.mbpo.ensemble.hidden = {16, 16};
  options.mbpo.ensemble.weight_decay = {};
  options.mbpo.max_model_epochs = 5;
  return options;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(dyna)

// With the exact model, a model step is the env's step away from the speed clip (the same
// arithmetic up to summation order: 1e-12), with the same reward and observation.
BOOST_AUTO_TEST_CASE(model_env_with_the_true_model_reproduces_the_env) {
  auto env = envs::MakeEnv("pendulum");
  const sysid::SparseModel model = TrueSparseModel(env->task());
  rl::LearnedModelEnv model_env(env->task(), model, Unbounded(2));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> uniform(-2.0, 2.0);
  env->Reset(std::uint64_t{5});
  model_env.ResetToState(env->state());
  Eigen::VectorXd obs_env(3), obs_model(3), action(1);
  for (int k = 0; k < 50; ++k) {
    action[0] = uniform(rng);
    const envs::StepResult truth = env->Step(action, obs_env);
    double reward = 0.0;
    bool terminated = true;
    BOOST_REQUIRE(model_env.Step(action, reward, terminated) == rl::ModelStepStatus::kOk);
    if (std::abs(env->state()[1]) >= 8.0) break;  // the clip is outside the fitted model
    BOOST_TEST((model_env.state() - env->state()).cwiseAbs().maxCoeff() < 1e-9);
    BOOST_TEST(std::abs(reward - truth.reward) < 1e-9);
    BOOST_TEST(terminated == truth.terminated);
    model_env.Observe(obs_model);
    BOOST_TEST((obs_model - obs_env).cwiseAbs().maxCoeff() < 1e-6);  // float32 observations
  }
}

BOOST_AUTO_TEST_CASE(data_region_is_the_data_and_reset_box_widened_by_the_margin) {
  const envs::Task& task = envs::GetTask("pendulum");
  Eigen::MatrixXd states(3, 2);
  states << 0.0, -2.0, 4.0, 0.5, 1.0, 3.0;  // theta in [0, 4], theta_dot in [-2, 3]
  const rl::ModelRegion region = rl::DataRegion(states, task, 0.5);
  // The reset box theta ~ U(−π, π), theta_dot ~ U(−1, 1) lies inside the data's theta_dot range
  // but extends theta to about [−π, 4]: 1000 draws come within ~0.02 of −π.
  BOOST_TEST(std::abs(region.low[0] - (-M_PI - 0.5 * (4.0 + M_PI))) < 0.05);
  BOOST_TEST(std::abs(region.high[0] - (4.0 + 0.5 * (4.0 + M_PI))) < 0.05);
  BOOST_TEST(region.low[1] == -2.0 - 0.5 * 5.0);
  BOOST_TEST(region.high[1] == 3.0 + 0.5 * 5.0);
  BOOST_TEST(region.Contains(Eigen::Vector2d(0.0, 5.4)));
  BOOST_TEST(!region.Contains(Eigen::Vector2d(0.0, 5.6)));
  BOOST_CHECK_EXCEPTION(rl::DataRegion(states, task, -1.0), std::invalid_argument,
                        test_util::MessageContains("margin"));
}

// A model whose gravity term is 20 times too large spins the pendulum up: the rollout is cut at
// the first state outside the region and the state is left at the last trusted one.
BOOST_AUTO_TEST_CASE(rollout_is_cut_when_the_state_leaves_the_data_region) {
  const envs::Task& task = envs::GetTask("pendulum");
  const sysid::SparseModel wrong = TrueSparseModel(task, "sin(theta)", 20.0);
  rl::ModelRegion region;
  region.low = Eigen::Vector2d(-4.0, -3.0);
  region.high = Eigen::Vector2d(4.0, 3.0);
  rl::LearnedModelEnv model_env(task, wrong, region);
  model_env.ResetToState(Eigen::Vector2d(0.5, 0.0));
  double reward = 0.0;
  bool terminated = false;
  rl::ModelStepStatus status = rl::ModelStepStatus::kOk;
  int steps = 0;
  for (; steps < 200 && status == rl::ModelStepStatus::kOk; ++steps) {
    const Eigen::VectorXd before = model_env.state();
    status = model_env.Step(Eigen::VectorXd::Zero(1), reward, terminated);
    if (status != rl::ModelStepStatus::kOk) {
      BOOST_TEST((model_env.state() - before).norm() == 0.0);
    }
    BOOST_TEST(region.Contains(model_env.state()));
  }
  BOOST_TEST(status == rl::ModelStepStatus::kLeftRegion);
  BOOST_TEST(steps < 50);  // 15·20 rad/s² from 0.5 rad leaves |θ̇| < 3 within a few steps

  // A model that multiplies theta_dot by 10 each step blows up: non-finite or beyond 1e6.
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(2, 2);
  xi(0, 0) = 1.0;
  xi(1, 1) = 10.0;
  const sysid::SparseModel exploding(sysid::TimeKind::kDiscrete, 0.05, {"theta", "theta_dot"},
                                     {"torque"}, sysid::Library::FromStrings({"theta", "theta_dot"}),
                                     xi);
  // Pendulum clips theta_dot at ±8, so the explosion must be in theta: use theta' = 10 theta.
  xi.setZero();
  xi(0, 0) = 10.0;
  xi(1, 1) = 1.0;
  const sysid::SparseModel exploding_theta(sysid::TimeKind::kDiscrete, 0.05,
                                           {"theta", "theta_dot"}, {"torque"},
                                           sysid::Library::FromStrings({"theta", "theta_dot"}), xi);
  rl::LearnedModelEnv blow_up(task, exploding_theta, Unbounded(2));
  blow_up.ResetToState(Eigen::Vector2d(1.0, 0.0));
  status = rl::ModelStepStatus::kOk;
  for (steps = 0; steps < 20 && status == rl::ModelStepStatus::kOk; ++steps) {
    status = blow_up.Step(Eigen::VectorXd::Zero(1), reward, terminated);
  }
  BOOST_TEST(status == rl::ModelStepStatus::kNonFinite);
  BOOST_TEST(steps == 7);  // 10⁷ > 1e6 at the 7th step
  (void)exploding;
}

// InvertedPendulum's joint limits are approximated by a clamp (MuJoCo's soft limits push back), so
// a model step that reaches the slider's ±1 m ends the episode as at_limit; MountainCar's left
// wall is exact (Gymnasium zeroes the speed there), so stepping into it is an ordinary step.
BOOST_AUTO_TEST_CASE(model_step_at_an_approximated_joint_limit_ends_the_episode) {
  const envs::Task& ip = envs::GetTask("invertedpendulum");
  BOOST_TEST(!ip.StateLimitsExact());
  const envs::EnvSpec& spec = ip.spec();
  // x[k+1] = x + 0.04 x_dot, other states held: a cart coasting at 4.5 m/s, 0.18 m per step.
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(4, 4);
  xi(0, 0) = 1.0;
  xi(2, 0) = 0.04;
  xi(1, 1) = 1.0;
  xi(2, 2) = 1.0;
  xi(3, 3) = 1.0;
  const std::vector<std::string> terms = {spec.state_names[0], spec.state_names[1],
                                          spec.state_names[2], spec.state_names[3]};
  const sysid::SparseModel coasting(sysid::TimeKind::kDiscrete, spec.dt, spec.state_names,
                                    {spec.control_name}, sysid::Library::FromStrings(terms), xi);
  rl::LearnedModelEnv model_env(ip, coasting, Unbounded(4));
  Eigen::VectorXd start = Eigen::VectorXd::Zero(4);
  start[2] = 4.5;  // x_dot
  model_env.ResetToState(start);
  double reward = 0.0;
  bool terminated = false;
  rl::ModelStepStatus status = rl::ModelStepStatus::kOk;
  int steps = 0;
  for (; steps < 10 && status == rl::ModelStepStatus::kOk; ++steps) {
    status = model_env.Step(Eigen::VectorXd::Zero(1), reward, terminated);
  }
  BOOST_TEST(status == rl::ModelStepStatus::kAtLimit);
  BOOST_TEST(steps == 6);  // x = 0.18 k: 0.9 after 5 steps, 1.08 > 1 at the 6th
  BOOST_TEST(std::abs(model_env.state()[0] - 0.9) < 1e-12);  // the last trusted state

  const envs::Task& car = envs::GetTask("mountaincar");
  BOOST_TEST(car.StateLimitsExact());
  const sysid::SparseModel exact = TrueSparseModel(car);
  rl::LearnedModelEnv car_env(car, exact, Unbounded(2));
  car_env.ResetToState(Eigen::Vector2d(-1.19, -0.05));  // heading into the wall at -1.2
  BOOST_TEST(car_env.Step(Eigen::VectorXd::Zero(1), reward, terminated) == rl::ModelStepStatus::kOk);
  BOOST_TEST(car_env.state()[0] == -1.2);
  BOOST_TEST(car_env.state()[1] == 0.0);
}

// Fine-tuning: with real_when_model_solved and a threshold every model episode reaches, the first
// policy episode on the model triggers a real rollout, and max_real_rollouts caps them: Pendulum
// episodes last 200 steps, so the real steps are the 20 of SINDy data plus 200 per real rollout.
BOOST_AUTO_TEST_CASE(real_rollouts_when_the_model_is_solved_are_capped) {
  auto env = envs::MakeEnv("pendulum");
  for (const int cap : {1, 2}) {
    rl::TrainOptions options = TinyOptions(env->spec(), 2000, 200, 1000);
    options.return_threshold = -1e9;  // every episode "solves" the model
    options.dyna.real_when_model_solved = true;
    options.dyna.max_real_rollouts = cap;
    rl::Trainer trainer(envs::MakeEnv("pendulum"), options, 2);
    BOOST_REQUIRE(trainer.Run() == rl::TrainStatus::kFinished);
    BOOST_TEST(trainer.real_steps() == 20 + 200 * cap);
    BOOST_TEST(trainer.sindy_data().episodes.size() >= static_cast<std::size_t>(1 + cap));  // split at clips
  }
}

// The free-run gate accepts the exact model and refuses one with the wrong gravity, naming the fit.
BOOST_AUTO_TEST_CASE(free_run_gate_refuses_a_wrong_model) {
  auto env = envs::MakeEnv("pendulum");
  const envs::Task& task = env->task();
  sysid::Trajectory data;
  data.state_names = task.spec().state_names;
  data.control_names = {task.spec().control_name};
  sysid::Episode episode;
  const int n = 40;
  episode.t.resize(n + 1);
  episode.x.resize(n + 1, 2);
  episode.u.resize(n + 1, 1);
  env->Reset(std::uint64_t{2});
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> uniform(-2.0, 2.0);
  for (int k = 0; k <= n; ++k) {
    episode.t[k] = 0.05 * k;
    episode.x.row(k) = env->state().transpose();
    const Eigen::VectorXd action = Eigen::VectorXd::Constant(1, uniform(rng));
    episode.u(k, 0) = task.Control(action)[0];
    if (k < n) env->Step(action);
  }
  data.episodes.push_back(episode);
  const rl::ModelGate gate = rl::FreeRunGate(task, 90.0);
  const rl::GateDecision good = gate(TrueSparseModel(task), data);
  BOOST_TEST(good.accepted, good.reason);
  const sysid::SparseModel wrong = TrueSparseModel(task, "sin(theta)", -1.0);
  const rl::GateDecision bad = gate(wrong, data);
  BOOST_TEST(!bad.accepted);
  BOOST_TEST(bad.reason.find("rejected") != std::string::npos, bad.reason);
  BOOST_TEST(bad.reason.find("free-run fit") != std::string::npos, bad.reason);
  // The fit it names is sysid::FitPercent of the free run (the one definition validation scores
  // with too), printed to 4 digits.
  Eigen::MatrixXd free_run(n + 1, 2);
  free_run.row(0) = episode.x.row(0);
  rl::ModelStepWork work;
  work.Resize(2);
  Eigen::VectorXd x(2), next(2);
  for (int k = 0; k < n; ++k) {
    x = free_run.row(k).transpose();
    rl::StepModel(wrong, x, episode.u.row(k).data(), 0.05, work, next);
    task.ApplyStateLimits(next);
    free_run.row(k + 1) = next.transpose();
  }
  const Eigen::VectorXd measured = episode.x.col(0), predicted = free_run.col(0);
  std::ostringstream expected;
  expected.precision(4);
  expected << "theta free-run fit " << sysid::FitPercent(measured, predicted) << "%";
  BOOST_TEST(bad.reason.find(expected.str()) != std::string::npos,
             bad.reason << " (expected " << expected.str() << ")");
}

// A continuous model is stepped by one RK4 step of h with the control held at every stage
// (integrators::Rk4Step): for x' = −2x + u the step from x is the RK4 factor
// 1 + z + z²/2 + z³/6 + z⁴/24 (z = −2h) times x, plus the same step's response to the held u.
BOOST_AUTO_TEST_CASE(continuous_model_steps_by_one_rk4_step_with_the_control_held) {
  const Eigen::MatrixXd xi = (Eigen::MatrixXd(2, 1) << -2.0, 1.0).finished();
  const sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.0, {"x"}, {"u"},
                                 sysid::Library::FromStrings({"x", "u"}), xi);
  rl::ModelStepWork work;
  work.Resize(1);
  const Eigen::VectorXd x = Eigen::VectorXd::Constant(1, 0.8);
  Eigen::VectorXd next(1);
  const double u = 0.5, h = 0.1;
  rl::StepModel(model, x, &u, h, work, next);
  double expected = 0.8;
  double stages[5];
  integrators::Rk4Step(1, h, &expected, stages,
                       [u](integrators::Rk4Stage, const double* s, double* d) {
                         d[0] = -2.0 * s[0] + u;
                         return true;
                       });
  BOOST_TEST(next[0] == expected);
  // x' = −2x + u from 0.8 with u = 0.5: x(h) = 0.25 + 0.55 e^(−2h), to RK4's 0.55 z⁵/120 ≈ 1.5e-6.
  BOOST_TEST(std::abs(next[0] - (0.25 + 0.55 * std::exp(-0.2))) < 1e-5);
}

// A gate that refuses stops the run before any model step, with the reason in the report; forcing
// trains anyway and says so.
BOOST_AUTO_TEST_CASE(trainer_refuses_an_unvalidated_model_unless_forced) {
  const rl::ModelGate refuse = [](const sysid::SparseModel&, const sysid::Trajectory&) {
    return rl::GateDecision{false, "test gate: refused"};
  };
  auto env = envs::MakeEnv("pendulum");
  rl::TrainOptions options = SmallOptions(env->spec());
  options.total_steps = 300;
  rl::Trainer refused(envs::MakeEnv("pendulum"), options, 1, refuse);
  BOOST_TEST(refused.Run() == rl::TrainStatus::kModelRejected);
  BOOST_TEST(refused.model_steps() == 0);
  BOOST_TEST(refused.real_steps() == 20);  // only the exploration rollout
  BOOST_TEST(refused.gate_report().find("test gate: refused") != std::string::npos);
  BOOST_TEST(refused.gate_report().find("nothing was trained") != std::string::npos);

  options.dyna.force_unvalidated = true;
  rl::Trainer forced(envs::MakeEnv("pendulum"), options, 1, refuse);
  BOOST_TEST(forced.Run() == rl::TrainStatus::kFinished);
  BOOST_TEST(forced.model_forced());
  BOOST_TEST(forced.model_steps() == 300);
  BOOST_TEST(forced.gate_report().find("NOT validated") != std::string::npos);
}

// The steps a gate takes on the real env (GateDecision::real_steps) are real steps of the run, at
// every fit (refits included), whatever the verdict: a run whose gate takes kGateSteps per call
// runs exactly as one whose gate takes none (the gate draws no random number), its real steps and
// every curve point shifted by the gate's steps so far, the first point by one call's, and the
// real steps to threshold with them; a checkpoint keeps the count.
BOOST_AUTO_TEST_CASE(the_gates_real_steps_are_real_steps_of_the_run) {
  constexpr long kGateSteps = 500;  // what the fake gate reports per call
  const auto counting_gate = [](long steps, std::shared_ptr<int> calls) -> rl::ModelGate {
    return [steps, calls](const sysid::SparseModel&, const sysid::Trajectory&) {
      ++*calls;
      return rl::GateDecision{true, "test gate: accepted", steps};
    };
  };
  auto env = envs::MakeEnv("pendulum");
  rl::TrainOptions options = TinyOptions(env->spec(), 1200, 100, 400);
  options.dyna.model_episodes_per_real = 2;  // real rollouts, each followed by a refit
  options.dyna.refit = true;
  options.return_threshold = -1e9;           // the first evaluation reaches it
  auto free_calls = std::make_shared<int>(0), calls = std::make_shared<int>(0);
  rl::Trainer free(envs::MakeEnv("pendulum"), options, 7, counting_gate(0, free_calls));
  rl::Trainer gated(envs::MakeEnv("pendulum"), options, 7, counting_gate(kGateSteps, calls));
  BOOST_REQUIRE(free.Run() == rl::TrainStatus::kFinished);
  BOOST_REQUIRE(gated.Run() == rl::TrainStatus::kFinished);
  BOOST_TEST(*calls > 1);  // the first fit and at least one refit
  BOOST_TEST(*calls == *free_calls);
  BOOST_TEST(free.gate_real_steps() == 0);
  BOOST_TEST(gated.gate_real_steps() == kGateSteps * *calls);
  BOOST_TEST(gated.real_steps() == free.real_steps() + gated.gate_real_steps());
  BOOST_TEST(gated.real_steps() >= gated.gate_real_steps());
  BOOST_TEST(gated.model_steps() == free.model_steps());
  // A refit after the last real rollout, once the budget is spent, takes its gate's steps after
  // the last evaluation: the run then ends with one more evaluation of the same policy, at the
  // final real-step count.
  BOOST_REQUIRE(gated.curve().size() >= free.curve().size());
  BOOST_REQUIRE(gated.curve().size() <= free.curve().size() + 1);
  if (gated.curve().size() > free.curve().size()) {
    const rl::CurvePoint& last = gated.curve().back();
    const rl::CurvePoint& before = gated.curve()[gated.curve().size() - 2];
    BOOST_TEST(last.real_steps == before.real_steps + kGateSteps);
    BOOST_TEST(last.model_steps == before.model_steps);
    BOOST_TEST(last.return_mean == before.return_mean);
  }
  const long r = options.dyna.exploration_steps;
  BOOST_TEST(gated.curve()[0].real_steps == r + kGateSteps);
  for (std::size_t i = 0; i < free.curve().size(); ++i) {
    const long shift = gated.curve()[i].real_steps - free.curve()[i].real_steps;
    BOOST_TEST(shift >= kGateSteps);
    BOOST_TEST(shift % kGateSteps == 0);
    BOOST_TEST(gated.curve()[i].return_mean == free.curve()[i].return_mean);
  }
  BOOST_TEST(gated.curve().back().real_steps == gated.real_steps());
  BOOST_TEST(*gated.RealStepsToThreshold() == r + kGateSteps);
  // Every evaluation reaches −1e9: the run stays solved from its first one.
  BOOST_TEST(*gated.RealStepsToStaySolved() == r + kGateSteps);
  BOOST_TEST(gated.gate_report().find("the gate took 500 real steps") != std::string::npos);

  // Stopped after the fit and resumed from a checkpoint: the same count.
  std::atomic<bool> stop{false};
  int episodes = 0;
  rl::Trainer first(envs::MakeEnv("pendulum"), options, 7, counting_gate(kGateSteps, calls));
  BOOST_REQUIRE(first.Run(&stop, [&](const rl::Progress&) { stop = ++episodes == 3; }) ==
                rl::TrainStatus::kStopped);
  BOOST_TEST(first.gate_real_steps() == kGateSteps);
  std::stringstream checkpoint;
  first.Write(checkpoint);
  rl::Trainer second(envs::MakeEnv("pendulum"), options, 7, counting_gate(kGateSteps, calls));
  second.Read(checkpoint);
  BOOST_TEST(second.gate_real_steps() == kGateSteps);
  BOOST_REQUIRE(second.Run() == rl::TrainStatus::kFinished);
  BOOST_TEST(second.gate_real_steps() == gated.gate_real_steps());
  BOOST_TEST(second.real_steps() == gated.real_steps());
}

// Stopping at an episode boundary, checkpointing and resuming in a fresh Trainer gives exactly the
// curve of the uninterrupted run (wall times aside).
BOOST_AUTO_TEST_CASE(resume_from_a_checkpoint_matches_the_uninterrupted_run) {
  auto env = envs::MakeEnv("pendulum");
  rl::TrainOptions options = TinyOptions(env->spec(), 1200, 100, 400);
  options.dyna.model_episodes_per_real = 2;  // real rollouts too
  rl::Trainer whole(envs::MakeEnv("pendulum"), options, 7);
  BOOST_REQUIRE(whole.Run() == rl::TrainStatus::kFinished);

  std::atomic<bool> stop{false};
  int episodes = 0;
  rl::Trainer first(envs::MakeEnv("pendulum"), options, 7);
  const auto status = first.Run(&stop, [&](const rl::Progress&) {
    if (++episodes == 3) stop = true;
  });
  BOOST_REQUIRE(status == rl::TrainStatus::kStopped);
  std::stringstream checkpoint;
  first.Write(checkpoint);
  rl::Trainer second(envs::MakeEnv("pendulum"), options, 7);
  second.Read(checkpoint);
  BOOST_REQUIRE(second.Run() == rl::TrainStatus::kFinished);

  BOOST_TEST(second.real_steps() == whole.real_steps());
  BOOST_TEST(second.model_steps() == whole.model_steps());
  BOOST_REQUIRE(second.curve().size() == whole.curve().size());
  for (std::size_t i = 0; i < whole.curve().size(); ++i) {
    BOOST_TEST(second.curve()[i].real_steps == whole.curve()[i].real_steps);
    BOOST_TEST(second.curve()[i].return_mean == whole.curve()[i].return_mean);
    BOOST_TEST(second.curve()[i].return_std == whole.curve()[i].return_std);
  }
  BOOST_TEST(whole.real_steps() > 20);  // the periodic real rollouts happened

  std::stringstream foreign;
  first.Write(foreign);
  rl::Trainer other_seed(envs::MakeEnv("pendulum"), options, 8);
  BOOST_CHECK_EXCEPTION(other_seed.Read(foreign), std::runtime_error,
                        test_util::MessageContains("another seed"));
}

// The same for CartPole with the balance exploration and correlated warm-up (the Discrete ⌊n u⌋
// branch), stopped inside the warm-up: the warm-up noise restarts at every episode, so a
// checkpoint at an episode boundary needs none of its state.
BOOST_AUTO_TEST_CASE(resume_matches_with_balance_exploration_and_correlated_warmup) {
  auto env = envs::MakeEnv("cartpole");
  rl::TrainOptions options = TinyOptions(env->spec(), 900, 400, 300);
  options.warmup_correlation = 0.9;
  options.dyna.force_unvalidated = true;
  rl::Trainer whole(envs::MakeEnv("cartpole"), options, 4);
  BOOST_REQUIRE(whole.Run() == rl::TrainStatus::kFinished);
  std::atomic<bool> stop{false};
  long stopped_at = 0;
  rl::Trainer first(envs::MakeEnv("cartpole"), options, 4);
  BOOST_REQUIRE(first.Run(&stop, [&](const rl::Progress& p) {
    if (p.model_steps > 50) {
      stop = true;
      stopped_at = p.model_steps;
    }
  }) == rl::TrainStatus::kStopped);
  BOOST_TEST(stopped_at < options.learning_starts);  // inside the warm-up
  std::stringstream checkpoint;
  first.Write(checkpoint);
  rl::Trainer second(envs::MakeEnv("cartpole"), options, 4);
  second.Read(checkpoint);
  BOOST_REQUIRE(second.Run() == rl::TrainStatus::kFinished);
  BOOST_REQUIRE(second.curve().size() == whole.curve().size());
  for (std::size_t i = 0; i < whole.curve().size(); ++i) {
    BOOST_TEST(second.curve()[i].model_steps == whole.curve()[i].model_steps);
    BOOST_TEST(second.curve()[i].return_mean == whole.curve()[i].return_mean);
  }
  BOOST_TEST(whole.sindy_data().episodes[0].num_samples() == 31);  // balance: no early fall
}

// Integration: 20 real steps of SINDy data, then 10⁴ steps of SAC (64 × 64) on the learned model
// only. On the real env the deterministic policy must clearly beat uniformly random actions on the
// same start states: random play scores about −1200 per episode (the spread over 10 episodes is
// ~300), a swing-up policy above −400 (seeds 1 to 6 gave −100 to −200 when this was written); the
// test asks for the trained mean to be 600 better than the random mean.
BOOST_AUTO_TEST_CASE(dyna_sindy_on_pendulum_beats_the_random_policy) {
  auto env = envs::MakeEnv("pendulum");
  rl::TrainOptions options = SmallOptions(env->spec());
  options.total_steps = 10000;
  options.learning_starts = 500;
  options.eval_interval = 10000;
  options.eval_episodes = 10;
  const std::uint64_t seed = 1;
  rl::Trainer trainer(envs::MakeEnv("pendulum"), options, seed);
  const rl::TrainStatus status = trainer.Run();
  BOOST_TEST_MESSAGE(trainer.gate_report());
  BOOST_REQUIRE(status == rl::TrainStatus::kFinished);
  BOOST_TEST(trainer.real_steps() == 20);
  BOOST_TEST(trainer.model_steps() == 10000);
  BOOST_TEST(!trainer.model_forced());

  // The random policy on the evaluation start states.
  auto eval_env = envs::MakeEnv("pendulum");
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> uniform(-2.0, 2.0);
  double random_total = 0.0;
  const std::uint64_t base = 1'000'000'007ULL + 1000ULL * seed;
  for (int k = 0; k < 10; ++k) {
    eval_env->Reset(base + k);
    envs::StepResult step;
    do {
      step = eval_env->Step(Eigen::VectorXd::Constant(1, uniform(rng)));
      random_total += step.reward;
    } while (!step.truncated);
  }
  const double random_mean = random_total / 10;
  const double trained = trainer.curve().back().return_mean;
  BOOST_TEST_MESSAGE("random " << random_mean << ", trained " << trained << ", cut episodes "
                               << trainer.cut_episodes() << " of " << trainer.model_episodes());
  BOOST_TEST(trained > random_mean + 600.0, "trained " << trained << " random " << random_mean);
}

// A CartPole model of the form SINDy finds (linearised about upright, Euler steps of 0.02 s):
// only x[k+1] = x + 0.02 x_dot reads x, and its increment does not, so x is left unbounded; every
// other state stays bounded by the widened data box.
BOOST_AUTO_TEST_CASE(data_region_leaves_the_states_the_model_does_not_read_unbounded) {
  const envs::Task& task = envs::GetTask("cartpole");
  const envs::EnvSpec& spec = task.spec();  // states x, x_dot, theta, theta_dot; control force
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(5, 4);  // terms x, x_dot, theta, theta_dot, force
  xi(0, 0) = 1.0;
  xi(1, 0) = 0.02;
  xi(1, 1) = 1.0;
  xi(2, 1) = -0.0143;
  xi(4, 1) = 0.0195;
  xi(2, 2) = 1.0;
  xi(3, 2) = 0.02;
  xi(3, 3) = 1.0;
  xi(2, 3) = 0.3146;
  xi(4, 3) = -0.0293;
  const sysid::SparseModel model(
      sysid::TimeKind::kDiscrete, spec.dt, spec.state_names, {spec.control_name},
      sysid::Library::FromStrings({"x", "x_dot", "theta", "theta_dot", "force"}), xi);
  std::mt19937_64 rng(3);
  Eigen::MatrixXd states(30, 4);
  Eigen::VectorXd x(4);
  for (int k = 0; k < 30; ++k) {
    task.SampleInitialState(rng, x);
    states.row(k) = x.transpose();
  }
  const rl::ModelRegion boxed = rl::DataRegion(states, task, 2.0);
  const rl::ModelRegion region = rl::DataRegion(states, task, 2.0, 0, &model);
  BOOST_TEST(std::isinf(region.low[0]));
  BOOST_TEST(std::isinf(region.high[0]));
  BOOST_TEST(region.low[0] < 0.0);
  for (int i = 1; i < 4; ++i) {
    BOOST_TEST(region.low[i] == boxed.low[i]);
    BOOST_TEST(region.high[i] == boxed.high[i]);
  }
  BOOST_TEST(region.Contains(Eigen::Vector4d(2.0, 0.0, 0.0, 0.0)));
  BOOST_TEST(!boxed.Contains(Eigen::Vector4d(2.0, 0.0, 0.0, 0.0)));
}

// The cart-pole envs record their SINDy data with the "balance" exploration: all R = 30 steps are
// recorded, where uniformly random pushes end the episode early (the pole falls in ~10 to 25 steps).
BOOST_AUTO_TEST_CASE(cartpole_exploration_uses_the_balance_policy) {
  auto env = envs::MakeEnv("cartpole");
  rl::TrainOptions options = SmallOptions(env->spec());
  BOOST_TEST(options.dyna.exploration.kind == "balance");
  options.total_steps = 1;
  options.dyna.force_unvalidated = true;
  int full_random = 0;
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    rl::Trainer trainer(envs::MakeEnv("cartpole"), options, seed);
    trainer.Run();
    BOOST_REQUIRE(trainer.sindy_data().episodes.size() == 1u);
    BOOST_TEST(trainer.sindy_data().episodes[0].num_samples() == 31);
    rl::TrainOptions random = options;
    random.dyna.exploration.kind = "random";
    rl::Trainer open_loop(envs::MakeEnv("cartpole"), random, seed);
    open_loop.Run();
    full_random += open_loop.sindy_data().episodes[0].num_samples() == 31;
  }
  BOOST_TEST_MESSAGE("random exploration recorded all 30 steps in " << full_random << " of 5 seeds");
  // Uniformly random pushes let the pole fall before step 30 in most seeds (measured: 4 of 5).
  BOOST_TEST(full_random <= 1);
}

BOOST_AUTO_TEST_CASE(rejects_bad_options) {
  rl::TrainOptions options;
  options.dyna.exploration_steps = 1;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("DynaOptions::exploration_steps"));
  options = {};
  options.eval_episodes = 0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("TrainOptions::eval_episodes"));
  options = {};
  options.warmup_correlation = 1.0;
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("TrainOptions::warmup_correlation"));
  options = {};
  options.dyna.exploration.kind = "wild";
  BOOST_CHECK_EXCEPTION(options.Validate(), std::invalid_argument,
                        test_util::MessageContains("ExplorationOptions::kind"));
}

// The per-env defaults that differ from SacOptions{}: CartPole's discount and target entropy hold
// for both agents (one setting for the comparison); other envs keep the agent's own.
BOOST_AUTO_TEST_CASE(env_train_options_set_cartpole_for_both_agents) {
  for (const rl::AgentKind agent : {rl::AgentKind::kDynaSindy, rl::AgentKind::kSac}) {
    const rl::TrainOptions cartpole =
        rl::EnvTrainOptions(envs::MakeEnv("cartpole")->task().spec(), agent);
    BOOST_TEST(cartpole.sac.gamma == 0.995);
    BOOST_TEST_REQUIRE(cartpole.sac.target_entropy.has_value());
    BOOST_TEST(*cartpole.sac.target_entropy == 0.7 * std::log(2.0));
    const rl::TrainOptions pendulum =
        rl::EnvTrainOptions(envs::MakeEnv("pendulum")->task().spec(), agent);
    BOOST_TEST(pendulum.sac.gamma == rl::SacOptions{}.gamma);
    BOOST_TEST(!pendulum.sac.target_entropy.has_value());
  }
}

// sindy train's per-env defaults are the protocol table's (envs/protocol.hpp), the one validate
// and sweep read: the return threshold, the library, R, the exploration, the fit's threshold and
// ridge, the best-subset settings and the region margin.
BOOST_AUTO_TEST_CASE(env_train_options_are_the_protocol_tables) {
  for (const envs::EnvProtocol& protocol : envs::Protocols()) {
    const envs::EnvSpec& spec = envs::GetTask(protocol.env_id).spec();
    for (const rl::AgentKind agent : {rl::AgentKind::kDynaSindy, rl::AgentKind::kSac}) {
      const rl::TrainOptions options = rl::EnvTrainOptions(spec, agent);
      BOOST_TEST((options.return_threshold == protocol.comparison_threshold), protocol.env_id);
      BOOST_TEST((options.dyna.fit_method == sysid::FitMethod::kBestSubset));
    }
    const rl::DynaOptions dyna = rl::PaperDynaOptions(spec);
    BOOST_TEST(dyna.library == protocol.library_spec);
    BOOST_TEST(dyna.exploration_steps == protocol.rollout_steps);
    BOOST_TEST(dyna.exploration.kind == protocol.training_exploration);
    BOOST_TEST(dyna.region_margin == protocol.region_margin);
    BOOST_TEST(dyna.fit.stlsq.threshold == protocol.fit_threshold);
    BOOST_TEST(dyna.fit.stlsq.alpha == protocol.fit_ridge);
    BOOST_TEST(dyna.fit.subset.max_terms == protocol.subset_max_terms);
    BOOST_TEST(dyna.fit.subset.threshold == protocol.subset_threshold);
    BOOST_TEST(dyna.fit.subset.rank_tolerance == protocol.subset_rank_tolerance);
    BOOST_TEST((dyna.fit_method == rl::DynaFitMethod::kStlsq));
    BOOST_TEST((dyna.fit_options().method == sysid::FitMethod::kStlsq));
    // The trainer's threshold without an explicit one is the protocol's too.
    rl::TrainOptions unset;
    unset.agent = rl::AgentKind::kSac;
    const rl::Trainer trainer(envs::MakeEnv(spec.id), unset, 0);
    BOOST_TEST((trainer.threshold() == protocol.comparison_threshold), protocol.env_id);
  }
  // Pendulum-v1, which Gymnasium gives no reward_threshold, is solved at the protocol's −200 in
  // training as in the sweep.
  BOOST_TEST(*rl::EnvTrainOptions(envs::GetTask("pendulum").spec(), rl::AgentKind::kDynaSindy)
                  .return_threshold == envs::Protocol("pendulum").comparison_threshold);
  // DynaOptions{} holds Pendulum-v1's row of the table.
  const rl::DynaOptions plain;
  const rl::DynaOptions pendulum = rl::PaperDynaOptions(envs::GetTask("pendulum").spec());
  BOOST_TEST(plain.exploration_steps == pendulum.exploration_steps);
  BOOST_TEST(plain.region_margin == pendulum.region_margin);
  BOOST_TEST(plain.library == pendulum.library);
}

// MBPO's loop on Pendulum (never terminates), 700 real steps after 100 random ones: the
// ensemble is trained and rolled out before steps 100, 350 and 600 (every 250 real steps), 300
// one-step branches each (the schedule's k = 1 in epoch 0); G = 2 SAC updates per real step
// after the warm-up; the budget counts real steps only.
BOOST_AUTO_TEST_CASE(mbpo_trains_its_ensemble_every_interval_and_counts_its_work) {
  auto env = envs::MakeEnv("pendulum");
  const rl::TrainOptions options = TinyMbpoOptions(env->spec(), 700);
  rl::Trainer trainer(std::move(env), options, 3);
  BOOST_REQUIRE(trainer.Run() == rl::TrainStatus::kFinished);
  BOOST_TEST(trainer.real_steps() == 700);
  BOOST_TEST(trainer.model_trainings() == 3);
  BOOST_TEST(trainer.model_epochs() >= 3);
  BOOST_TEST(trainer.model_epochs() <= 15);  // max_model_epochs 5 each
  BOOST_TEST(trainer.rollout_length() == 1);
  BOOST_TEST(trainer.model_steps() == 3 * 300);
  // Capacity 300 × 4 rounds per epoch × k 1: nothing dropped yet.
  BOOST_TEST(trainer.model_buffer().capacity() == 1200);
  BOOST_TEST(trainer.model_buffer().size() == 900);
  // Updates start with the last warm-up step, as SAC's do (its two on real data only).
  BOOST_TEST(trainer.updates() == (700 - 100 + 1) * 2);
  BOOST_REQUIRE(trainer.ensemble() != nullptr);
  // [cos θ, sin θ, θ̇, a] → [Δobservation, reward]: 4 inputs, 2 × 4 outputs, 3 members + bounds.
  BOOST_TEST(trainer.ensemble()->num_parameters() == 3 * (4 * 16 + 16 + 16 * 16 + 16 + 16 * 8 + 8) + 8);
  BOOST_TEST(trainer.model_holdout_mse() > 0.0);
  // The model transitions: the policy's squashed actions; Pendulum never terminates.
  const rl::ReplayBuffer& model = trainer.model_buffer();
  BOOST_TEST(model.actions().cwiseAbs().maxCoeff() <= 1.0f);
  for (long j = 0; j < model.size(); ++j) BOOST_TEST(model.done(j) == 0.0f);
  BOOST_TEST(trainer.curve().size() == 3);  // before training, at 350 and at 700 real steps
  BOOST_TEST(trainer.curve().back().real_steps == 700);
}

// InvertedPendulum terminates: a branch ends where the env's rule on the predicted observation
// (Task::ObservationTerminated) says so, and every stored done flag is that rule's verdict.
BOOST_AUTO_TEST_CASE(mbpo_model_transitions_are_done_where_the_env_rule_says) {
  auto env = envs::MakeEnv("InvertedPendulum-v4");
  const envs::Task& task = env->task();
  const rl::TrainOptions options = TinyMbpoOptions(env->spec(), 400);
  rl::Trainer trainer(std::move(env), options, 1);
  BOOST_REQUIRE(trainer.Run() == rl::TrainStatus::kFinished);
  const rl::ReplayBuffer& model = trainer.model_buffer();
  BOOST_TEST_REQUIRE(model.size() == 2 * 300);  // trainings before steps 100 and 350
  long done = 0;
  for (long j = 0; j < model.size(); ++j) {
    const bool rule = task.ObservationTerminated(model.next_observations().col(j).cast<double>());
    BOOST_TEST((model.done(j) == 1.0f) == rule);
    done += rule ? 1 : 0;
  }
  BOOST_TEST_MESSAGE("model transitions ending a branch: " << done << " of " << model.size());
}

BOOST_AUTO_TEST_CASE(mbpo_resume_from_a_checkpoint_matches_the_uninterrupted_run) {
  const rl::TrainOptions options = TinyMbpoOptions(envs::MakeEnv("pendulum")->spec(), 800);
  rl::Trainer whole(envs::MakeEnv("pendulum"), options, 5);
  BOOST_REQUIRE(whole.Run() == rl::TrainStatus::kFinished);

  std::atomic<bool> stop{false};
  int episodes = 0;
  rl::Trainer first(envs::MakeEnv("pendulum"), options, 5);
  // Stopped after two 200-step episodes: between the trainings at 350 and 600 real steps.
  BOOST_REQUIRE(first.Run(&stop, [&](const rl::Progress&) {
    if (++episodes == 2) stop = true;
  }) == rl::TrainStatus::kStopped);
  BOOST_TEST(first.model_trainings() == 2);
  std::stringstream checkpoint;
  first.Write(checkpoint);
  rl::Trainer second(envs::MakeEnv("pendulum"), options, 5);
  second.Read(checkpoint);
  BOOST_REQUIRE(second.Run() == rl::TrainStatus::kFinished);
  BOOST_TEST(second.real_steps() == whole.real_steps());
  BOOST_TEST(second.model_steps() == whole.model_steps());
  BOOST_TEST(second.updates() == whole.updates());
  BOOST_TEST(second.model_trainings() == whole.model_trainings());
  BOOST_TEST(second.model_holdout_mse() == whole.model_holdout_mse());
  BOOST_REQUIRE(second.curve().size() == whole.curve().size());
  for (std::size_t i = 0; i < whole.curve().size(); ++i) {
    BOOST_TEST(second.curve()[i].return_mean == whole.curve()[i].return_mean);
  }
}

BOOST_AUTO_TEST_CASE(mbpo_needs_box_actions_and_takes_mbpos_settings) {
  auto cartpole = envs::MakeEnv("cartpole");
  const rl::TrainOptions options = TinyMbpoOptions(cartpole->spec(), 100);
  BOOST_CHECK_EXCEPTION(rl::Trainer(std::move(cartpole), options, 0), std::invalid_argument,
                        test_util::MessageContains("needs a Box action space"));
  // MBPO's InvertedPendulum config, and its defaults elsewhere.
  const rl::TrainOptions ip =
      rl::EnvTrainOptions(envs::GetTask("InvertedPendulum-v4").spec(), rl::AgentKind::kMbpo);
  BOOST_TEST(ip.updates_per_step == 10);
  BOOST_TEST(ip.mbpo.epoch_length == 250);
  BOOST_TEST(rl::RolloutLength(100, ip.mbpo.schedule) == 1);
  BOOST_TEST(*ip.sac.target_entropy == -0.05);
  BOOST_TEST(ip.learning_starts == 500);
  const rl::TrainOptions pendulum =
      rl::EnvTrainOptions(envs::GetTask("Pendulum-v1").spec(), rl::AgentKind::kMbpo);
  BOOST_TEST(pendulum.updates_per_step == 20);
  BOOST_TEST(pendulum.mbpo.rollout_batch_size == 100000);
  BOOST_TEST(pendulum.mbpo.real_ratio == 0.05);
  BOOST_TEST(pendulum.mbpo.ensemble.members == 7);
  BOOST_TEST(pendulum.mbpo.ensemble.elites == 5);
  rl::TrainOptions bad = pendulum;
  bad.mbpo.real_ratio = -1.0;
  BOOST_CHECK_EXCEPTION(bad.Validate(), std::invalid_argument,
                        test_util::MessageContains("real_ratio"));
}

// SB3's train_freq and gradient_steps: the zoo's MountainCar SAC trains 32 times after every
// 32nd real step (none before: learning_starts 0, the first block is the policy's), with gSDE
// exploration; a checkpoint mid-run resumes to the same result (the acting matrix is in it).
BOOST_AUTO_TEST_CASE(train_frequency_and_gsde_in_the_trainer) {
  const envs::EnvSpec& spec = envs::GetTask("MountainCarContinuous-v0").spec();
  rl::TrainOptions options = *rl::RlZooSacOptions(spec);
  options.total_steps = 1400;
  options.eval_interval = 700;
  options.eval_episodes = 1;
  options.sac.hidden = {16, 16};
  options.sac.batch_size = 64;
  rl::Trainer whole(envs::MakeEnv(spec.id), options, 2);
  BOOST_REQUIRE(whole.Run() == rl::TrainStatus::kFinished);
  BOOST_TEST(whole.updates() == (1400 / 32) * 32);
  std::atomic<bool> stop{false};
  rl::Trainer first(envs::MakeEnv(spec.id), options, 2);
  BOOST_REQUIRE(first.Run(&stop, [&](const rl::Progress&) { stop = true; }) ==
                rl::TrainStatus::kStopped);
  std::stringstream checkpoint;
  first.Write(checkpoint);
  rl::Trainer second(envs::MakeEnv(spec.id), options, 2);
  second.Read(checkpoint);
  BOOST_REQUIRE(second.Run() == rl::TrainStatus::kFinished);
  BOOST_TEST(second.updates() == whole.updates());
  BOOST_REQUIRE(second.curve().size() == whole.curve().size());
  for (std::size_t i = 0; i < whole.curve().size(); ++i) {
    BOOST_TEST(second.curve()[i].return_mean == whole.curve()[i].return_mean);
  }
  // gSDE does not combine with correlated policy noise; a zero frequency is refused.
  rl::TrainOptions bad = options;
  bad.policy_noise_correlation = 0.5;
  BOOST_CHECK_EXCEPTION(bad.Validate(), std::invalid_argument,
                        test_util::MessageContains("policy_noise_correlation"));
  bad = options;
  bad.train_frequency = 0;
  BOOST_CHECK_EXCEPTION(bad.Validate(), std::invalid_argument,
                        test_util::MessageContains("train_frequency"));
  BOOST_TEST(!rl::RlZooSacOptions(envs::GetTask("CartPole-v1").spec()).has_value());
}

BOOST_AUTO_TEST_SUITE_END()
