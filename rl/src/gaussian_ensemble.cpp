#include "rl/gaussian_ensemble.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>

namespace rl {
namespace {

template <typename T>
[[noreturn]] void Fail(const char* field, const T& value, const char* expected) {
  std::ostringstream message;
  message << "GaussianEnsembleOptions::" << field << " = " << value << "; must be " << expected;
  throw std::invalid_argument(message.str());
}

// softplus(z) = log(1 + e^z) = max(z, 0) + log1p(e^{−|z|}), without overflow.
Eigen::ArrayXXf Softplus(const Eigen::ArrayXXf& z) {
  return z.max(0.0f) + (-z.abs()).exp().log1p();
}
// sigmoid(z) = 1/(1 + e^{−z}); e^{−z} = inf for z < −88 gives 0, the limit.
Eigen::ArrayXXf Sigmoid(const Eigen::ArrayXXf& z) { return 1.0f / (1.0f + (-z).exp()); }

}  // namespace

void GaussianEnsembleOptions::Validate() const {
  if (members < 1) Fail("members", members, ">= 1");
  if (elites < 1 || elites > members) Fail("elites", elites, "in [1, members]");
  if (hidden.empty()) Fail("hidden", 0, "a non-empty list of widths");
  for (int width : hidden) {
    if (width < 1) Fail("hidden", width, "a list of widths >= 1");
  }
  if (!(learning_rate > 0.0) || !std::isfinite(learning_rate)) {
    Fail("learning_rate", learning_rate, "> 0");
  }
  if (batch_size < 1) Fail("batch_size", batch_size, ">= 1");
  if (!weight_decay.empty() && weight_decay.size() != hidden.size() + 1) {
    Fail("weight_decay", weight_decay.size(),
         "empty or one entry per layer (hidden.size() + 1 entries)");
  }
  for (double decay : weight_decay) {
    if (!(decay >= 0.0) || !std::isfinite(decay)) Fail("weight_decay", decay, "entries >= 0");
  }
  if (!(holdout_fraction > 0.0 && holdout_fraction < 1.0)) {
    Fail("holdout_fraction", holdout_fraction, "in (0, 1)");
  }
  if (max_holdout < 1) Fail("max_holdout", max_holdout, ">= 1");
  if (!std::isfinite(initial_max_log_variance)) {
    Fail("initial_max_log_variance", initial_max_log_variance, "finite");
  }
  if (!std::isfinite(initial_min_log_variance) ||
      !(initial_min_log_variance < initial_max_log_variance)) {
    Fail("initial_min_log_variance", initial_min_log_variance,
         "finite and < initial_max_log_variance");
  }
  if (!(bound_penalty >= 0.0) || !std::isfinite(bound_penalty)) {
    Fail("bound_penalty", bound_penalty, ">= 0");
  }
  if (max_epochs_since_update < 0) {
    Fail("max_epochs_since_update", max_epochs_since_update, ">= 0");
  }
  if (!(min_relative_improvement > 0.0 && min_relative_improvement < 1.0)) {
    Fail("min_relative_improvement", min_relative_improvement, "in (0, 1)");
  }
}

GaussianEnsemble::GaussianEnsemble(int input_dim, int output_dim,
                                   const GaussianEnsembleOptions& options)
    : options_(options), input_dim_(input_dim), output_dim_(output_dim), rng_(options.seed) {
  options_.Validate();
  if (input_dim < 1 || output_dim < 1) {
    throw std::invalid_argument("GaussianEnsemble: input_dim = " + std::to_string(input_dim) +
                                ", output_dim = " + std::to_string(output_dim) +
                                "; both must be >= 1");
  }
  std::vector<int> sizes = {input_dim};
  sizes.insert(sizes.end(), options_.hidden.begin(), options_.hidden.end());
  sizes.push_back(2 * output_dim);
  AdamOptions adam;
  adam.learning_rate = options_.learning_rate;
  for (int m = 0; m < options_.members; ++m) {
    members_.emplace_back(sizes, rng_, options_.activation);
    adams_.emplace_back(members_.back().num_parameters(), adam);
  }
  max_log_variance_ =
      VectorF::Constant(output_dim, static_cast<float>(options_.initial_max_log_variance));
  min_log_variance_ =
      VectorF::Constant(output_dim, static_cast<float>(options_.initial_min_log_variance));
  bound_adam_ = Adam(2L * output_dim, adam);
  input_mean_.setZero(input_dim);
  input_std_.setOnes(input_dim);
  elites_.resize(options_.elites);
  std::iota(elites_.begin(), elites_.end(), 0);
}

long GaussianEnsemble::num_parameters() const {
  long total = 2L * output_dim_;
  for (const Mlp& net : members_) total += net.num_parameters();
  return total;
}

void GaussianEnsemble::FitNormalization(const MatrixF& inputs) {
  if (inputs.rows() != input_dim_ || inputs.cols() < 1) {
    throw std::invalid_argument("GaussianEnsemble::FitNormalization: inputs are " +
                                std::to_string(inputs.rows()) + " x " +
                                std::to_string(inputs.cols()) + "; expected " +
                                std::to_string(input_dim_) + " rows and >= 1 column");
  }
  // In double: a float sum over 1e5 samples loses ~1e-3 relative.
  const Eigen::MatrixXd x = inputs.cast<double>();
  const Eigen::VectorXd mean = x.rowwise().mean();
  const Eigen::VectorXd std =
      ((x.colwise() - mean).array().square().rowwise().mean()).sqrt().matrix();
  input_mean_ = mean.cast<float>();
  input_std_.resize(input_dim_);
  for (int i = 0; i < input_dim_; ++i) {
    input_std_[i] = std[i] < 1e-12 ? 1.0f : static_cast<float>(std[i]);  // a constant feature
  }
}

void GaussianEnsemble::Normalize(const Eigen::Ref<const MatrixF>& inputs,
                                 MatrixF& normalized) const {
  normalized = (inputs.colwise() - input_mean_).array().colwise() / input_std_.array();
}

void GaussianEnsemble::BoundedLogVariance(const Eigen::Ref<const MatrixF>& raw,
                                          MatrixF& log_variance) const {
  const Eigen::ArrayXXf max_lv = max_log_variance_.replicate(1, raw.cols()).array();
  const Eigen::ArrayXXf min_lv = min_log_variance_.replicate(1, raw.cols()).array();
  const Eigen::ArrayXXf upper = max_lv - Softplus(max_lv - raw.array());
  log_variance = (min_lv + Softplus(upper - min_lv)).matrix();
}

double GaussianEnsemble::Loss(int member, const Eigen::Ref<const MatrixF>& inputs,
                              const Eigen::Ref<const MatrixF>& targets, LossGradient* gradient) {
  const int d = output_dim_;
  const long b = inputs.cols();
  if (member < 0 || member >= members() || inputs.rows() != input_dim_ ||
      targets.rows() != d || targets.cols() != b || b < 1) {
    throw std::invalid_argument("GaussianEnsemble::Loss: bad member or batch sizes");
  }
  Mlp& net = members_[member];
  Normalize(inputs, normalized_);
  const MatrixF& out = net.Forward(normalized_);
  const auto mean = out.topRows(d).array();
  const Eigen::ArrayXXf raw = out.bottomRows(d).array();
  const Eigen::ArrayXXf max_lv = max_log_variance_.replicate(1, b).array();
  const Eigen::ArrayXXf min_lv = min_log_variance_.replicate(1, b).array();
  const Eigen::ArrayXXf upper = max_lv - Softplus(max_lv - raw);  // ℓ'
  const Eigen::ArrayXXf lv = min_lv + Softplus(upper - min_lv);   // ℓ
  const Eigen::ArrayXXf inverse_variance = (-lv).exp();
  const Eigen::ArrayXXf error = mean - targets.array();
  const Eigen::ArrayXXf weighted = error.square() * inverse_variance;
  const double scale = 1.0 / (static_cast<double>(b) * d);  // the mean over batch and outputs
  double loss = scale * (weighted + lv).cast<double>().sum();
  const double penalty = options_.bound_penalty;
  loss += penalty * (max_log_variance_.cast<double>().sum() -
                     min_log_variance_.cast<double>().sum());
  const bool decay = !options_.weight_decay.empty();
  if (decay) {
    for (int l = 0; l < net.num_layers(); ++l) {
      loss += 0.5 * options_.weight_decay[l] * net.weight(l).cast<double>().squaredNorm();
    }
  }
  if (gradient == nullptr) return loss;

  const float s = static_cast<float>(scale);
  const Eigen::ArrayXXf d_mean = 2.0f * s * error * inverse_variance;  // dL/dμ
  const Eigen::ArrayXXf d_lv = s * (1.0f - weighted);                  // dL/dℓ
  const Eigen::ArrayXXf s_lower = Sigmoid(upper - min_lv);  // dℓ/dℓ'
  const Eigen::ArrayXXf s_upper = Sigmoid(max_lv - raw);    // dℓ'/dr
  output_gradient_.resize(2 * d, b);
  output_gradient_.topRows(d) = d_mean.matrix();
  output_gradient_.bottomRows(d) = (d_lv * s_lower * s_upper).matrix();
  net.Backward(output_gradient_, true, nullptr);
  gradient->parameters = net.gradient();
  if (decay) {
    // d/dW ½ λ ‖W‖² = λ W; the layout of Mlp::gradient() is that of parameters().
    long offset = 0;
    for (int l = 0; l < net.num_layers(); ++l) {
      const auto w = net.weight(l);
      gradient->parameters.segment(offset, w.size()) +=
          static_cast<float>(options_.weight_decay[l]) *
          Eigen::Map<const VectorF>(w.data(), w.size());
      offset += w.size() + net.bias(l).size();
    }
  }
  gradient->max_log_variance =
      (d_lv * s_lower * (1.0f - s_upper)).rowwise().sum().matrix() +
      VectorF::Constant(d, static_cast<float>(penalty));
  gradient->min_log_variance = (d_lv * (1.0f - s_lower)).rowwise().sum().matrix() -
                               VectorF::Constant(d, static_cast<float>(penalty));
  return loss;
}

EnsembleTrainStats GaussianEnsemble::Train(const MatrixF& inputs, const MatrixF& targets,
                                           int epochs) {
  const long n = inputs.cols();
  if (inputs.rows() != input_dim_ || targets.rows() != output_dim_ || targets.cols() != n) {
    throw std::invalid_argument("GaussianEnsemble::Train: inputs are " +
                                std::to_string(inputs.rows()) + " x " + std::to_string(n) +
                                " and targets " + std::to_string(targets.rows()) + " x " +
                                std::to_string(targets.cols()) + "; expected " +
                                std::to_string(input_dim_) + " and " +
                                std::to_string(output_dim_) + " rows, equal columns");
  }
  if (epochs < 0) throw std::invalid_argument("GaussianEnsemble::Train: epochs must be >= 0");
  const long holdout = std::min<long>(static_cast<long>(std::floor(n * options_.holdout_fraction)),
                                      options_.max_holdout);
  if (holdout < 1 || n - holdout < 1) {
    throw std::invalid_argument("GaussianEnsemble::Train: " + std::to_string(n) +
                                " samples leave no holdout or no training sample");
  }
  std::vector<long> order(n);
  std::iota(order.begin(), order.end(), 0L);
  std::shuffle(order.begin(), order.end(), rng_);
  const long n_train = n - holdout;
  MatrixF holdout_inputs(input_dim_, holdout), holdout_targets(output_dim_, holdout);
  MatrixF train_inputs(input_dim_, n_train), train_targets(output_dim_, n_train);
  for (long i = 0; i < holdout; ++i) {
    holdout_inputs.col(i) = inputs.col(order[i]);
    holdout_targets.col(i) = targets.col(order[i]);
  }
  for (long i = 0; i < n_train; ++i) {
    train_inputs.col(i) = inputs.col(order[holdout + i]);
    train_targets.col(i) = targets.col(order[holdout + i]);
  }
  FitNormalization(train_inputs);

  const int m_count = members();
  std::vector<std::vector<long>> samples(m_count, std::vector<long>(n_train));
  std::uniform_int_distribution<long> draw(0, n_train - 1);
  for (auto& member_samples : samples) {
    if (options_.bootstrap) {
      for (long& i : member_samples) i = draw(rng_);
    } else {
      std::iota(member_samples.begin(), member_samples.end(), 0L);
    }
  }

  EnsembleTrainStats stats;
  stats.train_samples = n_train;
  stats.holdout_samples = holdout;
  stats.last_epoch_loss.assign(m_count, 0.0);
  const long batch = options_.batch_size;
  const long steps_per_epoch = (n_train + batch - 1) / batch;
  MatrixF batch_inputs, batch_targets;
  LossGradient gradient;
  VectorF bound_gradient(2 * output_dim_), bounds(2 * output_dim_);
  // Early stopping: each member's best holdout MSE (MBPO starts from 1e10, so that the first
  // epoch always snapshots) and its network then.
  std::vector<double> best(m_count, 1e10);
  std::vector<VectorF> snapshots(m_count);
  if (options_.early_stopping) stats.snapshot_epoch.assign(m_count, -1);
  int epochs_since_update = 0;
  for (int epoch = 0; epoch < epochs; ++epoch) {
    for (auto& member_samples : samples) std::shuffle(member_samples.begin(), member_samples.end(), rng_);
    std::fill(stats.last_epoch_loss.begin(), stats.last_epoch_loss.end(), 0.0);
    for (long step = 0; step < steps_per_epoch; ++step) {
      const long begin = step * batch;
      const long size = std::min(batch, n_train - begin);
      bound_gradient.setZero();
      for (int m = 0; m < m_count; ++m) {
        batch_inputs.resize(input_dim_, size);
        batch_targets.resize(output_dim_, size);
        for (long j = 0; j < size; ++j) {
          batch_inputs.col(j) = train_inputs.col(samples[m][begin + j]);
          batch_targets.col(j) = train_targets.col(samples[m][begin + j]);
        }
        stats.last_epoch_loss[m] +=
            Loss(m, batch_inputs, batch_targets, &gradient) / static_cast<double>(steps_per_epoch);
        adams_[m].Step(members_[m].parameters(), gradient.parameters);
        bound_gradient.head(output_dim_) += gradient.max_log_variance;
        bound_gradient.tail(output_dim_) += gradient.min_log_variance;
      }
      // Loss adds the penalty's gradient (+c for ℓ_max, −c for ℓ_min) once per member; the
      // ensemble loss has it once.
      const float extra = static_cast<float>(options_.bound_penalty * (m_count - 1));
      bound_gradient.head(output_dim_).array() -= extra;
      bound_gradient.tail(output_dim_).array() += extra;
      bounds << max_log_variance_, min_log_variance_;
      bound_adam_.Step(bounds, bound_gradient);
      max_log_variance_ = bounds.head(output_dim_);
      min_log_variance_ = bounds.tail(output_dim_);
      ++stats.gradient_steps;
    }
    ++stats.epochs;
    if (!options_.early_stopping) continue;
    const std::vector<double> mse = MeanSquaredErrors(holdout_inputs, holdout_targets);
    stats.holdout_history.push_back(mse);
    bool updated = false;
    for (int m = 0; m < m_count; ++m) {
      if ((best[m] - mse[m]) / best[m] > options_.min_relative_improvement) {
        best[m] = mse[m];
        snapshots[m] = members_[m].parameters();
        stats.snapshot_epoch[m] = epoch;
        updated = true;
      }
    }
    epochs_since_update = updated ? 0 : epochs_since_update + 1;
    if (epochs_since_update > options_.max_epochs_since_update) break;
  }
  if (options_.early_stopping) {
    for (int m = 0; m < m_count; ++m) {
      if (stats.snapshot_epoch[m] >= 0) members_[m].parameters() = snapshots[m];
    }
  }
  stats.holdout_mse = MeanSquaredErrors(holdout_inputs, holdout_targets);
  SelectElites(stats.holdout_mse);
  return stats;
}

std::vector<double> GaussianEnsemble::MeanSquaredErrors(const MatrixF& inputs,
                                                        const MatrixF& targets) {
  if (inputs.rows() != input_dim_ || targets.rows() != output_dim_ ||
      targets.cols() != inputs.cols() || inputs.cols() < 1) {
    throw std::invalid_argument("GaussianEnsemble::MeanSquaredErrors: bad sizes");
  }
  Normalize(inputs, normalized_);
  std::vector<double> mse(members());
  for (int m = 0; m < members(); ++m) {
    const MatrixF& out = members_[m].Forward(normalized_);
    mse[m] = (out.topRows(output_dim_) - targets).cast<double>().squaredNorm() /
             static_cast<double>(targets.size());
  }
  return mse;
}

void GaussianEnsemble::SelectElites(const std::vector<double>& mse) {
  if (static_cast<int>(mse.size()) != members()) {
    throw std::invalid_argument("GaussianEnsemble::SelectElites: " + std::to_string(mse.size()) +
                                " errors for " + std::to_string(members()) + " members");
  }
  std::vector<int> order(members());
  std::iota(order.begin(), order.end(), 0);
  // A NaN error (a diverged member) sorts last.
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    if (std::isnan(mse[b])) return !std::isnan(mse[a]);
    return mse[a] < mse[b];
  });
  elites_.assign(order.begin(), order.begin() + options_.elites);
}

