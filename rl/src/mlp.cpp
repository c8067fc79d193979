#include "rl/mlp.hpp"

#include <cassert>
#include <cmath>
#include <istream>
#include <ostream>
#include <sstream>
#include <stdexcept>

namespace rl {

const char* ToString(Activation activation) {
  switch (activation) {
    case Activation::kRelu: return "relu";
    case Activation::kTanh: return "tanh";
    case Activation::kSwish: return "swish";
  }
  return "?";
}

Mlp::Mlp(std::vector<int> sizes, std::mt19937_64& rng, Activation activation)
    : sizes_(std::move(sizes)), activation_(activation) {
  if (sizes_.size() < 2) {
    throw std::invalid_argument("Mlp: sizes has " + std::to_string(sizes_.size()) +
                                " entries; expected at least {input, output}");
  }
  for (std::size_t i = 0; i < sizes_.size(); ++i) {
    if (sizes_[i] < 1) {
      throw std::invalid_argument("Mlp: sizes[" + std::to_string(i) + "] = " +
                                  std::to_string(sizes_[i]) + "; must be >= 1");
    }
  }
  long total = 0;
  for (int l = 0; l < num_layers(); ++l) {
    offsets_.push_back(total);
    total += static_cast<long>(sizes_[l + 1]) * (sizes_[l] + 1);
  }
  parameters_.resize(total);
  gradient_.setZero(total);
  // PyTorch nn.Linear.reset_parameters: kaiming_uniform_(a=√5) gives the bound
  // gain·√(3/fan_in) with gain = √(2/(1+5)), i.e. 1/√fan_in; the bias uses the same bound.
  for (int l = 0; l < num_layers(); ++l) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(sizes_[l]));
    std::uniform_real_distribution<double> uniform(-bound, bound);
    auto w = weight(l);
    for (long i = 0; i < w.size(); ++i) w.data()[i] = static_cast<float>(uniform(rng));
    auto b = bias(l);
    for (long i = 0; i < b.size(); ++i) b[i] = static_cast<float>(uniform(rng));
  }
  inputs_.resize(num_layers());
  pre_.resize(num_layers());
}

Eigen::Map<MatrixF> Mlp::weight(int layer) {
  return {parameters_.data() + offsets_[layer], sizes_[layer + 1], sizes_[layer]};
}
Eigen::Map<const MatrixF> Mlp::weight(int layer) const {
  return {parameters_.data() + offsets_[layer], sizes_[layer + 1], sizes_[layer]};
}
Eigen::Map<VectorF> Mlp::bias(int layer) {
  return {parameters_.data() + offsets_[layer] + static_cast<long>(sizes_[layer + 1]) * sizes_[layer],
          sizes_[layer + 1]};
}
Eigen::Map<const VectorF> Mlp::bias(int layer) const {
  return {parameters_.data() + offsets_[layer] + static_cast<long>(sizes_[layer + 1]) * sizes_[layer],
          sizes_[layer + 1]};
}

const MatrixF& Mlp::Forward(const Eigen::Ref<const MatrixF>& input) {
  assert(input.rows() == input_dim());
  inputs_[0] = input;
  for (int l = 0; l < num_layers(); ++l) {
    MatrixF& z = (l + 1 < num_layers()) ? inputs_[l + 1] : output_;
    z.resize(sizes_[l + 1], input.cols());
    // Z starts as the bias in every column and the product is added to it: the product's own
    // zero fill of Z becomes the bias, one pass over Z fewer.
    z.colwise() = bias(l);
    z.noalias() += weight(l) * inputs_[l];
    if (l + 1 < num_layers()) {
      if (activation_ == Activation::kRelu) {
        z = z.cwiseMax(0.0f);
      } else if (activation_ == Activation::kTanh) {
        z = z.array().tanh().matrix();
      } else {
        // z·sigmoid(z) = z / (1 + e^{−z}); e^{−z} overflows to +inf for z < −88 and the quotient
        // is then −0, the limit.
        pre_[l + 1] = z;
        z = (z.array() / (1.0f + (-z.array()).exp())).matrix();
      }
    }
  }
  return output_;
}

void Mlp::Backward(const Eigen::Ref<const MatrixF>& output_gradient, bool parameter_gradient,
                   MatrixF* input_gradient) {
  BackwardImpl(output_gradient, nullptr, parameter_gradient, input_gradient);
}

