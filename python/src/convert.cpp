// numpy arrays in and out, and the episodes of a trajectory, with the checks that make a bad
// argument a ValueError naming the argument, the episode, the row and the column.

#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

#include "common.hpp"
#include "sysid/csv.hpp"
#include "sysid/expression.hpp"

namespace sindy_python {

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

DoubleArray AsDoubleArray(py::handle value, const std::string& what) {
  if (value.is_none()) throw std::invalid_argument(what + ": expected an array, got None");
  DoubleArray array = DoubleArray::ensure(value);
  if (!array) {
    PyErr_Clear();
    throw std::invalid_argument(what + ": expected an array of numbers, got " +
                                std::string(py::str(py::type::of(value).attr("__name__"))));
  }
  return array;
}

// The items of a list or tuple, or [value] for anything else (one episode given bare).
std::vector<py::handle> Items(const py::handle& value) {
  std::vector<py::handle> items;
  if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
    for (py::handle item : value) items.push_back(item);
  } else {
    items.push_back(value);
  }
  return items;
}

std::string Episode(const std::string& what, std::size_t e, std::size_t count) {
  return count > 1 ? what + " (episode " + std::to_string(e) + ")" : what;
}

}  // namespace

Eigen::MatrixXd ToMatrix(py::handle value, const std::string& what, OneD one_d, long columns,
                         bool allow_non_finite) {
  const DoubleArray array = AsDoubleArray(value, what);
  Eigen::MatrixXd out;
  if (array.ndim() == 1) {
    const Eigen::VectorXd values = Eigen::Map<const Eigen::VectorXd>(array.data(), array.shape(0));
    if (one_d == OneD::kColumn) {
      out = values;  // N × 1
    } else {
      out = values.transpose();  // 1 × N
    }
  } else if (array.ndim() == 2) {
    // C order (c_style above): a row-major view, copied into the column-major matrix.
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    out = Eigen::Map<const RowMajor>(array.data(), array.shape(0), array.shape(1));
  } else {
    throw std::invalid_argument(what + ": expected a 1-D or 2-D array (samples x signals), got " +
                                std::to_string(array.ndim()) + "-D");
  }
  if (columns >= 0 && out.cols() != columns) {
    throw std::invalid_argument(what + ": has " + std::to_string(out.cols()) +
                                " column(s); expected " + std::to_string(columns));
  }
  if (!allow_non_finite) {
    for (Eigen::Index i = 0; i < out.rows(); ++i) {
      for (Eigen::Index j = 0; j < out.cols(); ++j) {
        if (!std::isfinite(out(i, j))) {
          throw std::invalid_argument(what + ": row " + std::to_string(i) + ", column " +
                                      std::to_string(j) + " is " + sysid::FormatDouble(out(i, j)) +
                                      "; every value must be finite");
        }
      }
    }
  }
  return out;
}

Eigen::VectorXd ToVector(py::handle value, const std::string& what, long size) {
  const DoubleArray array = AsDoubleArray(value, what);
  if (array.ndim() > 1) {
    throw std::invalid_argument(what + ": expected a 1-D array, got " +
                                std::to_string(array.ndim()) + "-D");
  }
  const Eigen::VectorXd values = ToMatrix(array, what, OneD::kColumn, -1, true).col(0);
  if (size >= 0 && values.size() != size) {
    throw std::invalid_argument(what + ": has " + std::to_string(values.size()) +
                                " entries; expected " + std::to_string(size));
  }
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      throw std::invalid_argument(what + ": entry " + std::to_string(i) + " is " +
                                  sysid::FormatDouble(values[i]) + "; every value must be finite");
    }
  }
  return values;
}

py::array_t<double> ToNumpy(const Eigen::MatrixXd& matrix) {
  py::array_t<double> out({matrix.rows(), matrix.cols()});  // C order
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::Map<RowMajor>(out.mutable_data(), matrix.rows(), matrix.cols()) = matrix;
  return out;
}

py::array_t<double> ToNumpy(const Eigen::VectorXd& vector) {
  py::array_t<double> out(vector.size());
  Eigen::Map<Eigen::VectorXd>(out.mutable_data(), vector.size()) = vector;
  return out;
}

