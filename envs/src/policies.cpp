#include "envs/policies.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace envs {

namespace {
constexpr double kPi = 3.141592653589793;
}  // namespace

CorrelatedUniform::CorrelatedUniform(int dim, double rho) : rho_(rho) {
  if (dim < 1) throw std::invalid_argument("CorrelatedUniform: dim must be >= 1");
  if (!(rho >= 0.0 && rho < 1.0)) {
    throw std::invalid_argument("CorrelatedUniform: rho = " + std::to_string(rho) +
                                "; must be in [0, 1)");
  }
  epsilon_.setZero(dim);
  unit_.setZero(dim);
}

void CorrelatedUniform::Start(std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  for (long i = 0; i < epsilon_.size(); ++i) epsilon_[i] = normal(rng);
  fresh_ = true;
}

const Eigen::VectorXd& CorrelatedUniform::Next(std::mt19937_64& rng) {
  if (fresh_) {
    fresh_ = false;  // the first draw after Start is Φ(ε_0)
  } else {
    std::normal_distribution<double> normal(0.0, 1.0);
    const double innovation = std::sqrt(1.0 - rho_ * rho_);
    for (long i = 0; i < epsilon_.size(); ++i) {
      epsilon_[i] = rho_ * epsilon_[i] + innovation * normal(rng);
    }
  }
  for (long i = 0; i < epsilon_.size(); ++i) {
    unit_[i] = 0.5 * std::erfc(-epsilon_[i] / std::sqrt(2.0));
  }
  return unit_;
}

void ExplorationOptions::Validate() const {
  if (kind != "random" && kind != "alternating" && kind != "zero" && kind != "sine" &&
      kind != "balance" && kind != "correlated") {
    throw std::invalid_argument("ExplorationOptions::kind = '" + kind +
                                "'; expected random, alternating, zero, sine, balance or correlated");
  }
  if (!(correlation >= 0.0 && correlation < 1.0)) {
    throw std::invalid_argument("ExplorationOptions::correlation = " +
                                std::to_string(correlation) + "; must be in [0, 1)");
  }
  if (!(explore >= 0.0 && explore <= 1.0)) {
    throw std::invalid_argument("ExplorationOptions::explore = " + std::to_string(explore) +
                                "; must be in [0, 1]");
  }
  if (period < 1) {
    throw std::invalid_argument("ExplorationOptions::period = " + std::to_string(period) +
                                "; must be >= 1");
  }
  if (!std::isnan(amplitude) && !(amplitude >= 0.0 && std::isfinite(amplitude))) {
    throw std::invalid_argument("ExplorationOptions::amplitude = " + std::to_string(amplitude) +
                                "; must be a finite number >= 0");
  }
}

ExplorationPolicy::ExplorationPolicy(const EnvSpec& spec, const ExplorationOptions& options,
                                     std::uint64_t seed, std::uint32_t stream)
    : options_(options), space_(spec.action_space) {
  options_.Validate();
  std::seed_seq sequence{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                         stream};
  rng_.seed(sequence);
  const bool discrete = space_.type == ActionType::kDiscrete;
  if (discrete && options_.kind == "zero") {
    throw std::invalid_argument("zero needs a continuous action; " + spec.id +
                                "'s actions are Discrete(" + std::to_string(space_.num_choices) +
                                ") (use random, alternating or sine)");
  }
  amplitude_.resize(space_.dim());
  for (int i = 0; i < space_.dim(); ++i) {
    amplitude_[i] = std::isnan(options_.amplitude)
                        ? std::min(std::abs(space_.low[i]), std::abs(space_.high[i]))
                        : options_.amplitude;
  }
  if (options_.kind == "correlated") correlated_ = CorrelatedUniform(space_.dim(), options_.correlation);
  if (options_.kind == "balance") {
    const auto& names = spec.state_names;
    const auto find = [&](const char* name) {
      const auto it = std::find(names.begin(), names.end(), name);
      return it == names.end() ? -1 : static_cast<int>(it - names.begin());
    };
    theta_ = find("theta");
    theta_dot_ = find("theta_dot");
    if (theta_ < 0 || theta_dot_ < 0) {
      throw std::invalid_argument("balance needs the state variables theta and theta_dot; " +
                                  spec.id + " has none");
    }
  }
}

void ExplorationPolicy::Random(Eigen::Ref<Eigen::VectorXd> action) {
  // Box.sample: uniform in [low, high], rounded to float32; Discrete: uniform over the choices.
  if (space_.type == ActionType::kDiscrete) {
    action[0] = std::uniform_int_distribution<int>(0, space_.num_choices - 1)(rng_);
    return;
  }
  for (int i = 0; i < space_.dim(); ++i) {
    const double unit = static_cast<double>(rng_() >> 11) * 0x1.0p-53;
    action[i] = RoundToFloat32(space_.low[i] + (space_.high[i] - space_.low[i]) * unit);
  }
}

void ExplorationPolicy::Act(int k, const Eigen::VectorXd& state, Eigen::Ref<Eigen::VectorXd> action) {
  const bool discrete = space_.type == ActionType::kDiscrete;
  const std::string& kind = options_.kind;
  if (kind == "random") {
    Random(action);
  } else if (kind == "alternating") {
    if (std::uniform_real_distribution<double>(0.0, 1.0)(rng_) < options_.explore) {
      Random(action);
    } else if (discrete) {
      action[0] = k % 2 == 0 ? space_.num_choices - 1 : 0;
    } else {
      action = k % 2 == 0 ? space_.high : space_.low;
    }
  } else if (kind == "correlated") {
    if (k == 0) correlated_.Start(rng_);
    const Eigen::VectorXd& unit = correlated_.Next(rng_);
    if (discrete) {
      action[0] = std::min(std::floor(unit[0] * space_.num_choices), space_.num_choices - 1.0);
    } else {
      for (int i = 0; i < space_.dim(); ++i) {
        action[i] = RoundToFloat32(space_.low[i] + (space_.high[i] - space_.low[i]) * unit[i]);
      }
    }
  } else if (kind == "zero") {
    action.setZero();
  } else if (kind == "sine") {
    const double phase = std::sin(2.0 * kPi * k / options_.period);
    if (discrete) {
      action[0] = phase >= 0.0 ? space_.num_choices - 1 : 0;
    } else {
      for (int i = 0; i < space_.dim(); ++i) action[i] = RoundToFloat32(amplitude_[i] * phase);
    }
  } else {  // balance
    std::uniform_real_distribution<double> noise(-0.5, 0.5);
    const double lean = state[theta_] + 0.2 * state[theta_dot_];
    if (discrete) {
      action[0] = lean + 0.05 * noise(rng_) > 0.0 ? space_.num_choices - 1 : 0;
    } else {
      for (int i = 0; i < space_.dim(); ++i) {
        const double value = space_.high[i] * (lean / 0.1 + noise(rng_));
        action[i] = RoundToFloat32(std::clamp(value, space_.low[i], space_.high[i]));
      }
    }
  }
}

}  // namespace envs
