#include "sysid/trajectory.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace sysid {
namespace {

// One contiguous range of table rows [begin, end) that makes an episode.
struct RowRange {
  long begin;
  long end;
  double id;
};

// The episode column's index, or -1 when the whole table is one episode.
int EpisodeColumn(const Table& table, const TrajectoryColumns& columns) {
  if (columns.episode) return table.RequireColumn(*columns.episode, "the episode column");
  // The default "episode" column only counts when no other role claims that name.
  constexpr std::string_view kDefault = "episode";
  if (columns.time == kDefault) return -1;
  for (const auto* names : {&columns.state, &columns.control}) {
    for (const std::string& name : *names) {
      if (name == kDefault) return -1;
    }
  }
  return table.ColumnIndex(kDefault);
}

std::vector<RowRange> SplitEpisodes(const Table& table, int episode_column) {
  const long num_rows = table.num_rows();
  if (num_rows == 0) return {};
  if (episode_column < 0) return {{0, num_rows, 0.0}};
  std::vector<RowRange> ranges;
  std::unordered_map<double, long> first_row;  // episode id -> first row
  for (long row = 0; row < num_rows; ++row) {
    const double id = table.values(row, episode_column);
    if (std::isnan(id)) {
      table.ThrowAtCell(row, episode_column,
                        "empty cell in the episode column '" + table.names[episode_column] +
                            "'; expected the episode's id on every row");
    }
    if (!ranges.empty() && ranges.back().id == id) continue;
    if (!ranges.empty()) ranges.back().end = row;
    const auto [previous, inserted] = first_row.emplace(id, row);
    if (!inserted) {
      std::ostringstream what;
      what << "episode " << FormatDouble(id) << " appears again after episode "
           << FormatDouble(ranges.back().id) << " (it started on line "
           << table.LineOf(previous->second) << "); expected the rows of each episode together";
      table.ThrowAtCell(row, episode_column, what.str());
    }
    ranges.push_back({row, num_rows, id});
  }
  return ranges;
}

// The row-by-row copy of one episode with every check, in file order: the time present and
// strictly increasing, every state present, every control present except on the episode's last
// row, where the previous control is held (the `sindy record` layout: the final state has no
// action). Throws at the first bad cell.
void CheckedCopy(const Table& table, const TrajectoryColumns& columns, const RowRange& range,
                 int time_column, const std::vector<int>& state_columns,
                 const std::vector<int>& control_columns, Episode& episode) {
  const long num_samples = range.end - range.begin;
  const int n = static_cast<int>(state_columns.size());
  const int m = static_cast<int>(control_columns.size());
  for (long k = 0; k < num_samples; ++k) {
    const long row = range.begin + k;
    const double t = table.values(row, time_column);
    if (std::isnan(t)) {
      table.ThrowAtCell(
          row, time_column,
          "empty cell in the time column '" + columns.time + "'; expected a time on every row");
    }
    if (k > 0 && !(t > episode.t(k - 1))) {
      std::ostringstream what;
      what << "time " << FormatDouble(t) << " in column '" << columns.time
           << "' is not after the previous row's " << FormatDouble(episode.t(k - 1)) << " (line "
           << table.LineOf(row - 1) << "); expected strictly increasing times within an episode";
      table.ThrowAtCell(row, time_column, what.str());
    }
    episode.t(k) = t;
    for (int j = 0; j < n; ++j) {
      const double value = table.values(row, state_columns[j]);
      if (std::isnan(value)) {
        table.ThrowAtCell(row, state_columns[j],
                          "empty cell in the state column '" + columns.state[j] +
                              "'; expected a value on every row");
      }
      episode.x(k, j) = value;
    }
    for (int j = 0; j < m; ++j) {
      const double value = table.values(row, control_columns[j]);
      if (!std::isnan(value)) {
        episode.u(k, j) = value;
        continue;
      }
      if (k + 1 < num_samples) {
        table.ThrowAtCell(row, control_columns[j],
                          "empty cell in the control column '" + columns.control[j] +
                              "'; expected a value on every row but an episode's last");
      }
      if (k == 0) {
        table.ThrowAtCell(row, control_columns[j],
                          "empty cell in the control column '" + columns.control[j] +
                              "' on the only row of episode " + FormatDouble(range.id) +
                              "; expected a value (there is no previous row to hold)");
      }
      episode.u(k, j) = episode.u(k - 1, j);
    }
  }
}

}  // namespace

long Trajectory::num_samples() const {
  long total = 0;
  for (const Episode& episode : episodes) total += episode.num_samples();
  return total;
}

Eigen::MatrixXd Trajectory::StackedStates() const {
  Eigen::MatrixXd stacked(num_samples(), state_dim());
  long row = 0;
  for (const Episode& episode : episodes) {
    stacked.middleRows(row, episode.num_samples()) = episode.x;
    row += episode.num_samples();
  }
  return stacked;
}

Eigen::MatrixXd Trajectory::StackedControls() const {
  Eigen::MatrixXd stacked(num_samples(), control_dim());
  long row = 0;
  for (const Episode& episode : episodes) {
    stacked.middleRows(row, episode.num_samples()) = episode.u;
    row += episode.num_samples();
  }
  return stacked;
}

