#include "rl/sac.hpp"

#include <cassert>
#include <cmath>
#include <istream>
#include <ostream>
#include <sstream>
#include <stdexcept>

namespace rl {

namespace {

constexpr float kLogStdMin = -20.0f;  // the clamp of Haarnoja et al.'s reference code
constexpr float kLogStdMax = 2.0f;
constexpr double kHalfLogTwoPi = 0.91893853320467274178;  // ½ log 2π
constexpr double kLogTwo = 0.69314718055994530942;
// gSDE: SB3's ε added to the variance σ² and inside the tanh correction log(1 − tanh² u + ε).
constexpr float kSdeVarianceEpsilon = 1e-6f;
constexpr float kSdeTanhEpsilon = 1e-6f;

[[noreturn]] void Fail(const char* field, double value, const char* expected) {
  std::ostringstream message;
  message << "SacOptions::" << field << " = " << value << "; must be " << expected;
  throw std::invalid_argument(message.str());
}

// softplus(x) = log(1 + eˣ) without overflow.
float Softplus(float x) { return std::max(x, 0.0f) + std::log1p(std::exp(-std::abs(x))); }

// sech² u = 1 − tanh² u = 4e^{−2|u|} / (1 + e^{−2|u|})², free of the cancellation in 1 − tanh² u
// for large |u|; 0 once e^{−2|u|} underflows (|u| > 51).
float SechSquared(float u) {
  const float x = std::exp(-2.0f * std::abs(u));
  return 4.0f * x / ((1.0f + x) * (1.0f + x));
}

// The learned state both SAC variants hold, in checkpoint order: generator, actor and its Adam,
// the twin critics with their targets and Adams, log α and its Adam.
void WriteLearnedState(std::ostream& out, const std::mt19937_64& rng, const Mlp& actor,
                       const Adam& actor_adam, const Mlp (&critics)[2], const Mlp (&targets)[2],
                       const Adam (&critic_adams)[2], float log_alpha, const Adam& alpha_adam) {
  WriteRng(out, rng);
  actor.Write(out);
  actor_adam.Write(out);
  for (int j = 0; j < 2; ++j) {
    critics[j].Write(out);
    targets[j].Write(out);
    critic_adams[j].Write(out);
  }
  WritePod(out, log_alpha);
  alpha_adam.Write(out);
}

void ReadLearnedState(std::istream& in, std::mt19937_64& rng, Mlp& actor, Adam& actor_adam,
                      Mlp (&critics)[2], Mlp (&targets)[2], Adam (&critic_adams)[2],
                      float& log_alpha, Adam& alpha_adam) {
  ReadRng(in, rng);
  actor.Read(in);
  actor_adam.Read(in);
  for (int j = 0; j < 2; ++j) {
    critics[j].Read(in);
    targets[j].Read(in);
    critic_adams[j].Read(in);
  }
  ReadPod(in, log_alpha);
  alpha_adam.Read(in);
}

}  // namespace

void SacOptions::Validate() const {
  if (!(gamma >= 0.0 && gamma <= 1.0)) Fail("gamma", gamma, "in [0, 1]");
  if (!(tau > 0.0 && tau <= 1.0)) Fail("tau", tau, "in (0, 1]");
  if (batch_size < 1) Fail("batch_size", batch_size, ">= 1");
  if (!(learning_rate > 0.0) || !std::isfinite(learning_rate)) {
    Fail("learning_rate", learning_rate, "> 0");
  }
  if (hidden.empty()) Fail("hidden", 0, "a non-empty list of widths");
  for (int width : hidden) {
    if (width < 1) Fail("hidden", width, "a list of widths >= 1");
  }
  if (target_entropy && !std::isfinite(*target_entropy)) {
    Fail("target_entropy", *target_entropy, "finite");
  }
  if (!(initial_alpha > 0.0) || !std::isfinite(initial_alpha)) {
    Fail("initial_alpha", initial_alpha, "> 0");
  }
  if (!std::isfinite(log_std_init)) Fail("log_std_init", log_std_init, "finite");
  if (!(sde_clip_mean >= 0.0) || !std::isfinite(sde_clip_mean)) {
    Fail("sde_clip_mean", sde_clip_mean, ">= 0 and finite (0: no clip)");
  }
}

double TwoActionEntropy(double p) {
  if (!(p >= 0.0 && p <= 1.0)) {
    std::ostringstream message;
    message << "TwoActionEntropy: p = " << p << " is not a probability (expected [0, 1])";
    throw std::invalid_argument(message.str());
  }
  const auto term = [](double q) { return q > 0.0 ? -q * std::log(q) : 0.0; };  // 0 ln 0 = 0
  return term(p) + term(1.0 - p);
}

double TwoActionMinorityProbability(double target_entropy) {
  const double max_entropy = std::log(2.0);
  if (!(target_entropy >= 0.0 && target_entropy <= max_entropy)) {
    std::ostringstream message;
    message << "TwoActionMinorityProbability: target entropy " << target_entropy
            << " nats is outside [0, ln 2 = " << max_entropy << "], what two actions can have";
    throw std::invalid_argument(message.str());
  }
  double low = 0.0, high = 0.5;  // H(low) <= target <= H(high)
  while (true) {
    const double mid = 0.5 * (low + high);
    if (mid <= low || mid >= high) break;  // no double strictly between: the last bit
    (TwoActionEntropy(mid) < target_entropy ? low : high) = mid;
  }
  return TwoActionEntropy(high) - target_entropy <= target_entropy - TwoActionEntropy(low) ? high
                                                                                          : low;
}

double SquashedGaussianLogDensity(double u, double mean, double log_std) {
  const double z = (u - mean) / std::exp(log_std);
  const double softplus = std::max(-2.0 * u, 0.0) + std::log1p(std::exp(-std::abs(2.0 * u)));
  return -0.5 * z * z - log_std - kHalfLogTwoPi - 2.0 * (kLogTwo - u - softplus);
}

Sac::Sac(int obs_dim, const Eigen::VectorXd& action_low, const Eigen::VectorXd& action_high,
         const SacOptions& options, std::uint64_t seed)
    : options_(options), action_low_(action_low), action_high_(action_high), rng_(seed) {
  options_.Validate();
  if (obs_dim < 1) throw std::invalid_argument("Sac: obs_dim must be >= 1");
  if (action_low.size() < 1 || action_low.size() != action_high.size()) {
    throw std::invalid_argument("Sac: action bounds must be non-empty and of equal size");
  }
  for (long i = 0; i < action_low.size(); ++i) {
    if (!std::isfinite(action_low[i]) || !std::isfinite(action_high[i]) ||
        !(action_low[i] < action_high[i])) {
      std::ostringstream message;
      message << "Sac: action bound " << i << " is [" << action_low[i] << ", " << action_high[i]
              << "]; expected finite low < high";
      throw std::invalid_argument(message.str());
    }
  }
  const int a = action_dim();
  target_entropy_ = options_.target_entropy.value_or(-static_cast<double>(a));
  std::vector<int> actor_sizes = {obs_dim};
  std::vector<int> critic_sizes = {obs_dim + a};
  for (int width : options_.hidden) {
    actor_sizes.push_back(width);
    critic_sizes.push_back(width);
  }
  actor_sizes.push_back(options_.use_sde ? a : 2 * a);  // gSDE: the mean only
  critic_sizes.push_back(1);
  actor_ = Mlp(actor_sizes, rng_);
  AdamOptions adam;
  adam.learning_rate = options_.learning_rate;
  actor_adam_ = Adam(actor_.num_parameters(), adam);
  for (int j = 0; j < 2; ++j) {
    critics_[j] = Mlp(critic_sizes, rng_);
    target_critics_[j] = critics_[j];
    critic_adams_[j] = Adam(critics_[j].num_parameters(), adam);
  }
  log_alpha_ = static_cast<float>(std::log(options_.initial_alpha));
  alpha_adam_ = Adam(1, adam);
  if (options_.use_sde) {
    log_std_ = MatrixF::Constant(latent_dim(), a, static_cast<float>(options_.log_std_init));
    log_std_adam_ = Adam(log_std_.size(), adam);
    ResetExplorationNoise();  // a first acting matrix, so that Act works right away
  }
}

double Sac::alpha() const { return std::exp(static_cast<double>(log_alpha_)); }

void Sac::FillNoise(MatrixF& noise, int rows, int cols) {
  std::normal_distribution<float> normal(0.0f, 1.0f);
  noise.resize(rows, cols);
  for (long i = 0; i < noise.size(); ++i) noise.data()[i] = normal(rng_);
}

void Sac::ResetExplorationNoise() {
  if (!options_.use_sde) return;
  MatrixF standard;
  FillNoise(standard, latent_dim(), action_dim());
  exploration_ = (log_std_.array().exp() * standard.array()).matrix();
}

void Sac::SdeForward(const MatrixF& observations, const MatrixF& exploration) {
  const MatrixF& out = actor_.Forward(observations);
  sde_latent_ = actor_.layer_input(actor_.num_layers() - 1);
  const float clip = static_cast<float>(options_.sde_clip_mean);
  if (clip > 0.0f) {
    sde_mean_ = out.cwiseMax(-clip).cwiseMin(clip);
  } else {
    sde_mean_ = out;
  }
  sde_noise_.noalias() = exploration.transpose() * sde_latent_;
  // σ² = (S ∘ S)ᵀ (z ∘ z) + ε, column by column of the batch.
  const MatrixF variance_weights = (2.0f * log_std_.array()).exp().matrix();
  sde_variance_.noalias() = variance_weights.transpose() * sde_latent_.cwiseAbs2();
  sde_variance_.array() += kSdeVarianceEpsilon;
  pre_tanh_ = sde_mean_ + sde_noise_;
}

void Sac::ToEnvAction(const Eigen::Ref<const Eigen::VectorXd>& squashed,
                      Eigen::Ref<Eigen::VectorXd> env_action) const {
  env_action = action_low_.array() +
               (squashed.array() + 1.0) * 0.5 * (action_high_ - action_low_).array();
}

void Sac::Act(const Eigen::Ref<const Eigen::VectorXd>& observation, bool deterministic,
              Eigen::Ref<Eigen::VectorXd> stored, Eigen::Ref<Eigen::VectorXd> env_action) {
  const int a = action_dim();
  const MatrixF input = observation.cast<float>();
  if (options_.use_sde) {
    SdeForward(input, exploration_);
    const MatrixF& u = deterministic ? sde_mean_ : pre_tanh_;
    for (int i = 0; i < a; ++i) stored[i] = std::tanh(static_cast<double>(u(i, 0)));
    ToEnvAction(stored, env_action);
    return;
  }
  const MatrixF& out = actor_.Forward(input);
  Eigen::VectorXd squashed(a);
  if (deterministic) {
    for (int i = 0; i < a; ++i) squashed[i] = std::tanh(static_cast<double>(out(i, 0)));
  } else {
    std::normal_distribution<double> normal(0.0, 1.0);
    for (int i = 0; i < a; ++i) {
      const double log_std =
          std::clamp(static_cast<double>(out(a + i, 0)), double{kLogStdMin}, double{kLogStdMax});
      squashed[i] = std::tanh(out(i, 0) + std::exp(log_std) * normal(rng_));
    }
  }
  stored = squashed;
  ToEnvAction(squashed, env_action);
}

void Sac::ActWithNoise(const Eigen::Ref<const Eigen::VectorXd>& observation,
                       const Eigen::Ref<const Eigen::VectorXd>& noise,
                       Eigen::Ref<Eigen::VectorXd> stored, Eigen::Ref<Eigen::VectorXd> env_action) {
  if (options_.use_sde) {
    throw std::logic_error(
        "Sac::ActWithNoise: with SacOptions::use_sde the exploration noise is the matrix of "
        "ResetExplorationNoise, not one value per component; gSDE does not combine with "
        "correlated policy noise (TrainOptions::policy_noise_correlation)");
  }
  const int a = action_dim();
  const MatrixF input = observation.cast<float>();
  const MatrixF& out = actor_.Forward(input);
  for (int i = 0; i < a; ++i) {
    const double log_std =
        std::clamp(static_cast<double>(out(a + i, 0)), double{kLogStdMin}, double{kLogStdMax});
    stored[i] = std::tanh(out(i, 0) + std::exp(log_std) * noise[i]);
  }
  ToEnvAction(stored, env_action);
}

void Sac::RandomAction(Eigen::Ref<Eigen::VectorXd> stored, Eigen::Ref<Eigen::VectorXd> env_action) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (long i = 0; i < stored.size(); ++i) stored[i] = uniform(rng_);
  ToEnvAction(stored, env_action);
}

