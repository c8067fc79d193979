#pragma once
// Multilayer perceptrons for the RL agents: batched forward and backward passes on Eigen, the
// PyTorch initialisation of nn.Linear, and Adam (Kingma & Ba 2015).
//
// Precision: float (32-bit). The agents' arithmetic is dominated by dense matrix products
// (256 × 256 layers on batches of 256); Eigen's float GEMM does twice the work per SIMD instruction
// of its double GEMM, the reference implementations (PyTorch SAC) train in float32 as well, and the
// noise of stochastic gradients (relative 1e-2 and more) dwarfs float's rounding (6e-8). The
// environments and the SINDy models stay in double; only network inputs and outputs are converted.
//
// Layout: a batch is a matrix with one sample per COLUMN (features × batch), so that a layer is
// the single product Z = W X + b 1ᵀ with W of size out × in.

#include <Eigen/Core>
#include <cstdint>
#include <iosfwd>
#include <random>
#include <vector>

namespace rl {

using MatrixF = Eigen::MatrixXf;
using VectorF = Eigen::VectorXf;

/// The nonlinearity between hidden layers (the output layer is linear). kSwish is
/// σ(z) = z·sigmoid(z) (Ramachandran, Zoph & Le 2017; the SiLU), the activation of MBPO's model
/// networks (Janner et al. 2019); its derivative sigmoid(z)·(1 + z·(1 − sigmoid(z))) needs the
/// pre-activation z, which Forward keeps for it.
enum class Activation { kRelu, kTanh, kSwish };
const char* ToString(Activation activation);  // "relu", "tanh", "swish"

/// A fully connected network y = W_L σ(… σ(W_1 x + b_1) …) + b_L. All parameters live in one flat
/// vector (weights column-major, then the bias, layer by layer), so that Adam, Polyak averaging
/// and checkpoints each act on one vector.
class Mlp {
 public:
  Mlp() = default;
  /// `sizes` = {input, hidden..., output}, each >= 1, at least two entries. Initialised as
  /// PyTorch's nn.Linear: every weight and bias of a layer with fan-in n is drawn from
  /// U(−1/√n, 1/√n) (kaiming_uniform with a = √5). Throws std::invalid_argument on bad sizes.
  Mlp(std::vector<int> sizes, std::mt19937_64& rng, Activation activation = Activation::kRelu);

  int input_dim() const { return sizes_.front(); }
  int output_dim() const { return sizes_.back(); }
  int num_layers() const { return static_cast<int>(sizes_.size()) - 1; }
  const std::vector<int>& sizes() const { return sizes_; }
  Activation activation() const { return activation_; }

  /// Layer l's weight (out × in) and bias (out), views into parameters().
  Eigen::Map<MatrixF> weight(int layer);
  Eigen::Map<const MatrixF> weight(int layer) const;
  Eigen::Map<VectorF> bias(int layer);
  Eigen::Map<const VectorF> bias(int layer) const;

  /// The flat parameter vector and the gradient of the last Backward (same layout).
  VectorF& parameters() { return parameters_; }
  const VectorF& parameters() const { return parameters_; }
  const VectorF& gradient() const { return gradient_; }
  long num_parameters() const { return parameters_.size(); }

  /// Y = f(X) for X of size input_dim × batch; returns output_dim × batch. Keeps the activations
  /// for the next Backward (so one network serves one pass at a time). Allocates only when the
  /// batch size changes.
  const MatrixF& Forward(const Eigen::Ref<const MatrixF>& input);
  /// Back-propagates dL/dY (output_dim × batch, for the batch of the last Forward). With
  /// `parameter_gradient`, sets gradient() = dL/dθ (overwriting, not accumulating); with
  /// `input_gradient` non-null, writes dL/dX (input_dim × batch) there.
  void Backward(const Eigen::Ref<const MatrixF>& output_gradient, bool parameter_gradient,
                MatrixF* input_gradient);
  /// Backward for a loss that also uses the last hidden layer's activations H =
  /// layer_input(num_layers() − 1) directly, not only through the output layer (the latent
  /// features of gSDE, rl/sac.hpp): `hidden_gradient` (sizes()[num_layers() − 1] × batch) is
  /// the direct part ∂L/∂H, added to the part Wᵀ dL/dY that comes back through the output
  /// layer before the hidden activation's derivative is applied. Needs a hidden layer
  /// (num_layers() >= 2); otherwise as Backward.
  void Backward(const Eigen::Ref<const MatrixF>& output_gradient,
                const Eigen::Ref<const MatrixF>& hidden_gradient, bool parameter_gradient,
                MatrixF* input_gradient);
  /// The result of the last Forward.
  const MatrixF& output() const { return output_; }
  /// The input of layer l in the last Forward (sizes()[l] × batch): layer_input(0) is X, and
  /// layer_input(l) for l >= 1 the activations σ(Z_{l−1}) of hidden layer l; so
  /// layer_input(num_layers() − 1) is what the output layer maps, the last hidden features.
  const MatrixF& layer_input(int layer) const { return inputs_[layer]; }

