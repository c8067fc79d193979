#include "validation/prediction.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <exception>
#include <sstream>
#include <thread>
#include <stdexcept>

#include "integrators/rk4.hpp"
#include "integrators/switching.hpp"

#include <memory>
#include <optional>

namespace validation {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ",") + name;
  return out;
}

// The data must carry the model's signals in the model's order.
void CheckSignals(const sysid::SparseModel& model, const sysid::Trajectory& data,
                  const char* caller) {
  if (data.state_names != model.state_names() || data.control_names != model.control_names()) {
    std::ostringstream message;
    message << caller << ": the data " << data.source << " has states [" << JoinNames(data.state_names)
            << "] and controls [" << JoinNames(data.control_names) << "]; the model needs states ["
            << JoinNames(model.state_names()) << "] and controls ["
            << JoinNames(model.control_names()) << "]";
    throw std::invalid_argument(message.str());
  }
}

// The integrator options of a continuous model's runs with `method`: the free runs take
// options.free_run_method, the CVODE windows BDF.
integrators::AdaptiveOptions SimulationOptionsFor(const PredictionOptions& options,
                                                  integrators::AdaptiveOptions::Method method) {
  integrators::AdaptiveOptions simulation;
  simulation.method = method;
  simulation.relative_tolerance = options.relative_tolerance;
  simulation.absolute_tolerance = options.absolute_tolerance;
  simulation.control_hold = options.control_hold;
  return simulation;
}

