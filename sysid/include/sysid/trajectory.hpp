#pragma once
// Trajectories: episodes of time, states and controls, the data every fit starts from.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "sysid/csv.hpp"

namespace sysid {

/// One contiguous recording. Rows are samples in time order.
struct Episode {
  Eigen::VectorXd t;        // N sample times [s], strictly increasing
  Eigen::MatrixXd x;        // N × n states
  Eigen::MatrixXd u;        // N × m controls (m may be 0); u.row(k) acts over [t_k, t_{k+1})
  std::vector<long> lines;  // source line of each row (for messages); may be empty
  double id = 0.0;          // the value of the episode column (0 without one)
  long num_samples() const { return static_cast<long>(t.size()); }
};

/// One or more episodes of the same signals.
struct Trajectory {
  std::string source;                      // where it came from, for messages
  std::vector<std::string> state_names;    // n names
  std::vector<std::string> control_names;  // m names
  std::vector<Episode> episodes;
  int state_dim() const { return static_cast<int>(state_names.size()); }
  int control_dim() const { return static_cast<int>(control_names.size()); }
  long num_samples() const;
  /// All episodes' states stacked (Σ N × n), and controls (Σ N × m), in episode order.
  Eigen::MatrixXd StackedStates() const;
  Eigen::MatrixXd StackedControls() const;
};

/// Which columns of a table make a trajectory.
struct TrajectoryColumns {
  std::vector<std::string> state;    // required, non-empty
  std::vector<std::string> control;  // may be empty
  /// The time column (CLI `--time`).
  std::string time = "t";
  /// The episode column (CLI `--episode`). Unset: the column "episode" if the table has one and
  /// it is not named as a state, control or time, otherwise the whole table is one episode. A
  /// change of its value starts a new episode.
  std::optional<std::string> episode;
  /// Throws std::invalid_argument for an empty state list or a name used twice.
  void Validate() const;
};

/// Splits a table into episodes, keeping each row's source line in Episode::lines. Throws
/// std::invalid_argument for invalid `columns`, and std::runtime_error "path:line:column: ..." for
/// a missing column, an empty cell in a state, time or episode column, an empty control cell
/// anywhere but on an episode's last row (the `sindy record` layout; it is then set to the previous
/// row's control), time that does not strictly increase inside an episode ("time 0.1 in column 't'
/// is not after the previous row's 0.1 (line 3)"), and an episode id that comes back after another
/// episode (episodes must be contiguous).
Trajectory MakeTrajectory(const Table& table, const TrajectoryColumns& columns);

/// The common sampling interval of every episode [s]. Throws std::runtime_error naming the line
/// where a step differs from the first step by more than `relative_tolerance` (relative), or when
/// no episode has two samples. Discrete-time fits need uniform sampling.
double UniformTimeStep(const Trajectory& trajectory, double relative_tolerance = 1e-6);

}  // namespace sysid
