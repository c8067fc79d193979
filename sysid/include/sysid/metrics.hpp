#pragma once
// How well a prediction matches measurements: the one definition of the normalised-RMSE fit that
// validation (sindy compare, the validation gate) and rl (the free-run gate) both score with.

#include <Eigen/Core>

namespace sysid {

/// The normalised-RMSE fit in percent, as MATLAB's System Identification Toolbox `compare`
/// defines it (Ljung, System Identification: Theory for the User, 2nd ed., 1999):
///   fit = 100 · (1 − ‖y − ŷ‖₂ / ‖y − ȳ‖₂),   ȳ = (1/N) Σ y_k,
/// for measured values y and predictions ŷ of one signal (N samples). Dimensionless [%] and
/// independent of y's unit: 100 is a perfect prediction, 0 is no better than the constant ȳ, and
/// it is unbounded below (a prediction further from y than ȳ is negative). The norms are
/// computed as Eigen's norm() of the difference vectors (the mean first, then the deviations: two
/// passes). Returns NaN when y is empty or constant (‖y − ȳ‖ = 0: nothing to normalise by).
/// Throws std::invalid_argument "FitPercent: 3 measured values but 2 predicted; ..." when the
/// sizes differ.
double FitPercent(const Eigen::Ref<const Eigen::VectorXd>& measured,
                  const Eigen::Ref<const Eigen::VectorXd>& predicted);

}  // namespace sysid