bool AllFinite(const std::vector<double>& values) {
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

// Steps one window in place: x (n) is advanced over sample intervals with the episode's controls,
// a discrete model by its map, a continuous one by integrators::Rk4Step (rk4_substeps steps per
// interval). Every buffer is allocated once per episode.
class WindowStepper {
 public:
  WindowStepper(const sysid::SparseModel& model, const sysid::Episode& episode,
                const PredictionOptions& options, int substeps)
      : model_(model),
        episode_(episode),
        options_(options),
        substeps_(substeps),
        n_(model.state_dim()),
        m_(model.control_dim()),
        u_start_(std::max(m_, 1)),
        u_middle_(std::max(m_, 1)),
        u_end_(std::max(m_, 1)),
        next_(n_),
        work_(5 * n_) {
    if (model.time() == sysid::TimeKind::kContinuous && model.switch_dim() > 0) {
      ode_ = model.AsOde();
      modes_.emplace(*ode_);
    }
  }

  // A window starts at sample j with state x: a model with switching functions decides its
  // modes there (integrators::SwitchingModes::Reset).
  void Start(long j, const std::vector<double>& x) {
    if (!modes_) return;
    Control(j, 0.0, u_start_);
    modes_->Reset(episode_.t[j], Eigen::Map<const Eigen::VectorXd>(x.data(), n_),
                  Eigen::Map<const Eigen::VectorXd>(u_start_.data(), m_));
  }

  // Advances x from sample i to sample i + 1. Returns false when the state became non-finite.
  bool Step(long i, std::vector<double>& x) {
    if (model_.time() == sysid::TimeKind::kDiscrete) {
      Control(i, 0.0, u_start_);
      model_.Evaluate(x.data(), u_start_.data(), next_.data());
      x.swap(next_);
      return AllFinite(x);
    }
    const double interval = episode_.t[i + 1] - episode_.t[i];
    const double h = interval / substeps_;
    if (modes_) return StepWithEvents(i, h, x);
    const auto rhs = [this](integrators::Rk4Stage stage, const double* state, double* dxdt) {
      const std::vector<double>& u = stage == integrators::Rk4Stage::kStart    ? u_start_
                                     : stage == integrators::Rk4Stage::kMiddle ? u_middle_
                                                                               : u_end_;
      model_.Evaluate(state, u.data(), dxdt);
      return true;
    };
    for (int sub = 0; sub < substeps_; ++sub) {
      // The control at the stage times, as fractions of the sample interval (linear hold).
      Control(i, static_cast<double>(sub) / substeps_, u_start_);
      Control(i, (sub + 0.5) / substeps_, u_middle_);
      Control(i, static_cast<double>(sub + 1) / substeps_, u_end_);
      integrators::Rk4Step(n_, h, x.data(), work_.data(), rhs);
      if (!AllFinite(x)) return false;
    }
    return true;
  }

 private:
  // u at fraction s ∈ [0, 1] of the interval [t_i, t_{i+1}] under the hold.
  void Control(long i, double s, std::vector<double>& u) const {
    for (int c = 0; c < m_; ++c) {
      const double u0 = episode_.u(i, c);
      if (options_.control_hold == integrators::ControlHold::kLinear && s > 0.0 &&
          i + 1 < episode_.num_samples()) {
        u[c] = u0 + s * (episode_.u(i + 1, c) - u0);
      } else {
        u[c] = u0;
      }
    }
  }

  // The RK4 sub-steps of a model with switching functions, each with event location
  // (integrators::Rk4StepWithEvents); under a linear hold each sub-step holds the control of its
  // midpoint (second order, like the hold's own error).
  bool StepWithEvents(long i, double h, std::vector<double>& x) {
    Eigen::Map<Eigen::VectorXd> state(x.data(), n_);
    const Eigen::Map<const Eigen::VectorXd> u(u_middle_.data(), m_);
    for (int sub = 0; sub < substeps_; ++sub) {
      Control(i, (sub + 0.5) / substeps_, u_middle_);
      const double t = episode_.t[i] + sub * h;
      if (sub == 0 && i > 0) modes_->Update(t, state, u);
      if (!integrators::Rk4StepWithEvents(*modes_, t, h, state, u)) return false;
      if (!AllFinite(x)) return false;
    }
    return true;
  }

  const sysid::SparseModel& model_;
  const sysid::Episode& episode_;
  const PredictionOptions& options_;
  int substeps_;
  int n_;
  int m_;
  std::vector<double> u_start_, u_middle_, u_end_, next_, work_;
  std::unique_ptr<integrators::OdeSystem> ode_;
  std::optional<integrators::SwitchingModes> modes_;
};

// Two-pass sums of one state's scored samples.
ErrorMetrics ScoreColumn(const std::vector<double>& y, const std::vector<double>& y_hat) {
  ErrorMetrics metrics;
  metrics.samples = static_cast<long>(y.size());
  // Copies into Eigen's aligned storage: reductions over the vectors' own heap memory would order
  // their terms by its alignment, and the same data could score differently in the last digit.
  const Eigen::VectorXd measured =
      Eigen::Map<const Eigen::VectorXd>(y.data(), static_cast<Eigen::Index>(y.size()));
  const Eigen::VectorXd predicted =
      Eigen::Map<const Eigen::VectorXd>(y_hat.data(), static_cast<Eigen::Index>(y_hat.size()));
  metrics.fit_percent = FitPercent(measured, predicted);
  metrics.rmse = Rmse(measured, predicted);
  return metrics;
}

}  // namespace

double Rmse(const Eigen::Ref<const Eigen::VectorXd>& measured,
            const Eigen::Ref<const Eigen::VectorXd>& predicted) {
  if (measured.size() != predicted.size()) {
    throw std::invalid_argument("Rmse: " + std::to_string(measured.size()) +
                                " measured values but " + std::to_string(predicted.size()) +
                                " predicted; expected the same number");
  }
  if (measured.size() == 0) return kNaN;
  return (measured - predicted).norm() / std::sqrt(static_cast<double>(measured.size()));
}

const char* ToString(WindowIntegrator integrator) {
  switch (integrator) {
    case WindowIntegrator::kRk4:
      return "rk4";
    case WindowIntegrator::kCvode:
      return "cvode";
  }
  return "?";
}