EpisodeArrays ReadEpisodes(const py::handle& xs, const py::handle& ts, const py::handle& us,
                           long num_states, long num_controls, const std::string& what) {
  const std::vector<py::handle> x_items = Items(xs);
  const std::vector<py::handle> t_items = Items(ts);
  const std::size_t count = x_items.size();
  if (count == 0) throw std::invalid_argument(what + ": no episodes (an empty list)");
  if (t_items.size() != count) {
    throw std::invalid_argument("t: " + std::to_string(t_items.size()) + " time arrays for " +
                                std::to_string(count) + " episode(s) of " + what +
                                "; give one per episode, or a sampling interval");
  }
  std::vector<py::handle> u_items;
  if (!us.is_none()) {
    u_items = Items(us);
    if (u_items.size() != count) {
      throw std::invalid_argument("u: " + std::to_string(u_items.size()) + " control arrays for " +
                                  std::to_string(count) + " episode(s) of " + what);
    }
  } else if (num_controls > 0) {
    throw std::invalid_argument("u: required, with " + std::to_string(num_controls) +
                                " column(s): the model has controls");
  }
  EpisodeArrays out;
  for (std::size_t e = 0; e < count; ++e) {
    const std::string x_name = Episode(what, e, count);
    Eigen::MatrixXd x = ToMatrix(x_items[e], x_name, OneD::kColumn);
    if (x.rows() == 0) throw std::invalid_argument(x_name + ": has no samples");
    if (num_states < 0) num_states = x.cols();
    if (x.cols() != num_states) {
      throw std::invalid_argument(x_name + ": has " + std::to_string(x.cols()) +
                                  " column(s); expected " + std::to_string(num_states) +
                                  " (one per state)");
    }
    const std::string t_name = Episode("t", e, count);
    Eigen::VectorXd t = ToVector(t_items[e], t_name);
    if (t.size() != x.rows()) {
      throw std::invalid_argument(t_name + ": has " + std::to_string(t.size()) + " times, but " +
                                  x_name + " has " + std::to_string(x.rows()) + " samples");
    }
    for (Eigen::Index k = 1; k < t.size(); ++k) {
      if (!(t[k] > t[k - 1])) {
        throw std::invalid_argument(t_name + ": t[" + std::to_string(k) +
                                    "] = " + sysid::FormatDouble(t[k]) + " is not after t[" +
                                    std::to_string(k - 1) + "] = " + sysid::FormatDouble(t[k - 1]) +
                                    "; times must increase strictly");
      }
    }
    Eigen::MatrixXd u(x.rows(), 0);
    if (!u_items.empty()) {
      const std::string u_name = Episode("u", e, count);
      u = ToMatrix(u_items[e], u_name, OneD::kColumn);
      if (num_controls < 0) num_controls = u.cols();
      if (u.cols() != num_controls) {
        throw std::invalid_argument(u_name + ": has " + std::to_string(u.cols()) +
                                    " column(s); expected " + std::to_string(num_controls) +
                                    " (one per control)");
      }
      if (u.rows() != x.rows()) {
        throw std::invalid_argument(u_name + ": has " + std::to_string(u.rows()) + " rows, but " +
                                    x_name + " has " + std::to_string(x.rows()) + " samples");
      }
    }
    out.x.push_back(std::move(x));
    out.t.push_back(std::move(t));
    out.u.push_back(std::move(u));
  }
  return out;
}

sysid::Trajectory MakeTrajectory(EpisodeArrays episodes, std::vector<std::string> state_names,
                                 std::vector<std::string> control_names,
                                 const std::string& source) {
  std::set<std::string> seen;
  for (const auto* names : {&state_names, &control_names}) {
    const char* role = names == &state_names ? "feature_names" : "control_names";
    for (const std::string& name : *names) {
      sysid::RequireValidVariableName(name, role);
      if (!seen.insert(name).second) {
        throw std::invalid_argument(std::string(role) + ": '" + name +
                                    "' names two signals; every state and control needs its own "
                                    "name");
      }
    }
  }
  sysid::Trajectory trajectory;
  trajectory.source = source;
  const long n = static_cast<long>(state_names.size());
  const long m = static_cast<long>(control_names.size());
  for (std::size_t e = 0; e < episodes.x.size(); ++e) {
    if (episodes.x[e].cols() != n) {
      throw std::invalid_argument("feature_names: " + std::to_string(n) + " names for " +
                                  std::to_string(episodes.x[e].cols()) + " state columns");
    }
    if (episodes.u[e].cols() != m) {
      throw std::invalid_argument("control_names: " + std::to_string(m) + " names for " +
                                  std::to_string(episodes.u[e].cols()) + " control columns");
    }
    sysid::Episode episode;
    episode.t = std::move(episodes.t[e]);
    episode.x = std::move(episodes.x[e]);
    episode.u = std::move(episodes.u[e]);
    episode.id = static_cast<double>(e);
    trajectory.episodes.push_back(std::move(episode));
  }
  trajectory.state_names = std::move(state_names);
  trajectory.control_names = std::move(control_names);
  return trajectory;
}

sysid::Trajectory ModelTrajectory(const sysid::SparseModel& model, const py::handle& xs,
                                  const py::handle& ts, const py::handle& us,
                                  const std::string& what) {
  if (model.control_dim() == 0 && !us.is_none()) {
    // u of zero columns is harmless; anything else is a mistake.
    for (py::handle item : Items(us)) {
      if (ToMatrix(item, "u", OneD::kColumn).cols() != 0) {
        throw std::invalid_argument("u: the model has no controls; pass u=None");
      }
    }
    return MakeTrajectory(ReadEpisodes(xs, ts, py::none(), model.state_dim(), 0, what),
                          model.state_names(), model.control_names(), what);
  }
  return MakeTrajectory(ReadEpisodes(xs, ts, us, model.state_dim(), model.control_dim(), what),
                        model.state_names(), model.control_names(), what);
}

integrators::ControlHold ParseHold(const std::string& text, const std::string& option) {
  try {
    return integrators::ParseControlHold(text);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(option + " " + e.what());
  }
}

}  // namespace sindy_python