void GaussianEnsemble::Predict(const MatrixF& inputs, std::vector<MatrixF>& means,
                               std::vector<MatrixF>& variances) {
  if (inputs.rows() != input_dim_) {
    throw std::invalid_argument("GaussianEnsemble::Predict: inputs have " +
                                std::to_string(inputs.rows()) + " rows; expected " +
                                std::to_string(input_dim_));
  }
  Normalize(inputs, normalized_);
  means.resize(members());
  variances.resize(members());
  for (int m = 0; m < members(); ++m) {
    const MatrixF& out = members_[m].Forward(normalized_);
    means[m] = out.topRows(output_dim_);
    BoundedLogVariance(out.bottomRows(output_dim_), log_variance_);
    variances[m] = log_variance_.array().exp().matrix();
  }
}

void GaussianEnsemble::Sample(const MatrixF& inputs, std::mt19937_64& rng, MatrixF& samples,
                              std::vector<int>* chosen) {
  if (inputs.rows() != input_dim_) {
    throw std::invalid_argument("GaussianEnsemble::Sample: inputs have " +
                                std::to_string(inputs.rows()) + " rows; expected " +
                                std::to_string(input_dim_));
  }
  const long b = inputs.cols();
  // The member of each column first, then the noise column by column: the draws do not depend
  // on how the networks are evaluated.
  std::uniform_int_distribution<int> pick(0, static_cast<int>(elites_.size()) - 1);
  std::vector<int> member_of(b);
  for (long j = 0; j < b; ++j) member_of[j] = elites_[pick(rng)];
  std::normal_distribution<float> normal(0.0f, 1.0f);
  MatrixF noise(output_dim_, b);
  for (long i = 0; i < noise.size(); ++i) noise.data()[i] = normal(rng);

  Normalize(inputs, normalized_);
  samples.resize(output_dim_, b);
  // Each elite evaluates only its own columns (gathered, then scattered back): a fifth of the
  // work of evaluating every elite on the whole batch, with the same draws.
  std::vector<long> columns;
  MatrixF gathered;
  for (int m : elites_) {
    columns.clear();
    for (long j = 0; j < b; ++j) {
      if (member_of[j] == m) columns.push_back(j);
    }
    if (columns.empty()) continue;
    const long count = static_cast<long>(columns.size());
    gathered.resize(input_dim_, count);
    for (long c = 0; c < count; ++c) gathered.col(c) = normalized_.col(columns[c]);
    const MatrixF& out = members_[m].Forward(gathered);
    BoundedLogVariance(out.bottomRows(output_dim_), log_variance_);
    for (long c = 0; c < count; ++c) {
      const long j = columns[c];
      samples.col(j) = out.col(c).head(output_dim_) +
                       ((0.5f * log_variance_.col(c).array()).exp() * noise.col(j).array()).matrix();
    }
  }
  if (chosen != nullptr) *chosen = member_of;
}