WindowIntegrator ParseWindowIntegrator(std::string_view text) {
  if (text == "rk4") return WindowIntegrator::kRk4;
  if (text == "cvode") return WindowIntegrator::kCvode;
  throw std::invalid_argument("'" + std::string(text) + "': expected rk4 or cvode");
}

void PredictionOptions::Validate() const {
  auto fail = [](const std::string& field, double value, const char* expected) {
    std::ostringstream message;
    message << "PredictionOptions::" << field << " = " << value << "; must be " << expected;
    throw std::invalid_argument(message.str());
  };
  if (skip < 0) fail("skip", static_cast<double>(skip), ">= 0");
  if (!(divergence_factor >= 0.0) || !std::isfinite(divergence_factor)) {
    fail("divergence_factor", divergence_factor, "finite and >= 0");
  }
  if (rk4_substeps < 0) fail("rk4_substeps", rk4_substeps, ">= 0 (0: automatic)");
  if (threads < 0) fail("threads", threads, ">= 0 (0: one per hardware thread)");
  if (!(relative_tolerance > 0.0)) fail("relative_tolerance", relative_tolerance, "> 0");
  if (!(absolute_tolerance > 0.0)) fail("absolute_tolerance", absolute_tolerance, "> 0");
  SimulationOptionsFor(*this, free_run_method).Validate();  // the method
}

namespace {

// Threads for the k-step windows: PredictionOptions::threads, or (0) one per hardware thread, at
// most one per 20000 window steps (below that a thread costs more than it saves).
int WindowThreads(const PredictionOptions& options, long window_steps) {
  const long hardware = std::max<long>(1, std::thread::hardware_concurrency());
  const long wanted = options.threads > 0 ? options.threads : hardware;
  return static_cast<int>(std::clamp<long>(std::min(wanted, window_steps / 20000), 1, 64));
}

}  // namespace

int ChooseRk4Substeps(const sysid::SparseModel& model, const sysid::Trajectory& data,
                      int horizon, const PredictionOptions& options) {
  if (model.time() != sysid::TimeKind::kContinuous) return 1;
  const int n = model.state_dim();
  const Eigen::MatrixXd stacked = data.StackedStates();
  if (stacked.rows() < 2) return kMaxAutoSubsteps;
  const Eigen::VectorXd range =
      (stacked.colwise().maxCoeff() - stacked.colwise().minCoeff()).transpose();
  // Probe windows: up to 16 starts spread evenly over all samples.
  std::vector<std::pair<std::size_t, long>> starts;
  long total = 0;
  for (const sysid::Episode& e : data.episodes) total += std::max<long>(e.num_samples() - 1, 0);
  if (total == 0) return kMaxAutoSubsteps;
  const long every = std::max<long>(1, total / 16);
  long seen = 0;
  for (std::size_t e = 0; e < data.episodes.size(); ++e) {
    const long intervals = std::max<long>(data.episodes[e].num_samples() - 1, 0);
    for (long j = (every - seen % every) % every; j < intervals; j += every) starts.push_back({e, j});
    seen += intervals;
  }
  // One probe window of `substeps` from sample j of episode e: its states at every step.
  const auto window = [&](std::size_t e, long j, int substeps, std::vector<double>& out) {
    const sysid::Episode& episode = data.episodes[e];
    WindowStepper stepper(model, episode, options, substeps);
    std::vector<double> x(static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) x[static_cast<std::size_t>(k)] = episode.x(j, k);
    stepper.Start(j, x);
    out.clear();
    const long length = std::min<long>(horizon, episode.num_samples() - 1 - j);
    for (long s = 1; s <= length; ++s) {
      if (!stepper.Step(j + s - 1, x)) return false;
      out.insert(out.end(), x.begin(), x.end());
    }
    return true;
  };
  std::vector<double> coarse, fine;
  for (int substeps = 1; substeps < kMaxAutoSubsteps; substeps *= 2) {
    bool agree = true;
    for (const auto& [e, j] : starts) {
      if (!window(e, j, substeps, coarse) || !window(e, j, 2 * substeps, fine)) {
        agree = false;
        break;
      }
      for (std::size_t i = 0; i < coarse.size() && agree; ++i) {
        const double scale = range[static_cast<Eigen::Index>(i % static_cast<std::size_t>(n))];
        agree = std::abs(coarse[i] - fine[i]) <= kAutoSubstepTolerance * std::max(scale, 1e-300);
      }
      if (!agree) break;
    }
    if (agree) return substeps;
  }
  return kMaxAutoSubsteps;
}

