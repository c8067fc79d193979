// Dyna-SINDy on Pendulum-v1: 20 real steps identify the model, then SAC trains on rollouts of the
// learned model only, and the policy is evaluated on the real env.
//
//   train_on_learned_model [MODEL_STEPS]     (default 6000; small networks, a few seconds)
#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include <envs/envs.hpp>
#include <rl/rl.hpp>

int main(int argc, char** argv) {
  try {
    std::unique_ptr<envs::Env> env = envs::MakeEnv("Pendulum-v1");
    rl::TrainOptions options = rl::EnvTrainOptions(env->spec(), rl::AgentKind::kDynaSindy);
    options.total_steps = argc > 1 ? std::stol(argv[1]) : 6000;
    options.sac.hidden = {64, 64};
    options.eval_interval = options.total_steps;
    options.eval_episodes = 5;
    rl::Trainer trainer(std::move(env), options, /*seed=*/1);
    const rl::TrainStatus status = trainer.Run();
    std::cout << trainer.gate_report() << '\n';
    if (status != rl::TrainStatus::kFinished) {
      std::cerr << "training ended: " << rl::ToString(status) << '\n';
      return 1;
    }
    const rl::CurvePoint& last = trainer.curve().back();
    std::printf("%ld real steps, %ld model steps: real-env return %.1f +- %.1f\n",
                trainer.real_steps(), trainer.model_steps(), last.return_mean, last.return_std);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << '\n';
    return 2;
  }
  return 0;
}
