#pragma once
// The ERK run with a hook after every sample, for the automatic method choice (adaptive.cpp),
// which watches the explicit method's work and stops it when the model turns stiff. Private to
// the integrators library.

#include <Eigen/Core>
#include <functional>

#include "integrators/arkode.hpp"

namespace integrators::internal {

/// Called after sample `sample` (>= 1) was reached with state x, having taken
/// `steps_in_interval` accepted steps since sample − 1. Returning true ends the run there, as a
/// success holding samples 0..sample.
using SampleMonitor =
    std::function<bool(Eigen::Index sample, long steps_in_interval, const Eigen::VectorXd& x)>;

/// What ErkIntegrator::Integrate does (the inputs checked by the caller under its own name), with
/// the monitor asked after every sample when it is non-null. `stopped` says the monitor ended the
/// run (at the last row of result.states).
struct ErkRun {
  SimulationResult result;
  bool stopped = false;
};
ErkRun IntegrateErk(const OdeSystem& system, const Eigen::VectorXd& x0,
                    const Eigen::VectorXd& times, const Eigen::MatrixXd& controls,
                    const ErkOptions& options, const SampleMonitor* monitor);

}  // namespace integrators::internal