void Sac::StoredAction(const Eigen::Ref<const Eigen::VectorXd>& env_action,
                       Eigen::Ref<Eigen::VectorXd> stored) const {
  for (long i = 0; i < stored.size(); ++i) {
    const double clipped = std::clamp(env_action[i], action_low_[i], action_high_[i]);
    stored[i] = 2.0 * (clipped - action_low_[i]) / (action_high_[i] - action_low_[i]) - 1.0;
  }
}

void Sac::SampleAction(const MatrixF& observations, const MatrixF& noise, MatrixF& actions,
                       VectorF& log_prob) {
  const int a = action_dim();
  const long batch = observations.cols();
  if (options_.use_sde) {
    assert(noise.rows() == latent_dim() && noise.cols() == a);
    sde_exploration_ = (log_std_.array().exp() * noise.array()).matrix();
    SdeForward(observations, sde_exploration_);
    actions = pre_tanh_.array().tanh().matrix();
    log_prob.setZero(batch);
    for (long b = 0; b < batch; ++b) {
      for (int j = 0; j < a; ++j) {
        // log N(u; μ, σ) with u − μ = n, then SB3's tanh correction.
        const float n = sde_noise_(j, b);
        const float variance = sde_variance_(j, b);
        log_prob[b] += -0.5f * n * n / variance - 0.5f * std::log(variance) -
                       static_cast<float>(kHalfLogTwoPi) -
                       std::log(SechSquared(pre_tanh_(j, b)) + kSdeTanhEpsilon);
      }
    }
    return;
  }
  assert(noise.rows() == a && noise.cols() == batch);
  const MatrixF& out = actor_.Forward(observations);
  pre_tanh_.resize(a, batch);
  actions.resize(a, batch);
  log_prob.setZero(batch);
  for (long b = 0; b < batch; ++b) {
    for (int i = 0; i < a; ++i) {
      const float log_std = std::clamp(out(a + i, b), kLogStdMin, kLogStdMax);
      const float eps = noise(i, b);
      const float u = out(i, b) + std::exp(log_std) * eps;
      pre_tanh_(i, b) = u;
      actions(i, b) = std::tanh(u);
      // log N(u; μ, σ) − log(1 − tanh² u), with log(1 − tanh² u) = 2(log 2 − u − softplus(−2u)).
      log_prob[b] += -0.5f * eps * eps - log_std - static_cast<float>(kHalfLogTwoPi) -
                     2.0f * (static_cast<float>(kLogTwo) - u - Softplus(-2.0f * u));
    }
  }
}

