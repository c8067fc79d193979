#!/usr/bin/env python3
"""One SAC update, this project's (rl::Sac, bench_rl's BM_SacUpdate) against PyTorch's, measured
side by side on the same core: alternating rounds of each, the median of each side's rounds.

Both do the same update on Pendulum's dimensions (3 observations, 1 action): two hidden layers of
256 (ReLU), batch 256, float32, twin critics with target critics, a tanh-squashed Gaussian actor,
automatic entropy tuning, Adam (3e-4) and Polyak averaging (tau 0.005), one thread each. The
PyTorch side is written for its best case: the critics' parameters are frozen while the actor's
loss is back-propagated (stable-baselines3 computes and discards those gradients), the optimisers
skip zero_grad allocations (set_to_none) and the Polyak step uses the fused foreach kernels.

    cmake --build build --target bench_sac_side_by_side
    python3 bench/bench_sac_side_by_side.py --bench-rl build/bench/bench_rl [--rounds 5]

Needs PyTorch (Debian: apt-get install python3-torch); without it the script says so and exits 2.
Debian's PyTorch multiplies matrices with the system's BLAS; when OpenBLAS is installed
(apt-get install libopenblas0-pthread) the PyTorch side runs on it, single-threaded, whatever the
system's default BLAS is, since OpenBLAS is the faster one here (its rate is printed).
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

OPENBLAS_DIR = "/usr/lib/x86_64-linux-gnu/openblas-pthread"


def torch_updates_per_second(seconds, torch):
    torch.manual_seed(1)
    obs_dim, act_dim, hidden, batch = 3, 1, 256, 256

    def mlp(inputs, outputs):
        return torch.nn.Sequential(torch.nn.Linear(inputs, hidden), torch.nn.ReLU(),
                                   torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
                                   torch.nn.Linear(hidden, outputs))

    actor = mlp(obs_dim, 2 * act_dim)
    critics = [mlp(obs_dim + act_dim, 1) for _ in range(2)]
    targets = [mlp(obs_dim + act_dim, 1) for _ in range(2)]
    for target, critic in zip(targets, critics):
        target.load_state_dict(critic.state_dict())
        target.requires_grad_(False)
    critic_parameters = [p for c in critics for p in c.parameters()]
    actor_opt = torch.optim.Adam(actor.parameters(), lr=3e-4)
    critic_opt = torch.optim.Adam(critic_parameters, lr=3e-4)
    log_alpha = torch.zeros(1, requires_grad=True)
    alpha_opt = torch.optim.Adam([log_alpha], lr=3e-4)
    target_entropy = -float(act_dim)
    gamma, tau = 0.99, 0.005
    target_parameters = [p for t in targets for p in t.parameters()]

    def sample(observations):
        out = actor(observations)
        mu, log_std = out[:, :act_dim], out[:, act_dim:].clamp(-20.0, 2.0)
        std = log_std.exp()
        u = mu + std * torch.randn_like(mu)
        action = torch.tanh(u)
        log_prob = (-0.5 * ((u - mu) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(1)
        log_prob = log_prob - (2.0 * (math.log(2.0) - u - torch.nn.functional.softplus(-2.0 * u))).sum(1)
        return action, log_prob

    generator = torch.Generator().manual_seed(2)
    buffer_obs = torch.randn(10000, obs_dim, generator=generator)
    buffer_next = torch.randn(10000, obs_dim, generator=generator)
    buffer_act = torch.tanh(torch.randn(10000, act_dim, generator=generator))
    buffer_rew = -(buffer_obs ** 2).sum(1)

    def update():
        index = torch.randint(0, 10000, (batch,))
        obs, act, rew, nxt = buffer_obs[index], buffer_act[index], buffer_rew[index], buffer_next[index]
        alpha = log_alpha.exp().detach()
        with torch.no_grad():
            next_action, next_log_prob = sample(nxt)
            next_input = torch.cat([nxt, next_action], 1)
            q_next = torch.min(targets[0](next_input), targets[1](next_input)).squeeze(1)
            y = rew + gamma * (q_next - alpha * next_log_prob)
        critic_input = torch.cat([obs, act], 1)
        critic_loss = sum(0.5 * ((c(critic_input).squeeze(1) - y) ** 2).mean() for c in critics)
        critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        critic_opt.step()
        for c in critics:
            c.requires_grad_(False)
        action, log_prob = sample(obs)
        pi_input = torch.cat([obs, action], 1)
        q_pi = torch.min(critics[0](pi_input), critics[1](pi_input)).squeeze(1)
        actor_loss = (alpha * log_prob - q_pi).mean()
        actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        actor_opt.step()
        for c in critics:
            c.requires_grad_(True)
        alpha_loss = -(log_alpha * (log_prob.detach() + target_entropy)).mean()
        alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        alpha_opt.step()
        with torch.no_grad():
            torch._foreach_mul_(target_parameters, 1.0 - tau)
            torch._foreach_add_(target_parameters, critic_parameters, alpha=tau)

    for _ in range(20):  # warm-up
        update()
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        update()
        count += 1
    return count / (time.perf_counter() - start)


def project_updates_per_second(bench_rl, seconds):
    out = subprocess.run([bench_rl, "--benchmark_filter=BM_SacUpdate/256/256",
                          f"--benchmark_min_time={seconds}", "--benchmark_format=json"],
                         check=True, capture_output=True, text=True).stdout
    run = json.loads(out)["benchmarks"][0]
    return run["updates/s"], run["of_gemm"], run["gemm_GFLOP/s"]


def torch_round(seconds):
    """One PyTorch round in a fresh interpreter (so that its BLAS can be chosen)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    if os.path.exists(os.path.join(OPENBLAS_DIR, "libblas.so.3")):
        env["LD_LIBRARY_PATH"] = OPENBLAS_DIR + os.pathsep + env.get("LD_LIBRARY_PATH", "")
    out = subprocess.run([sys.executable, __file__, "--torch-round", str(seconds)], env=env,
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def blas_library():
    """The BLAS this process loaded (from its memory maps)."""
    with open("/proc/self/maps") as maps:
        for line in maps:
            name = line.split()[-1]
            if "blas" in os.path.basename(name):
                return os.path.realpath(name)
    return "none loaded"


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--torch-round":
        import torch
        torch.set_num_threads(1)
        rate = torch_updates_per_second(float(sys.argv[2]), torch)
        print(json.dumps({"rate": rate, "version": torch.__version__, "blas": blas_library()}))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bench-rl", required=True, help="path of build/bench/bench_rl")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=3.0, help="per side and round")
    args = parser.parse_args()
    try:
        import torch  # noqa: F401  (only to fail early)
    except ImportError:
        print("PyTorch is not installed (Debian: apt-get install python3-torch)", file=sys.stderr)
        return 2
    ours, theirs, shares, gemm = [], [], [], []
    info = {}
    for _ in range(args.rounds):
        rate, share, gflops = project_updates_per_second(args.bench_rl, args.seconds)
        ours.append(rate)
        shares.append(share)
        gemm.append(gflops)
        info = torch_round(args.seconds)
        theirs.append(info["rate"])
    o, t = statistics.median(ours), statistics.median(theirs)
    print(f"SAC update, 256x256, batch 256, one thread, {args.rounds} alternating rounds (medians)")
    print(f"  sindy rl::Sac          {o:8.1f} updates/s  ({statistics.median(shares):.0%} of the "
          f"{statistics.median(gemm):.0f} GFLOP/s float GEMM rate measured in the same run)")
    print(f"  PyTorch {info['version']:<14} {t:8.1f} updates/s  (BLAS {info['blas']})")
    print(f"  ratio                  {o / t:8.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
