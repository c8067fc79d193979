#pragma once
// The per-env protocol of the experiments, in one table: what `sindy validate` (validation),
// `sindy train`'s per-env defaults (rl::PaperDynaOptions, rl::EnvTrainOptions) and `sindy sweep`'s
// comparison (its thresholds and goals) all read.
//
// Sources named per field:
//  - "the paper": Arora, da Silva & Moss, "Model-Based Reinforcement Learning with SINDy" (2022),
//    Section 4 and Table 1;
//  - "Gymnasium": the env's registration in Gymnasium 1.0.0 (docs/ENVS.md), as EnvSpec holds it;
//  - "the issue": the goals this project was given for Dyna-SINDy against SAC;
//  - "chosen here": a setting of this project, with the measurement that chose it.
// Every consumer reads the same field for the same setting: one R per env for validate's fitting
// rollout and train's SINDy data, one solved return per env for train's summary and the sweep.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace envs {

struct EnvProtocol {
  /// The Gymnasium id, e.g. "Pendulum-v1".
  std::string env_id;

  // --- Identification: the library and the fits ---------------------------------------------
  /// The candidate library (a sysid::LibraryFromSpec spec). The paper, Table 1: its pendulum,
  /// mountain-car and cart-pole libraries; InvertedPendulum uses the cart-pole one (the paper
  /// treats it as a cart-pole).
  std::string library_spec;
  /// The paper, Table 1: P, the number of candidate coefficients, and P', the non-zero ones it
  /// reports, for comparison with ours (validate prints both).
  int paper_parameters = 0;
  int paper_nonzero = 0;
  /// The STLSQ threshold of the paper's recipe: 0.0009 for every env (the paper, Section 4).
  /// Used by validate's literal recipe and by train with --fit stlsq.
  double fit_threshold = 0.0009;
  /// The ridge α of that STLSQ fit (sysid::StlsqOptions::alpha): 0.05, PySINDy's STLSQ default,
  /// which the paper's recipe inherits (it does not state one).
  double fit_ridge = 0.05;
  /// Best-subset selection (sysid::SubsetSelectionOptions), the method the validation gate
  /// accepts (validate's gated recipe, train's default --fit best-subset). Chosen here:
  ///  - max terms: 5 for the exactly representable envs (Pendulum, MountainCar: supports of up
  ///    to 5 of 18 terms, 12,000 least-squares fits per state, hold their true 2–4-term equations), 4
  ///    for the cart-poles (of 41 terms: 113,000 fits per state, well under a second);
  ///  - threshold: the paper's 0.0009 where its claim is exact coefficients (Pendulum,
  ///    MountainCar, whose control is the action itself); 0 for the cart-poles, where a raw
  ///    threshold depends on the control's unit: InvertedPendulum's force is 100 N per action
  ///    unit, and 0.0009 per newton would drop its effect on the position (≈ 7e-5 m/N);
  ///  - rank tolerance 1e-4: supports whose unit-norm columns have a pivot ratio below it
  ///    (κ ≳ 1e4) amplify float32 rounding of the states (6e-8) past the gate's 5e-5 and let
  ///    near-duplicates win the criterion (MountainCar seed 7 picked velocity and sin(velocity)
  ///    at 1e-10; seeds 0-19 all pass at 1e-4).
  int subset_max_terms = 5;
  double subset_threshold = 0.0009;
  double subset_rank_tolerance = 1e-4;

  // --- The real rollout a model is fitted on --------------------------------------------------
  /// R, the steps of the one real rollout a model is fitted on (N_e = 1): `sindy validate`'s
  /// fitting rollout and `sindy train`'s SINDy data (rl::DynaOptions::exploration_steps) alike.
  /// The paper, Section 4 and Table 1: Pendulum 20, CartPole 30, InvertedPendulum 30.
  /// MountainCar: the paper gives two values, 50 in Table 1 and 100 in its text; 50 here, chosen
  /// by the gate on seeds 0–19 of both consumers (each with its own exploration, below):
  ///  - validate (uniformly random actions): 19 of 20 pass at R = 50 (seed 3 refused: its speeds
  ///    stay within ±0.006, where v and sin v are indistinguishable, and sin(velocity) is picked),
  ///    20 of 20 at R = 100;
  ///  - train (correlated pushes): 19 of 20 accepted at R = 50 (seed 11 refused), 18 of 20 at
  ///    R = 100 (seeds 4 and 10: the same v / sin v confusion).
  /// Neither length passes every seed of both, seeds 0–9 (the sweep's) pass both at 50, and 50
  /// costs half the real steps. (Until this table had one R, validate used 100 and train 50.)
  int rollout_steps = 0;
  /// The exploration policy of validate's fitting rollout (envs::ExplorationOptions::kind): the
  /// paper's, "random or pseudo-random" for Pendulum and MountainCar ("random") and "force in
  /// opposite directions at alternating time steps, with occasional random actions" for CartPole,
  /// used for InvertedPendulum too ("alternating").
  std::string validation_exploration;
  /// When validate's rollout of validation_exploration terminates before R steps (the pole falls
  /// in ~15 steps under the cart-poles' open-loop pushes, and the rest lies outside the
  /// small-angle region the library assumes), its gated recipe refits on a rollout of this policy
  /// with the same R and seed; empty: never (Pendulum and MountainCar do not terminate). Chosen
  /// here: "balance", noisy PD pushes toward the pole's lean.
  std::string validation_fallback_exploration;
  /// The exploration of train's SINDy rollout. Chosen here, measured on seeds 0–9: "random" for
  /// Pendulum; "correlated" (ρ = 0.95) for MountainCar (with uniformly random actions the gate
  /// refused seed 4 at R = 50 and seed 6 at R = 100: their speeds stay so small that v and
  /// 1.125 sin v − 0.042 sin 3v are indistinguishable; correlated pushes passed all ten at 50);
  /// "balance" for the cart-poles (uniformly random pushes drop the pole before step 30 in 4 of
  /// 5 seeds).
  std::string training_exploration;
  /// The widening of the trusted box of model rollouts (rl::DynaOptions::region_margin, widths
  /// per side). Chosen here: 2 for Pendulum (with 1, swing-ups were cut so often that 6000 model
  /// steps learned little, seeds 1, 2, 5; with 2 seed 1 learned as well as with no cut), 5 for
  /// the others (random MountainCar steps span a fifth of the track and the goal must lie inside
  /// the box; on CartPole, seed 0, margin 2 cut 363 of 423 model episodes and the real return was
  /// 313 after 20,000 model steps, margin 5 cut 26 of 159 and reached 426, no cut at all 437).
  double region_margin = 2.0;