VectorF Sac::CriticTarget(const Batch& batch, const MatrixF& noise) {
  const int o = obs_dim();
  const int a = action_dim();
  const int n = batch.size();
  SampleAction(batch.next_observations, noise, next_actions_, next_log_prob_);
  critic_input_.resize(o + a, n);
  critic_input_.topRows(o) = batch.next_observations;
  critic_input_.bottomRows(a) = next_actions_;
  const VectorF q1 = target_critics_[0].Forward(critic_input_).row(0).transpose();
  const VectorF q2 = target_critics_[1].Forward(critic_input_).row(0).transpose();
  const float alpha_value = std::exp(log_alpha_);
  const float gamma = static_cast<float>(options_.gamma);
  VectorF target(n);
  for (int b = 0; b < n; ++b) {
    const float soft_value = std::min(q1[b], q2[b]) - alpha_value * next_log_prob_[b];
    target[b] = batch.rewards[b] + gamma * (1.0f - batch.dones[b]) * soft_value;
  }
  return target;
}

double Sac::ActorLoss(const MatrixF& observations, const MatrixF& noise,
                      ActorLossGradient* gradient) {
  const double loss = ActorLossAndGradient(observations, noise);
  if (gradient != nullptr) {
    gradient->actor = actor_.gradient();
    gradient->log_std = options_.use_sde ? log_std_grad_ : MatrixF();
  }
  return loss;
}

