#include "sysid/metrics.hpp"

#include <limits>
#include <stdexcept>
#include <string>

namespace sysid {

double FitPercent(const Eigen::Ref<const Eigen::VectorXd>& measured,
                  const Eigen::Ref<const Eigen::VectorXd>& predicted) {
  if (measured.size() != predicted.size()) {
    throw std::invalid_argument("FitPercent: " + std::to_string(measured.size()) +
                                " measured values but " + std::to_string(predicted.size()) +
                                " predicted; expected the same number");
  }
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (measured.size() == 0) return kNaN;
  const double mean = measured.mean();
  const double spread = (measured.array() - mean).matrix().norm();  // ‖y − ȳ‖
  if (!(spread > 0.0)) return kNaN;
  return 100.0 * (1.0 - (measured - predicted).norm() / spread);
}

}  // namespace sysid