void GaussianEnsemble::Write(std::ostream& out) const {
  WritePod(out, input_dim_);
  WritePod(out, output_dim_);
  WritePod(out, static_cast<int>(members_.size()));
  WriteRng(out, rng_);
  for (std::size_t m = 0; m < members_.size(); ++m) {
    members_[m].Write(out);
    adams_[m].Write(out);
  }
  WriteVector(out, max_log_variance_);
  WriteVector(out, min_log_variance_);
  bound_adam_.Write(out);
  WriteVector(out, input_mean_);
  WriteVector(out, input_std_);
  WritePod(out, static_cast<int>(elites_.size()));
  for (int e : elites_) WritePod(out, e);
}

void GaussianEnsemble::Read(std::istream& in) {
  int input_dim = 0, output_dim = 0, count = 0;
  ReadPod(in, input_dim);
  ReadPod(in, output_dim);
  ReadPod(in, count);
  if (input_dim != input_dim_ || output_dim != output_dim_ || count != members()) {
    throw std::runtime_error("checkpoint: the ensemble has other dimensions or members");
  }
  ReadRng(in, rng_);
  for (std::size_t m = 0; m < members_.size(); ++m) {
    members_[m].Read(in);
    adams_[m].Read(in);
  }
  ReadVector(in, max_log_variance_);
  ReadVector(in, min_log_variance_);
  bound_adam_.Read(in);
  ReadVector(in, input_mean_);
  ReadVector(in, input_std_);
  ReadPod(in, count);
  if (count != options_.elites || max_log_variance_.size() != output_dim_ ||
      min_log_variance_.size() != output_dim_ || input_mean_.size() != input_dim_ ||
      input_std_.size() != input_dim_) {
    throw std::runtime_error("checkpoint: inconsistent ensemble");
  }
  elites_.assign(count, 0);
  for (int& e : elites_) {
    ReadPod(in, e);
    if (e < 0 || e >= members()) throw std::runtime_error("checkpoint: bad elite index");
  }
}

}  // namespace rl
