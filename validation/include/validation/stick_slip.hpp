#pragma once
// A simulated electromechanical linear drive with stick-slip friction, measured as a real one is:
// 1 kHz samples with timing jitter, an encoder that quantises the position, and a force command
// that is sometimes below the friction level (the carriage sticks) and sometimes above it (it
// slips). The data of the stick-slip tests and of the README's diagnosis walk-through
// (`sindy validate --stick-slip-data FILE` writes it).
//
// Physics (SI units):   x' = v,   m v' = F − F_c sign(v) − c v − F_0
//   m    moving mass [kg]            F_c  Coulomb friction [N]
//   c    viscous friction [N·s/m]    F_0  constant load, e.g. a cable or a tilt [N]
//   F    the force command [N], held between samples (zero-order hold)
// On v = 0 the carriage sticks while |F − F_0| <= F_c (Filippov sliding, integrators/switching.hpp).
// The true trajectory is integrated with CVODE and event location at rtol 1e-10; the measured
// position is round(x/q)·q, the sample times t_k = k·Δt + ε_k with ε_k ~ N(0, (jitter·Δt)²).

#include <cstdint>

#include "sysid/trajectory.hpp"

namespace validation {

struct StickSlipOptions {
  double mass = 0.5;        // m [kg]
  double coulomb = 1.0;     // F_c [N]
  double viscous = 2.0;     // c [N·s/m]
  double load = 0.0;        // F_0 [N]
  double rate = 1000.0;     // sampling rate 1/Δt [Hz]; > 0
  double duration = 25.0;   // [s]; at least 10 samples
  /// The force: a level uniform in [−force_amplitude, force_amplitude] [N], held for a time
  /// uniform in [min_hold, max_hold] [s], then the next level.
  double force_amplitude = 3.0;
  double min_hold = 0.1;
  double max_hold = 0.5;
  /// Encoder resolution q [m] (0: no quantisation); >= 0.
  double quantisation = 1e-5;
  /// Timing jitter, the standard deviation of the sample-time error relative to Δt; in [0, 0.1].
  double jitter = 2e-5;
  std::uint64_t seed = 1;
  /// Throws std::invalid_argument naming the first field out of range.
  void Validate() const;
};

/// The measurements: one episode, state "x" (the quantised position [m]), control "F" [N], the
/// jittered times [s]. `true_states` (optional) receives the exact x and v at those times.
sysid::Trajectory SimulateStickSlip(const StickSlipOptions& options = {},
                                    Eigen::MatrixXd* true_states = nullptr);

}  // namespace validation