double Sac::ActorLossAndGradient(const MatrixF& observations, const MatrixF& noise) {
  const int o = obs_dim();
  const int a = action_dim();
  const int n = static_cast<int>(observations.cols());
  const float inv_n = 1.0f / static_cast<float>(n);
  const float alpha_value = std::exp(log_alpha_);
  SampleAction(observations, noise, actions_pi_, log_prob_pi_);
  critic_input_.resize(o + a, n);
  critic_input_.topRows(o) = observations;
  critic_input_.bottomRows(a) = actions_pi_;
  for (int j = 0; j < 2; ++j) q_pi_[j] = critics_[j].Forward(critic_input_);
  MatrixF min_grad[2] = {MatrixF(1, n), MatrixF(1, n)};
  double actor_loss = 0.0;
  for (int b = 0; b < n; ++b) {
    const bool first = q_pi_[0](0, b) <= q_pi_[1](0, b);
    min_grad[0](0, b) = first ? 1.0f : 0.0f;
    min_grad[1](0, b) = first ? 0.0f : 1.0f;
    actor_loss += alpha_value * log_prob_pi_[b] - std::min(q_pi_[0](0, b), q_pi_[1](0, b));
  }
  for (int j = 0; j < 2; ++j) critics_[j].Backward(min_grad[j], false, &input_grad_[j]);
  const MatrixF& out = actor_.output();  // the actor's pass of SampleAction on o
  if (options_.use_sde) {
    // Per component j and sample b, with n = u − μ, v = σ², t = tanh u, s = sech² u and
    // g = ∂min_k Q_k/∂a: log π = Σ_j [−n²/(2v) − ½ log v − ½ log 2π − log(s + ε)], where
    // ∂/∂u [−log(s + ε)] = 2ts/(s + ε) =: κ. Hence, at fixed E, ε and a batch of B,
    //   ∂L/∂μ = (ακ − gs)/B,   ∂L/∂n = ∂L/∂μ − αn/(vB),   ∂L/∂v = α(n² − v)/(2v²B),
    // the first zero where the clip is active. n_j = Σ_i z_i E_ij with E = S ∘ ε and
    // v_j = Σ_i z_i² S_ij² + ε give log S's gradient (header) and, through z,
    //   ∂L/∂z_i = Σ_j [∂L/∂n_j E_ij + 2 ∂L/∂v_j z_i S_ij²].
    const float clip = static_cast<float>(options_.sde_clip_mean);
    MatrixF noise_grad(a, n), variance_grad(a, n);
    actor_grad_.resize(a, n);
    for (int b = 0; b < n; ++b) {
      for (int j = 0; j < a; ++j) {
        const float g = input_grad_[0](o + j, b) + input_grad_[1](o + j, b);
        const float t = actions_pi_(j, b);
        const float sech2 = SechSquared(pre_tanh_(j, b));
        const float kappa = 2.0f * t * sech2 / (sech2 + kSdeTanhEpsilon);
        const float noise_value = sde_noise_(j, b);
        const float variance = sde_variance_(j, b);
        const float mean_grad = (alpha_value * kappa - g * sech2) * inv_n;
        noise_grad(j, b) = mean_grad - alpha_value * noise_value / variance * inv_n;
        variance_grad(j, b) = alpha_value * (noise_value * noise_value - variance) /
                              (2.0f * variance * variance) * inv_n;
        const float raw = out(j, b);
        const bool inside = clip <= 0.0f || (raw > -clip && raw < clip);
        actor_grad_(j, b) = inside ? mean_grad : 0.0f;
      }
    }
    const Eigen::ArrayXXf std_squared = (2.0f * log_std_.array()).exp();
    log_std_grad_ = ((sde_latent_ * noise_grad.transpose()).array() * sde_exploration_.array() +
                     2.0f * (sde_latent_.cwiseAbs2() * variance_grad.transpose()).array() *
                         std_squared)
                        .matrix();
    if (options_.sde_learn_features) {
      latent_grad_.noalias() = sde_exploration_ * noise_grad;
      latent_grad_.array() +=
          2.0f * sde_latent_.array() * (std_squared.matrix() * variance_grad).array();
      actor_.Backward(actor_grad_, latent_grad_, true, nullptr);
    } else {
      actor_.Backward(actor_grad_, true, nullptr);
    }
    return actor_loss * inv_n;
  }
  // dL/dμ_i = (α·2a_i − g_i(1 − a_i²))/B and dL/d(log σ_i) = (α(2a_i σ_i ε_i − 1) −
  // g_i(1 − a_i²)σ_i ε_i)/B with g = ∂min_j Q_j/∂a (zero for log σ outside the clamp), using
  // ∂log π/∂u = 2 tanh u and ∂log π/∂log σ = −1 at fixed ε.
  actor_grad_.resize(2 * a, n);
  for (int b = 0; b < n; ++b) {
    for (int i = 0; i < a; ++i) {
      const float g = input_grad_[0](o + i, b) + input_grad_[1](o + i, b);
      const float action = actions_pi_(i, b);
      const float raw_log_std = out(a + i, b);
      const float log_std = std::clamp(raw_log_std, kLogStdMin, kLogStdMax);
      const float sigma_eps = std::exp(log_std) * noise(i, b);
      const float dtanh = 1.0f - action * action;
      actor_grad_(i, b) = (alpha_value * 2.0f * action - g * dtanh) * inv_n;
      const bool inside = raw_log_std > kLogStdMin && raw_log_std < kLogStdMax;
      actor_grad_(a + i, b) =
          inside ? (alpha_value * (2.0f * action * sigma_eps - 1.0f) - g * dtanh * sigma_eps) * inv_n
                 : 0.0f;
    }
  }
  actor_.Backward(actor_grad_, true, nullptr);
  return actor_loss * inv_n;
}

