#include "envs/protocol.hpp"

#include <stdexcept>

#include "envs/env.hpp"

namespace envs {

namespace {

// The rows of the table, in EnvIds() order; every field is documented in protocol.hpp with its
// source. return_threshold is filled from the env's registration (EnvSpec) below.
std::vector<EnvProtocol> MakeProtocols() {
  std::vector<EnvProtocol> table;
  {
    EnvProtocol p;
    p.env_id = "CartPole-v1";
    p.dyna_steps = 60000;
    p.sac_steps = 50000;
    p.mbpo_steps = 0;
    p.library_spec = "paper:cartpole";
    p.paper_parameters = 100;
    p.paper_nonzero = 70;
    p.subset_max_terms = 4;
    p.subset_threshold = 0.0;
    p.rollout_steps = 30;
    p.validation_exploration = "alternating";
    p.validation_fallback_exploration = "balance";
    p.training_exploration = "balance";
    p.region_margin = 5.0;
    p.comparison_threshold = 475.0;
    p.real_step_budget = 30;
    p.fine_tuning_episodes = 2;
    p.paper_speedup = "5×";
    p.paper_mbpo_speedup = "-";  // MBPO was not run on CartPole (discrete actions)
    table.push_back(p);
  }
  {
    EnvProtocol p;
    p.env_id = "Pendulum-v1";
    p.dyna_steps = 10000;
    p.sac_steps = 12000;
    p.mbpo_steps = 6000;
    p.library_spec = "paper:pendulum";
    p.paper_parameters = 64;
    p.paper_nonzero = 10;
    p.subset_max_terms = 5;
    p.subset_threshold = 0.0009;
    p.rollout_steps = 20;
    p.validation_exploration = "random";
    p.training_exploration = "random";
    p.region_margin = 2.0;
    p.comparison_threshold = -200.0;  // the issue's; Gymnasium defines none for Pendulum-v1
    p.real_step_budget = 20;
    p.fine_tuning_episodes = 0;
    p.paper_speedup = "60×";
    p.paper_mbpo_speedup = "40×";
    table.push_back(p);
  }
  {
    EnvProtocol p;
    p.env_id = "MountainCarContinuous-v0";
    p.dyna_steps = 30000;
    p.sac_steps = 30000;
    p.mbpo_steps = 10000;
    p.library_spec = "paper:mountaincar";
    p.paper_parameters = 81;
    p.paper_nonzero = 7;
    p.subset_max_terms = 5;
    p.subset_threshold = 0.0009;
    p.rollout_steps = 50;
    p.validation_exploration = "random";
    p.training_exploration = "correlated";
    p.region_margin = 5.0;
    p.comparison_threshold = 90.0;
    p.real_step_budget = 100;
    p.paper_speedup = "500×";
    p.paper_mbpo_speedup = "200×";
    table.push_back(p);
  }
  {
    EnvProtocol p;
    p.env_id = "InvertedPendulum-v4";
    p.dyna_steps = 25000;
    p.sac_steps = 50000;
    p.mbpo_steps = 4000;
    p.library_spec = "paper:cartpole";
    p.paper_parameters = 100;
    p.paper_nonzero = 50;
    p.subset_max_terms = 4;
    p.subset_threshold = 0.0;
    p.rollout_steps = 30;
    p.validation_exploration = "alternating";
    p.validation_fallback_exploration = "balance";
    p.training_exploration = "balance";
    p.region_margin = 5.0;
    p.comparison_threshold = 950.0;
    p.real_step_budget = 30;
    p.fine_tuning_episodes = 1;
    p.paper_speedup = "15–375×";
    p.paper_mbpo_speedup = "4–100×";
    table.push_back(p);
  }
  for (EnvProtocol& p : table) p.return_threshold = GetTask(p.env_id).spec().reward_threshold;
  return table;
}

}  // namespace

std::string EnvProtocol::Goal() const {
  std::string goal = std::to_string(real_step_budget) + " real steps";
  if (!fine_tuning_episodes) return goal;
  if (*fine_tuning_episodes == 0) return goal + ", no fine-tuning";
  return goal + " + " + std::to_string(*fine_tuning_episodes) +
         (*fine_tuning_episodes == 1 ? " episode" : " episodes");
}

const std::vector<EnvProtocol>& Protocols() {
  static const std::vector<EnvProtocol> table = MakeProtocols();
  return table;
}

const EnvProtocol* FindProtocol(std::string_view env_id) {
  for (const EnvProtocol& p : Protocols()) {
    if (p.env_id == env_id) return &p;
  }
  return nullptr;
}

const EnvProtocol& Protocol(std::string_view env) {
  const std::string id = ResolveEnvId(env);  // throws for an unknown name
  const EnvProtocol* protocol = FindProtocol(id);
  if (protocol == nullptr) {
    throw std::logic_error("envs::Protocol: no protocol for " + id);
  }
  return *protocol;
}

}  // namespace envs