void Mlp::Backward(const Eigen::Ref<const MatrixF>& output_gradient,
                   const Eigen::Ref<const MatrixF>& hidden_gradient, bool parameter_gradient,
                   MatrixF* input_gradient) {
  assert(num_layers() >= 2);
  assert(hidden_gradient.rows() == sizes_[num_layers() - 1] &&
         hidden_gradient.cols() == output_.cols());
  BackwardImpl(output_gradient, &hidden_gradient, parameter_gradient, input_gradient);
}

void Mlp::BackwardImpl(const Eigen::Ref<const MatrixF>& output_gradient,
                       const Eigen::Ref<const MatrixF>* hidden_gradient, bool parameter_gradient,
                       MatrixF* input_gradient) {
  assert(output_gradient.rows() == output_dim() && output_gradient.cols() == output_.cols());
  delta_ = output_gradient;
  for (int l = num_layers() - 1; l >= 0; --l) {
    // delta_ = dL/dZ_l. Parameter gradients: dW = δ Xᵀ, db = δ 1.
    if (parameter_gradient) {
      const long w_size = static_cast<long>(sizes_[l + 1]) * sizes_[l];
      Eigen::Map<MatrixF> dw(gradient_.data() + offsets_[l], sizes_[l + 1], sizes_[l]);
      dw.noalias() = delta_ * inputs_[l].transpose();
      Eigen::Map<VectorF> db(gradient_.data() + offsets_[l] + w_size, sizes_[l + 1]);
      db = delta_.rowwise().sum();
    }
    if (l == 0) {
      if (input_gradient != nullptr) input_gradient->noalias() = weight(0).transpose() * delta_;
      break;
    }
    // dL/dX_l = Wᵀ δ, then through the activation that produced X_l = σ(Z_{l−1}).
    delta_next_.resize(sizes_[l], delta_.cols());
    delta_next_.noalias() = weight(l).transpose() * delta_;
    // dL/dX_l for the last hidden layer also has the direct part, when given.
    if (hidden_gradient != nullptr && l == num_layers() - 1) delta_next_ += *hidden_gradient;
    const MatrixF& a = inputs_[l];
    if (activation_ == Activation::kRelu) {
      delta_next_.array() = (a.array() > 0.0f).select(delta_next_.array(), 0.0f);
    } else if (activation_ == Activation::kTanh) {
      delta_next_.array() *= 1.0f - a.array().square();
    } else {
      // d/dz [z·s(z)] = s + z·s·(1 − s), s = sigmoid(z).
      const auto z = pre_[l].array();
      const Eigen::ArrayXXf s = 1.0f / (1.0f + (-z).exp());
      delta_next_.array() *= s * (1.0f + z * (1.0f - s));
    }
    std::swap(delta_, delta_next_);
  }
}

void Mlp::Write(std::ostream& out) const {
  WritePod(out, static_cast<int>(sizes_.size()));
  for (int s : sizes_) WritePod(out, s);
  WritePod(out, static_cast<int>(activation_));
  WriteVector(out, parameters_);
}

void Mlp::Read(std::istream& in) {
  int count = 0;
  ReadPod(in, count);
  if (count < 2 || count > 1000) throw std::runtime_error("checkpoint: bad network layer count");
  std::vector<int> sizes(count);
  for (int& s : sizes) ReadPod(in, s);
  int activation = 0;
  ReadPod(in, activation);
  if (activation < 0 || activation > static_cast<int>(Activation::kSwish)) {
    throw std::runtime_error("checkpoint: bad network activation");
  }
  if (!sizes_.empty() && sizes != sizes_) {
    throw std::runtime_error("checkpoint: network sizes differ from the configuration's");
  }
  std::mt19937_64 unused;
  *this = Mlp(sizes, unused, static_cast<Activation>(activation));
  VectorF parameters;
  ReadVector(in, parameters);
  if (parameters.size() != parameters_.size()) {
    throw std::runtime_error("checkpoint: network parameter count differs");
  }
  parameters_ = parameters;
}

void AdamOptions::Validate() const {
  auto fail = [](const char* field, double value, const char* expected) {
    std::ostringstream message;
    message << "AdamOptions::" << field << " = " << value << "; must be " << expected;
    throw std::invalid_argument(message.str());
  };
  if (!(learning_rate > 0.0) || !std::isfinite(learning_rate)) {
    fail("learning_rate", learning_rate, "> 0");
  }
  if (!(beta1 >= 0.0 && beta1 < 1.0)) fail("beta1", beta1, "in [0, 1)");
  if (!(beta2 >= 0.0 && beta2 < 1.0)) fail("beta2", beta2, "in [0, 1)");
  if (!(epsilon > 0.0)) fail("epsilon", epsilon, "> 0");
}