UpdateStats Sac::Update(const Batch& batch) {
  const int o = obs_dim();
  const int a = action_dim();
  const int n = batch.size();
  const float inv_n = 1.0f / static_cast<float>(n);
  UpdateStats stats;

  // 1. The critic target with a' ~ π(·|o') from the target critics (no gradient). gSDE: one
  // exploration matrix for the minibatch, kept for the actor in step 3 (SB3 draws it once per
  // gradient step too).
  if (options_.use_sde) {
    FillNoise(noise_, latent_dim(), a);
  } else {
    FillNoise(noise_, a, n);
  }
  target_ = CriticTarget(batch, noise_);

  // 2. Each critic: one Adam step on ½ mean (Q_j − y)².
  critic_input_.resize(o + a, n);
  critic_input_.topRows(o) = batch.observations;
  critic_input_.bottomRows(a) = batch.actions;
  for (int j = 0; j < 2; ++j) {
    const MatrixF& q = critics_[j].Forward(critic_input_);
    critic_grad_ = (q - target_.transpose()) * inv_n;
    stats.critic_loss += 0.5 * static_cast<double>((q - target_.transpose()).squaredNorm()) * inv_n;
    critics_[j].Backward(critic_grad_, true, nullptr);
    critic_adams_[j].Step(critics_[j].parameters(), critics_[j].gradient());
  }

  // 3. The actor: reparameterised ã = tanh(μ + σε) (gSDE: tanh(μ + Eᵀz), the E of step 1)
  // through the updated critics.
  if (!options_.use_sde) FillNoise(noise_, a, n);
  stats.actor_loss = ActorLossAndGradient(batch.observations, noise_);
  actor_adam_.Step(actor_.parameters(), actor_.gradient());
  if (options_.use_sde) {
    Eigen::Map<VectorF> log_std(log_std_.data(), log_std_.size());
    const Eigen::Map<const VectorF> gradient(log_std_grad_.data(), log_std_grad_.size());
    log_std_adam_.Step(log_std, gradient);
  }

  // 4. α: d/d log α of mean[−log α (log π + H̄)] is −mean(log π + H̄).
  const double mean_log_prob = static_cast<double>(log_prob_pi_.mean());
  stats.entropy = -mean_log_prob;
  if (options_.auto_entropy) {
    VectorF log_alpha(1), gradient(1);
    log_alpha[0] = log_alpha_;
    gradient[0] = static_cast<float>(-(mean_log_prob + target_entropy_));
    alpha_adam_.Step(log_alpha, gradient);
    log_alpha_ = log_alpha[0];
  }
  stats.alpha = alpha();

  // 5. Polyak averaging of the target critics.
  for (int j = 0; j < 2; ++j) {
    PolyakUpdate(critics_[j].parameters(), target_critics_[j].parameters(), options_.tau);
  }
  return stats;
}