KStepPredictions PredictKStep(const sysid::SparseModel& model, const sysid::Trajectory& data,
                              const std::vector<int>& horizons,
                              const PredictionOptions& options) {
  options.Validate();
  CheckSignals(model, data, "PredictKStep");
  if (horizons.empty()) throw std::invalid_argument("PredictKStep: no horizon given");
  for (int horizon : horizons) {
    if (horizon < 1) {
      throw std::invalid_argument("PredictKStep: horizon " + std::to_string(horizon) +
                                  "; must be >= 1 step");
    }
  }
  const int n = model.state_dim();
  const int max_horizon = *std::max_element(horizons.begin(), horizons.end());
  const bool use_cvode = model.time() == sysid::TimeKind::kContinuous &&
                         options.window_integrator == WindowIntegrator::kCvode;
  const integrators::AdaptiveOptions cvode =
      SimulationOptionsFor(options, integrators::AdaptiveOptions::Method::kBdf);

  KStepPredictions result;
  result.horizons = horizons;
  if (model.time() == sysid::TimeKind::kContinuous && !use_cvode) {
    result.rk4_substeps = options.rk4_substeps > 0
                              ? options.rk4_substeps
                              : ChooseRk4Substeps(model, data, max_horizon, options);
  }
  result.predicted.resize(horizons.size());
  for (const sysid::Episode& episode : data.episodes) {
    const long num = episode.num_samples();
    for (auto& per_horizon : result.predicted) {
      per_horizon.push_back(Eigen::MatrixXd::Constant(num, n, kNaN));
      if (num > 0) per_horizon.back().row(0) = episode.x.row(0);
    }
    // Writes the state reached after `steps` steps from sample j wherever a horizon reads it.
    auto record = [&](long j, long steps, const double* x) {
      for (std::size_t h = 0; h < horizons.size(); ++h) {
        if (steps == horizons[h] || (j == 0 && steps < horizons[h])) {
          for (int k = 0; k < n; ++k) result.predicted[h].back()(j + steps, k) = x[k];
        }
      }
    };
    // The windows from starts [begin, end): each writes only the rows j + steps of its own start
    // j (distinct across starts), so that ranges of starts run on separate threads with results
    // identical to a serial run.
    const auto run_windows = [&](long begin, long end, long& failed) {
      WindowStepper stepper(model, episode, options, std::max(result.rk4_substeps, 1));
      std::vector<double> x(n);
      for (long j = begin; j < end; ++j) {
        const long length = std::min<long>(max_horizon, num - 1 - j);
        if (use_cvode) {
          const integrators::SimulationResult run =
              model.Simulate(episode.x.row(j).transpose(), episode.t.segment(j, length + 1),
                             episode.u.middleRows(j, length + 1), cvode);
          for (Eigen::Index s = 1; s < run.states.rows(); ++s) {
            record(j, s, run.states.row(s).data());
          }
          if (run.states.rows() < length + 1 || !run.ok()) ++failed;
          continue;
        }
        for (int k = 0; k < n; ++k) x[k] = episode.x(j, k);
        stepper.Start(j, x);
        for (long s = 1; s <= length; ++s) {
          if (!stepper.Step(j + s - 1, x)) {
            ++failed;
            break;
          }
          record(j, s, x.data());
        }
      }
    };
    const long starts = std::max<long>(num - 1, 0);
    const int threads = WindowThreads(options, starts * max_horizon);
    std::vector<long> failed(static_cast<std::size_t>(threads), 0);
    std::vector<std::exception_ptr> errors(static_cast<std::size_t>(threads));
    std::vector<std::thread> pool;
    for (int w = 1; w < threads; ++w) {
      pool.emplace_back([&, w] {
        try {
          run_windows(starts * w / threads, starts * (w + 1) / threads,
                      failed[static_cast<std::size_t>(w)]);
        } catch (...) {
          errors[static_cast<std::size_t>(w)] = std::current_exception();
        }
      });
    }
    try {
      run_windows(0, starts / threads, failed[0]);
    } catch (...) {
      errors[0] = std::current_exception();
    }
    for (std::thread& t : pool) t.join();
    for (const std::exception_ptr& e : errors) {
      if (e) std::rethrow_exception(e);
    }
    for (long f : failed) result.failed_windows += f;
  }
  return result;
}