  // --- Solved: the return thresholds --------------------------------------------------------
  /// Gymnasium's reward_threshold, as registered (EnvSpec::reward_threshold, read from it):
  /// CartPole 475, MountainCar 90, InvertedPendulum 950; Pendulum has none. For reference:
  /// comparison_threshold is what the consumers read.
  std::optional<double> return_threshold;
  /// The return that counts as solved, in `sindy train` (its default --return-threshold: the
  /// summary's "threshold", "real_steps_to_threshold" and "real_steps_to_stay_solved") and in
  /// `sindy sweep --aggregate` (for runs that recorded none). It is return_threshold where
  /// Gymnasium has one. Pendulum-v1: −200, the convention (the sweep used it before
  /// train did); Gymnasium defines no reward_threshold for Pendulum-v1, so this is not one.
  double comparison_threshold = 0.0;

  // --- Run lengths: the default budget of `sindy train` per agent -----------------------------
  /// Training steps (dyna-sindy: real + model; sac and mbpo: real) that leave the policy solved,
  /// the budgets of the sweep (scripts/rl-sweep), where the last evaluations of every seed are at
  /// the threshold unless the table says otherwise (docs/results/rl_sweep.md; the README names
  /// the exceptions, today InvertedPendulum seed 4, which reached 1000 and fell back): dyna-sindy
  /// CartPole 60,000 (at 20,000 seed 11 first crossed 475 and ended at 352), Pendulum 10,000,
  /// MountainCar 30,000, InvertedPendulum 25,000; sac (this project's defaults) 50,000 for the
  /// cart-poles, 12,000 Pendulum, 30,000 MountainCar (it never solves it); mbpo Pendulum 6,000,
  /// InvertedPendulum 4,000, MountainCar 10,000 (where it never solves it), CartPole 0 (no Box
  /// actions).
  long dyna_steps = 20000;
  long sac_steps = 20000;
  long mbpo_steps = 0;

  // --- The goal for Dyna-SINDy, and the paper's result ------------------------------
  /// Real steps of SINDy data the issue allows Dyna-SINDy: CartPole 30, Pendulum 20, MountainCar
  /// 100 (train's default uses 50 of them), InvertedPendulum 30.
  int real_step_budget = 0;
  /// Real fine-tuning episodes the issue allows on top: CartPole 2, InvertedPendulum 1, Pendulum
  /// 0 ("no fine-tuning"); none stated for MountainCar (its goal counts real steps only).
  std::optional<int> fine_tuning_episodes;
  /// The paper's speedup of Dyna-SINDy over SAC in real steps to the threshold (its results), as
  /// the sweep prints it next to ours: "5×", "60×", "500×", "15–375×".
  std::string paper_speedup;
  /// The paper's speedup of Dyna-SINDy over MBPO (Janner et al. 2019) in real steps to the
  /// threshold, as the sweep prints it next to ours: Pendulum "40×", MountainCar "200×",
  /// InvertedPendulum "4–100×"; CartPole "-": the paper did not run MBPO there (its actions are
  /// discrete).
  std::string paper_mbpo_speedup;

  /// The goal in words, from real_step_budget and fine_tuning_episodes: "30 real steps + 2
  /// episodes", "20 real steps, no fine-tuning", "100 real steps".
  std::string Goal() const;
};

/// The four envs' protocols, in the order of envs::EnvIds() (the paper's).
const std::vector<EnvProtocol>& Protocols();
/// The protocol of an env by id or alias. Throws std::invalid_argument as ResolveEnvId does.
const EnvProtocol& Protocol(std::string_view env);
/// The protocol of an env by its exact id, or null when there is none (for names read from files).
const EnvProtocol* FindProtocol(std::string_view env_id);

}  // namespace envs