void Sac::Write(std::ostream& out) const {
  WriteLearnedState(out, rng_, actor_, actor_adam_, critics_, target_critics_, critic_adams_, log_alpha_, alpha_adam_);
  if (options_.use_sde) {  // appended, so that a Sac without gSDE writes the old layout
    WriteMatrix(out, log_std_);
    log_std_adam_.Write(out);
    WriteMatrix(out, exploration_);
  }
}

void Sac::Read(std::istream& in) {
  ReadLearnedState(in, rng_, actor_, actor_adam_, critics_, target_critics_, critic_adams_, log_alpha_, alpha_adam_);
  if (options_.use_sde) {
    const auto read_matrix = [&](const char* what) {
      MatrixF matrix;
      ReadMatrix(in, matrix);
      if (matrix.rows() != latent_dim() || matrix.cols() != action_dim()) {
        throw std::runtime_error("checkpoint: the gSDE " + std::string(what) + " is " +
                                 std::to_string(matrix.rows()) + " × " +
                                 std::to_string(matrix.cols()) + "; expected " +
                                 std::to_string(latent_dim()) + " × " +
                                 std::to_string(action_dim()));
      }
      return matrix;
    };
    MatrixF log_std = read_matrix("log std matrix");
    log_std_adam_.Read(in);
    exploration_ = read_matrix("exploration matrix");
    log_std_ = std::move(log_std);
  }
}

}  // namespace rl

