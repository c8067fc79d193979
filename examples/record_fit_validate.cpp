// Record one 20-step rollout of Pendulum-v1 with random torques, fit its discrete map with a
// library of 1, the states, the torque, sin θ and cos θ (as scripts/demo does), and check the model against the true dynamics (coefficients and fresh
// rollouts), as `sindy record`, `sindy fit --discrete` and `sindy validate` do.
#include <cstdio>
#include <exception>
#include <iostream>

#include <envs/envs.hpp>
#include <sysid/sysid.hpp>
#include <validation/validation.hpp>

int main() {
  try {
    std::unique_ptr<envs::Env> env = envs::MakeEnv("Pendulum-v1");
    const envs::EnvSpec& spec = env->spec();
    envs::ExplorationPolicy policy(spec, envs::ExplorationOptions{}, /*seed=*/1, /*stream=*/0);

    // 21 states and 20 actions: x[k+1] = f(x[k], u[k]) pairs consecutive rows.
    const int steps = 20;
    sysid::Episode episode;
    episode.t.resize(steps + 1);
    episode.x.resize(steps + 1, spec.state_names.size());
    episode.u.resize(steps + 1, 1);
    Eigen::VectorXd action(1);
    env->Reset(1);
    for (int k = 0; k <= steps; ++k) {
      episode.t[k] = k * spec.dt;
      episode.x.row(k) = env->state().transpose();
      if (k == steps) break;
      policy.Act(k, env->state(), action);
      episode.u(k, 0) = action[0];
      env->Step(action);
    }
    episode.u(steps, 0) = episode.u(steps - 1, 0);  // the last row's action is never used

    sysid::Trajectory data;
    data.source = "Pendulum-v1 rollout";
    data.state_names = spec.state_names;
    data.control_names = {"torque"};
    data.episodes.push_back(episode);

    sysid::FitOptions options;
    options.time = sysid::TimeKind::kDiscrete;
    options.stlsq.threshold = 0.0009;  // the paper's threshold
    const sysid::Library library =
        sysid::LibraryFromSpec("poly:1", data.state_names, data.control_names)
            .Concatenate(sysid::Library::FromStrings({"sin(theta)", "cos(theta)"}));
    const sysid::FitResult fit = sysid::FitModel(data, library, options);
    std::cout << fit.model.Equations() << "\n\n";

    const validation::ModelCheck check = validation::CheckModel(fit.model, "Pendulum-v1");
    if (check.max_coefficient_error) {
      std::printf("largest coefficient error against the true dynamics: %.3g\n",
                  *check.max_coefficient_error);
    }
    std::printf("support: %d found, %d spurious, %d missed; gate %s\n", check.terms_found,
                check.terms_spurious, check.terms_missed, check.gate.passed ? "passed" : "failed");
    for (const std::string& reason : check.gate.reasons) std::printf("  %s\n", reason.c_str());
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << '\n';
    return 2;
  }
  return 0;
}