std::vector<FreeRun> SimulateEpisodes(const sysid::SparseModel& model,
                                      const sysid::Trajectory& data,
                                      const PredictionOptions& options) {
  options.Validate();
  CheckSignals(model, data, "SimulateEpisodes");
  const int n = model.state_dim();
  // The band a run may not leave: the data's range widened by f·range on either side.
  const Eigen::MatrixXd stacked = data.StackedStates();
  Eigen::VectorXd low = Eigen::VectorXd::Constant(n, -std::numeric_limits<double>::infinity());
  Eigen::VectorXd high = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  if (stacked.rows() > 0) {
    const Eigen::VectorXd lo = stacked.colwise().minCoeff().transpose();
    const Eigen::VectorXd hi = stacked.colwise().maxCoeff().transpose();
    low = lo - options.divergence_factor * (hi - lo);
    high = hi + options.divergence_factor * (hi - lo);
  }
  const integrators::AdaptiveOptions simulation =
      SimulationOptionsFor(options, options.free_run_method);
  std::vector<FreeRun> runs;
  for (const sysid::Episode& episode : data.episodes) {
    FreeRun run;
    run.episode_id = episode.id;
    const long num = episode.num_samples();
    run.states = Eigen::MatrixXd::Constant(num, n, kNaN);
    if (num == 0) {
      runs.push_back(std::move(run));
      continue;
    }
    const integrators::SimulationResult sim =
        model.Simulate(episode.x.row(0).transpose(), episode.t, episode.u, simulation);
    const long reached = std::min<long>(sim.states.rows(), num);
    run.states.topRows(reached) = sim.states.topRows(reached);
    run.status = sim.status;
    run.message = sim.message;
    run.method = sim.method;
    run.method_reason = sim.method_reason;
    // The first sample outside the band, else the integrator's failure.
    for (long k = 0; k < reached && !run.diverged(); ++k) {
      for (int s = 0; s < n; ++s) {
        const double v = run.states(k, s);
        if (!(v >= low[s] && v <= high[s])) {
          run.divergence_time = episode.t[k];
          run.divergence_sample = k;
          break;
        }
      }
    }
    if (!run.diverged() && (!sim.ok() || reached < num)) {
      run.divergence_time = model.time() == sysid::TimeKind::kContinuous
                                ? sim.time_reached
                                : episode.t[std::min<long>(reached, num - 1)];
      run.divergence_sample = reached;
    }
    runs.push_back(std::move(run));
  }
  return runs;
}