void TrajectoryColumns::Validate() const {
  if (state.empty()) {
    throw std::invalid_argument("TrajectoryColumns::state is empty; expected at least one state");
  }
  // Every name may play one role only.
  std::unordered_map<std::string, std::string> roles;
  const auto claim = [&roles](const std::string& name, const std::string& role) {
    if (name.empty()) {
      throw std::invalid_argument("TrajectoryColumns: empty column name as " + role);
    }
    const auto [previous, inserted] = roles.emplace(name, role);
    if (!inserted) {
      throw std::invalid_argument("TrajectoryColumns: column '" + name + "' is used twice (as " +
                                  previous->second + " and as " + role +
                                  "); expected each column in one role");
    }
  };
  claim(time, "the time");
  if (episode) claim(*episode, "the episode");
  for (const std::string& name : state) claim(name, "a state");
  for (const std::string& name : control) claim(name, "a control");
}

Trajectory MakeTrajectory(const Table& table, const TrajectoryColumns& columns) {
  columns.Validate();
  const int time_column = table.RequireColumn(columns.time, "the time column");
  std::vector<int> state_columns;
  for (const std::string& name : columns.state) {
    state_columns.push_back(table.RequireColumn(name, "a state"));
  }
  std::vector<int> control_columns;
  for (const std::string& name : columns.control) {
    control_columns.push_back(table.RequireColumn(name, "a control"));
  }
  const int episode_column = EpisodeColumn(table, columns);

  Trajectory trajectory;
  trajectory.source = table.source;
  trajectory.state_names = columns.state;
  trajectory.control_names = columns.control;
  const int n = static_cast<int>(state_columns.size());
  const int m = static_cast<int>(control_columns.size());

  for (const RowRange& range : SplitEpisodes(table, episode_column)) {
    const long num_samples = range.end - range.begin;
    Episode episode;
    episode.id = range.id;
    episode.lines.resize(static_cast<std::size_t>(num_samples));
    for (long k = 0; k < num_samples; ++k) {
      episode.lines[static_cast<std::size_t>(k)] = table.LineOf(range.begin + k);
    }
    // The table is column-major: copy whole column segments, then check them. Any problem sends
    // the episode through the row-by-row pass, which reports the first bad cell in file order.
    const auto column = [&](int c) { return table.values.col(c).segment(range.begin, num_samples); };
    episode.t = column(time_column);
    episode.x.resize(num_samples, n);
    for (int j = 0; j < n; ++j) episode.x.col(j) = column(state_columns[j]);
    episode.u.resize(num_samples, m);
    for (int j = 0; j < m; ++j) episode.u.col(j) = column(control_columns[j]);
    bool clean = !episode.t.hasNaN() && !episode.x.hasNaN() &&
                 (m == 0 || !episode.u.topRows(std::max<long>(num_samples - 1, 0)).hasNaN());
    for (long k = 1; clean && k < num_samples; ++k) clean = episode.t(k) > episode.t(k - 1);
    if (!clean || (m > 0 && episode.u.bottomRows(1).hasNaN())) {
      CheckedCopy(table, columns, range, time_column, state_columns, control_columns, episode);
    }
    trajectory.episodes.push_back(std::move(episode));
  }
  return trajectory;
}

double UniformTimeStep(const Trajectory& trajectory, double relative_tolerance) {
  // The first step of the first episode with two samples sets the reference.
  double reference = 0.0;
  const Episode* reference_episode = nullptr;
  for (const Episode& episode : trajectory.episodes) {
    if (episode.num_samples() >= 2) {
      reference = episode.t(1) - episode.t(0);
      reference_episode = &episode;
      break;
    }
  }
  if (!reference_episode) {
    throw std::runtime_error(trajectory.source +
                             ": no episode has two samples; expected at least one time step");
  }
  // "line 7", or "episode 2, sample 5" for an episode without source lines.
  const auto where = [](const Episode& episode, long k) {
    if (k < static_cast<long>(episode.lines.size())) {
      return "line " + std::to_string(episode.lines[static_cast<std::size_t>(k)]);
    }
    return "episode " + FormatDouble(episode.id) + ", sample " + std::to_string(k + 1);
  };
  for (const Episode& episode : trajectory.episodes) {
    for (long k = 1; k < episode.num_samples(); ++k) {
      const double step = episode.t(k) - episode.t(k - 1);
      if (std::abs(step - reference) > relative_tolerance * std::abs(reference)) {
        std::ostringstream message;
        message << trajectory.source;
        if (k < static_cast<long>(episode.lines.size())) {
          message << ':' << episode.lines[static_cast<std::size_t>(k)] << ": ";
        } else {
          message << ": " << where(episode, k) << ": ";
        }
        message << "time step " << FormatDouble(step)
                << " (from t = " << FormatDouble(episode.t(k - 1)) << " to "
                << FormatDouble(episode.t(k)) << ") differs from the first step "
                << FormatDouble(reference) << " (" << where(*reference_episode, 1)
                << ") by more than " << relative_tolerance
                << " relative; expected uniform sampling";
        throw std::runtime_error(message.str());
      }
    }
  }
  return reference;
}

}  // namespace sysid