namespace rl {

DiscreteSac::DiscreteSac(int obs_dim, int num_actions, const SacOptions& options,
                         std::uint64_t seed)
    : options_(options), rng_(seed) {
  options_.Validate();
  if (options_.use_sde) {
    throw std::invalid_argument(
        "DiscreteSac: SacOptions::use_sde is set, but gSDE perturbs a continuous action; "
        "expected use_sde = false for Discrete actions");
  }
  if (obs_dim < 1 || num_actions < 2) {
    throw std::invalid_argument("DiscreteSac: obs_dim " + std::to_string(obs_dim) +
                                " and num_actions " + std::to_string(num_actions) +
                                "; need obs_dim >= 1 and num_actions >= 2");
  }
  target_entropy_ =
      options_.target_entropy.value_or(0.98 * std::log(static_cast<double>(num_actions)));
  std::vector<int> sizes = {obs_dim};
  for (int width : options_.hidden) sizes.push_back(width);
  sizes.push_back(num_actions);
  actor_ = Mlp(sizes, rng_);
  AdamOptions adam;
  adam.learning_rate = options_.learning_rate;
  actor_adam_ = Adam(actor_.num_parameters(), adam);
  for (int j = 0; j < 2; ++j) {
    critics_[j] = Mlp(sizes, rng_);
    target_critics_[j] = critics_[j];
    critic_adams_[j] = Adam(critics_[j].num_parameters(), adam);
  }
  log_alpha_ = static_cast<float>(std::log(options_.initial_alpha));
  alpha_adam_ = Adam(1, adam);
}

double DiscreteSac::alpha() const { return std::exp(static_cast<double>(log_alpha_)); }

void DiscreteSac::Policy(const MatrixF& observations, MatrixF& probabilities,
                         MatrixF& log_probabilities) {
  const MatrixF& logits = actor_.Forward(observations);
  log_probabilities.resize(logits.rows(), logits.cols());
  probabilities.resize(logits.rows(), logits.cols());
  for (long b = 0; b < logits.cols(); ++b) {
    const float top = logits.col(b).maxCoeff();
    const float log_sum = top + std::log((logits.col(b).array() - top).exp().sum());
    log_probabilities.col(b) = logits.col(b).array() - log_sum;
    probabilities.col(b) = log_probabilities.col(b).array().exp();
  }
}

void DiscreteSac::Act(const Eigen::Ref<const Eigen::VectorXd>& observation, bool deterministic,
                      Eigen::Ref<Eigen::VectorXd> stored, Eigen::Ref<Eigen::VectorXd> env_action) {
  const MatrixF input = observation.cast<float>();
  MatrixF probabilities, log_probabilities;
  Policy(input, probabilities, log_probabilities);
  Eigen::Index choice = 0;
  if (deterministic) {
    probabilities.col(0).maxCoeff(&choice);
  } else {
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    double u = uniform(rng_), cumulative = 0.0;
    choice = probabilities.rows() - 1;
    for (Eigen::Index a = 0; a < probabilities.rows(); ++a) {
      cumulative += probabilities(a, 0);
      if (u < cumulative) {
        choice = a;
        break;
      }
    }
  }
  stored[0] = static_cast<double>(choice);
  env_action[0] = static_cast<double>(choice);
}

void DiscreteSac::ActWithNoise(const Eigen::Ref<const Eigen::VectorXd>& observation,
                               const Eigen::Ref<const Eigen::VectorXd>& noise,
                               Eigen::Ref<Eigen::VectorXd> stored,
                               Eigen::Ref<Eigen::VectorXd> env_action) {
  const MatrixF input = observation.cast<float>();
  MatrixF probabilities, log_probabilities;
  Policy(input, probabilities, log_probabilities);
  const double u = 0.5 * std::erfc(-noise[0] / std::sqrt(2.0));  // Φ(noise)
  double cumulative = 0.0;
  Eigen::Index choice = probabilities.rows() - 1;
  for (Eigen::Index a = 0; a < probabilities.rows(); ++a) {
    cumulative += probabilities(a, 0);
    if (u < cumulative) {
      choice = a;
      break;
    }
  }
  stored[0] = env_action[0] = static_cast<double>(choice);
}

void DiscreteSac::RandomAction(Eigen::Ref<Eigen::VectorXd> stored,
                               Eigen::Ref<Eigen::VectorXd> env_action) {
  std::uniform_int_distribution<int> pick(0, num_actions() - 1);
  stored[0] = env_action[0] = pick(rng_);
}

void DiscreteSac::StoredAction(const Eigen::Ref<const Eigen::VectorXd>& env_action,
                               Eigen::Ref<Eigen::VectorXd> stored) const {
  const double index = env_action[0];
  if (!(index >= 0.0 && index < num_actions() && index == std::floor(index))) {
    throw std::invalid_argument("DiscreteSac::StoredAction: action " + std::to_string(index) +
                                " is not one of 0.." + std::to_string(num_actions() - 1));
  }
  stored[0] = index;
}

VectorF DiscreteSac::CriticTarget(const Batch& batch) {
  const int n = batch.size();
  Policy(batch.next_observations, probabilities_, log_probabilities_);
  const MatrixF q1 = target_critics_[0].Forward(batch.next_observations);
  const MatrixF& q2 = target_critics_[1].Forward(batch.next_observations);
  const float alpha_value = std::exp(log_alpha_);
  const float gamma = static_cast<float>(options_.gamma);
  VectorF target(n);
  for (int b = 0; b < n; ++b) {
    const float soft_value =
        (probabilities_.col(b).array() *
         (q1.col(b).cwiseMin(q2.col(b)).array() - alpha_value * log_probabilities_.col(b).array()))
            .sum();
    target[b] = batch.rewards[b] + gamma * (1.0f - batch.dones[b]) * soft_value;
  }
  return target;
}

UpdateStats DiscreteSac::Update(const Batch& batch) {
  const int n = batch.size();
  const int actions = num_actions();
  const float inv_n = 1.0f / static_cast<float>(n);
  const float alpha_value = std::exp(log_alpha_);
  UpdateStats stats;
  const VectorF target = CriticTarget(batch);

  // Critics: the squared error at the stored action only.
  for (int j = 0; j < 2; ++j) {
    const MatrixF& q = critics_[j].Forward(batch.observations);
    q_grad_.setZero(actions, n);
    for (int b = 0; b < n; ++b) {
      const int a = static_cast<int>(batch.actions(0, b));
      assert(a >= 0 && a < actions);
      const float error = q(a, b) - target[b];
      q_grad_(a, b) = error * inv_n;
      stats.critic_loss += 0.5 * error * error * inv_n;
    }
    critics_[j].Backward(q_grad_, true, nullptr);
    critic_adams_[j].Step(critics_[j].parameters(), critics_[j].gradient());
  }

  // Actor: exact expectation over the actions, with the updated critics held fixed.
  const MatrixF q1 = critics_[0].Forward(batch.observations);
  const MatrixF& q2 = critics_[1].Forward(batch.observations);
  Policy(batch.observations, probabilities_, log_probabilities_);
  actor_grad_.resize(actions, n);
  double actor_loss = 0.0, entropy = 0.0;
  for (int b = 0; b < n; ++b) {
    const Eigen::ArrayXf c =
        alpha_value * log_probabilities_.col(b).array() - q1.col(b).cwiseMin(q2.col(b)).array();
    const float loss = (probabilities_.col(b).array() * c).sum();
    actor_loss += loss;
    entropy -= (probabilities_.col(b).array() * log_probabilities_.col(b).array()).sum();
    actor_grad_.col(b) = (probabilities_.col(b).array() * (c - loss)).matrix() * inv_n;
  }
  stats.actor_loss = actor_loss * inv_n;
  stats.entropy = entropy * inv_n;
  actor_.Backward(actor_grad_, true, nullptr);
  actor_adam_.Step(actor_.parameters(), actor_.gradient());

  // α: d/d log α = H(π) − H̄ (mean over the batch).
  if (options_.auto_entropy) {
    VectorF log_alpha(1), gradient(1);
    log_alpha[0] = log_alpha_;
    gradient[0] = static_cast<float>(stats.entropy - target_entropy_);
    alpha_adam_.Step(log_alpha, gradient);
    log_alpha_ = log_alpha[0];
  }
  stats.alpha = alpha();
  for (int j = 0; j < 2; ++j) {
    PolyakUpdate(critics_[j].parameters(), target_critics_[j].parameters(), options_.tau);
  }
  return stats;
}

void DiscreteSac::Write(std::ostream& out) const {
  WriteLearnedState(out, rng_, actor_, actor_adam_, critics_, target_critics_, critic_adams_, log_alpha_, alpha_adam_);
}

void DiscreteSac::Read(std::istream& in) {
  ReadLearnedState(in, rng_, actor_, actor_adam_, critics_, target_critics_, critic_adams_, log_alpha_, alpha_adam_);
}

}  // namespace rl