std::vector<ErrorMetrics> ScorePredictions(const sysid::Trajectory& data,
                                           const std::vector<Eigen::MatrixXd>& predicted,
                                           long skip) {
  if (predicted.size() != data.episodes.size()) {
    throw std::invalid_argument("ScorePredictions: " + std::to_string(predicted.size()) +
                                " predicted episodes for " + std::to_string(data.episodes.size()) +
                                " measured; expected one per episode");
  }
  if (skip < 0) throw std::invalid_argument("ScorePredictions: skip " + std::to_string(skip) + "; must be >= 0");
  const int n = data.state_dim();
  for (std::size_t e = 0; e < predicted.size(); ++e) {
    if (predicted[e].rows() != data.episodes[e].num_samples() || predicted[e].cols() != n) {
      std::ostringstream message;
      message << "ScorePredictions: episode " << e << " has " << data.episodes[e].num_samples()
              << " x " << n << " measurements but a " << predicted[e].rows() << " x "
              << predicted[e].cols() << " prediction";
      throw std::invalid_argument(message.str());
    }
  }
  std::vector<ErrorMetrics> metrics;
  std::vector<double> y, y_hat;
  // Sample 0 of an episode is every prediction's initial condition, copied from the data: it is
  // never scored (counting it would add a zero error per episode).
  const long first = std::max<long>(skip, 1);
  for (int s = 0; s < n; ++s) {
    y.clear();
    y_hat.clear();
    for (std::size_t e = 0; e < predicted.size(); ++e) {
      const sysid::Episode& episode = data.episodes[e];
      for (long k = first; k < episode.num_samples(); ++k) {
        const double p = predicted[e](k, s);
        if (!std::isfinite(p)) continue;
        y.push_back(episode.x(k, s));
        y_hat.push_back(p);
      }
    }
    metrics.push_back(ScoreColumn(y, y_hat));
  }
  return metrics;
}

std::optional<sysid::DerivativeOptions> RecordedDerivative(const sysid::SparseModel& model) {
  const std::optional<std::string> spec = model.provenance().recorded_derivative();
  if (!spec) return std::nullopt;
  try {
    return sysid::ParseDerivativeSpec(*spec);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("the model's provenance.derivative '" + *spec +
                             "' is not a derivative method: " + e.what());
  }
}

Eigen::VectorXd DerivativeRSquared(const sysid::SparseModel& model, const sysid::Trajectory& data,
                                   const sysid::DerivativeOptions& derivative, long skip) {
  if (model.time() != sysid::TimeKind::kContinuous) {
    throw std::invalid_argument("DerivativeRSquared: the model is discrete; it has no derivative fit");
  }
  CheckSignals(model, data, "DerivativeRSquared");
  if (skip < 0) throw std::invalid_argument("DerivativeRSquared: skip " + std::to_string(skip) + "; must be >= 0");
  const std::vector<Eigen::MatrixXd> measured = sysid::StateDerivatives(data, derivative);
  std::vector<Eigen::MatrixXd> fitted;
  for (const sysid::Episode& episode : data.episodes) {
    fitted.push_back(model.EvaluateRows(episode.x, episode.u));
  }
  const int n = model.state_dim();
  Eigen::VectorXd r_squared(n);
  for (int s = 0; s < n; ++s) {
    // Two passes: the mean of the measured derivative, then the sums of squares about it.
    double sum = 0.0;
    long count = 0;
    for (const Eigen::MatrixXd& d : measured) {
      for (long k = skip; k < d.rows(); ++k, ++count) sum += d(k, s);
    }
    if (count == 0) {
      r_squared[s] = kNaN;
      continue;
    }
    const double mean = sum / count;
    double residual = 0.0, total = 0.0;
    for (std::size_t e = 0; e < measured.size(); ++e) {
      for (long k = skip; k < measured[e].rows(); ++k) {
        const double d = measured[e](k, s);
        residual += (d - fitted[e](k, s)) * (d - fitted[e](k, s));
        total += (d - mean) * (d - mean);
      }
    }
    r_squared[s] = total > 0.0 ? 1.0 - residual / total : kNaN;
  }
  return r_squared;
}

}  // namespace validation