  /// Binary (de)serialisation of sizes, activation and parameters (checkpoints). Read throws
  /// std::runtime_error on a truncated or mismatched stream.
  void Write(std::ostream& out) const;
  void Read(std::istream& in);

 private:
  std::vector<int> sizes_;
  Activation activation_ = Activation::kRelu;
  std::vector<long> offsets_;  // start of layer l's weight in parameters_
  VectorF parameters_;
  VectorF gradient_;
  // Forward cache: inputs_[l] is the input of layer l (inputs_[0] a copy of X), outputs_ the
  // result. Backward scratch: delta_ holds dL/dZ of the current layer. For kSwish only,
  // pre_[l] holds Z_{l−1}, the pre-activation that produced inputs_[l] (pre_[0] unused).
  std::vector<MatrixF> inputs_;
  std::vector<MatrixF> pre_;
  MatrixF output_;
  MatrixF delta_, delta_next_;

  // Backward with an optional direct gradient on the last hidden activations.
  void BackwardImpl(const Eigen::Ref<const MatrixF>& output_gradient,
                    const Eigen::Ref<const MatrixF>* hidden_gradient, bool parameter_gradient,
                    MatrixF* input_gradient);
};

/// Adam's hyper-parameters (Kingma & Ba 2015; PyTorch's defaults).
struct AdamOptions {
  /// Step size α.
  double learning_rate = 3e-4;
  /// Decay rates of the first and second moment estimates, in [0, 1).
  double beta1 = 0.9;
  double beta2 = 0.999;
  /// ε added to √v̂ in the denominator.
  double epsilon = 1e-8;
  /// Throws std::invalid_argument naming the first field out of range.
  void Validate() const;
};

/// Adam on a flat parameter vector: m ← β₁m + (1−β₁)g, v ← β₂v + (1−β₂)g²,
/// θ ← θ − α m̂ / (√v̂ + ε) with the bias corrections m̂ = m/(1−β₁ᵗ), v̂ = v/(1−β₂ᵗ).
class Adam {
 public:
  Adam() = default;
  Adam(long num_parameters, const AdamOptions& options);
  /// One step; `gradient` has the size given at construction (asserted).
  void Step(Eigen::Ref<VectorF> parameters, const Eigen::Ref<const VectorF>& gradient);
  long steps() const { return steps_; }
  void Write(std::ostream& out) const;
  void Read(std::istream& in);

 private:
  AdamOptions options_;
  VectorF m_, v_;
  long steps_ = 0;
};

/// Polyak averaging of target networks: target ← (1 − τ) target + τ online, τ in [0, 1].
void PolyakUpdate(const VectorF& online, VectorF& target, double tau);

/// Binary helpers for checkpoints (raw bytes of the host; checkpoints are not portable).
void WriteMatrix(std::ostream& out, const MatrixF& matrix);
void ReadMatrix(std::istream& in, MatrixF& matrix);
void WriteVector(std::ostream& out, const VectorF& vector);
void ReadVector(std::istream& in, VectorF& vector);
void WriteRng(std::ostream& out, const std::mt19937_64& rng);
void ReadRng(std::istream& in, std::mt19937_64& rng);
template <typename T>
void WritePod(std::ostream& out, const T& value) {
  out.write(reinterpret_cast<const char*>(&value), sizeof(T));
}
/// Throws std::runtime_error "checkpoint is truncated" when the stream ends early.
void ReadBytes(std::istream& in, char* data, std::size_t size);
template <typename T>
void ReadPod(std::istream& in, T& value) {
  ReadBytes(in, reinterpret_cast<char*>(&value), sizeof(T));
}

}  // namespace rl