Adam::Adam(long num_parameters, const AdamOptions& options) : options_(options) {
  options_.Validate();
  m_.setZero(num_parameters);
  v_.setZero(num_parameters);
}

void Adam::Step(Eigen::Ref<VectorF> parameters, const Eigen::Ref<const VectorF>& gradient) {
  assert(parameters.size() == m_.size() && gradient.size() == m_.size());
  ++steps_;
  const float beta1 = static_cast<float>(options_.beta1);
  const float beta2 = static_cast<float>(options_.beta2);
  m_ = beta1 * m_ + (1.0f - beta1) * gradient;
  v_ = beta2 * v_ + (1.0f - beta2) * gradient.cwiseProduct(gradient);
  // The bias corrections in double: 1 − β₂ᵗ is tiny for small t.
  const double correction1 = 1.0 - std::pow(options_.beta1, static_cast<double>(steps_));
  const double correction2 = 1.0 - std::pow(options_.beta2, static_cast<double>(steps_));
  const float step = static_cast<float>(options_.learning_rate / correction1);
  const float inverse_sqrt_c2 = static_cast<float>(1.0 / std::sqrt(correction2));
  const float epsilon = static_cast<float>(options_.epsilon);
  parameters.array() -=
      step * m_.array() / ((v_.array().sqrt() * inverse_sqrt_c2) + epsilon);
}

void Adam::Write(std::ostream& out) const {
  WritePod(out, steps_);
  WriteVector(out, m_);
  WriteVector(out, v_);
}

void Adam::Read(std::istream& in) {
  ReadPod(in, steps_);
  VectorF m, v;
  ReadVector(in, m);
  ReadVector(in, v);
  if (m.size() != m_.size() || v.size() != v_.size()) {
    throw std::runtime_error("checkpoint: optimiser state size differs");
  }
  m_ = m;
  v_ = v;
}

void PolyakUpdate(const VectorF& online, VectorF& target, double tau) {
  assert(online.size() == target.size());
  const float t = static_cast<float>(tau);
  target = (1.0f - t) * target + t * online;
}

void ReadBytes(std::istream& in, char* data, std::size_t size) {
  in.read(data, static_cast<std::streamsize>(size));
  if (static_cast<std::size_t>(in.gcount()) != size) {
    throw std::runtime_error("checkpoint is truncated");
  }
}

void WriteMatrix(std::ostream& out, const MatrixF& matrix) {
  WritePod(out, static_cast<long>(matrix.rows()));
  WritePod(out, static_cast<long>(matrix.cols()));
  out.write(reinterpret_cast<const char*>(matrix.data()),
            static_cast<std::streamsize>(sizeof(float) * matrix.size()));
}
void ReadMatrix(std::istream& in, MatrixF& matrix) {
  long rows = 0, cols = 0;
  ReadPod(in, rows);
  ReadPod(in, cols);
  if (rows < 0 || cols < 0 || rows * cols > (1L << 34)) {
    throw std::runtime_error("checkpoint: bad matrix size");
  }
  matrix.resize(rows, cols);
  ReadBytes(in, reinterpret_cast<char*>(matrix.data()), sizeof(float) * matrix.size());
}
void WriteVector(std::ostream& out, const VectorF& vector) {
  WritePod(out, static_cast<long>(vector.size()));
  out.write(reinterpret_cast<const char*>(vector.data()),
            static_cast<std::streamsize>(sizeof(float) * vector.size()));
}
void ReadVector(std::istream& in, VectorF& vector) {
  long size = 0;
  ReadPod(in, size);
  if (size < 0 || size > (1L << 34)) throw std::runtime_error("checkpoint: bad vector size");
  vector.resize(size);
  ReadBytes(in, reinterpret_cast<char*>(vector.data()), sizeof(float) * vector.size());
}
void WriteRng(std::ostream& out, const std::mt19937_64& rng) {
  std::ostringstream text;
  text << rng;
  const std::string s = text.str();
  WritePod(out, static_cast<long>(s.size()));
  out.write(s.data(), static_cast<std::streamsize>(s.size()));
}
void ReadRng(std::istream& in, std::mt19937_64& rng) {
  long size = 0;
  ReadPod(in, size);
  if (size < 0 || size > 100000) throw std::runtime_error("checkpoint: bad generator state");
  std::string s(static_cast<std::size_t>(size), '\0');
  ReadBytes(in, s.data(), s.size());
  std::istringstream text(s);
  text >> rng;
  if (!text) throw std::runtime_error("checkpoint: bad generator state");
}

}  // namespace rl
