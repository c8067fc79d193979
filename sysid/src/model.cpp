#include "sysid/model.hpp"
#include "sysid/files.hpp"

#include <cctype>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "sysid/csv.hpp"

namespace sysid {

namespace {

using nlohmann::json;

constexpr const char* kFormat = "sindy-model";
constexpr int kVersion = 1;
const char* const kReservedKeys[] = {"format", "version", "time", "dt", "state", "control",
                                     "terms", "coefficients"};

// A metadata object text: parsed, checked to be an object without a reserved key.
json CheckedMetadata(std::string_view text, const char* who) {
  json extra = json::parse(text.begin(), text.end(), nullptr, false);
  if (extra.is_discarded() || !extra.is_object()) {
    throw std::invalid_argument(std::string(who) + ": the metadata is not a JSON object");
  }
  for (const char* key : kReservedKeys) {
    if (extra.contains(key)) {
      throw std::invalid_argument(std::string(who) + ": metadata key \"" + key +
                                  "\" is reserved for the model itself");
    }
  }
  return extra;
}

std::vector<std::string> Concat(const std::vector<std::string>& a,
                                const std::vector<std::string>& b) {
  std::vector<std::string> out = a;
  out.insert(out.end(), b.begin(), b.end());
  return out;
}

// Scratch for one evaluation: [x, u] then the active term values. Per thread, grown once.
std::vector<double>& Scratch(std::size_t size) {
  thread_local std::vector<double> scratch;
  if (scratch.size() < size) scratch.resize(size);
  return scratch;
}

std::string FormatCoefficient(double value, int digits) {
  std::ostringstream out;
  out << std::setprecision(digits) << value;
  return out.str();
}

class ModelOde final : public integrators::OdeSystem {
 public:
  explicit ModelOde(const SparseModel& model) : model_(model) {}
  int state_dim() const override { return model_.state_dim(); }
  int control_dim() const override { return model_.control_dim(); }
  void Rhs(double, const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& u,
           Eigen::Ref<Eigen::VectorXd> dxdt) const override {
    model_.Evaluate(x.data(), u.data(), dxdt.data());
  }
  bool has_jacobian() const override { return true; }
  void Jacobian(double, const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& u,
                Eigen::Ref<Eigen::MatrixXd> jacobian) const override {
    model_.Jacobian(x.data(), u.data(), jacobian);
  }
  bool time_invariant() const override { return true; }  // Θ(x; u) has no time column
  int switch_dim() const override { return model_.switch_dim(); }
  void Switches(double, const Eigen::Ref<const Eigen::VectorXd>& x,
                const Eigen::Ref<const Eigen::VectorXd>& u,
                Eigen::Ref<Eigen::VectorXd> g) const override {
    model_.EvaluateSwitches(x.data(), u.data(), g.data());
  }
  void SwitchJacobian(double, const Eigen::Ref<const Eigen::VectorXd>& x,
                      const Eigen::Ref<const Eigen::VectorXd>& u,
                      Eigen::Ref<Eigen::MatrixXd> dg_dx) const override {
    model_.SwitchJacobian(x.data(), u.data(), dg_dx);
  }
  void RhsInMode(double, const Eigen::Ref<const Eigen::VectorXd>& x,
                 const Eigen::Ref<const Eigen::VectorXd>& u,
                 const Eigen::Ref<const Eigen::VectorXd>& mode,
                 Eigen::Ref<Eigen::VectorXd> dxdt) const override {
    model_.EvaluateInMode(x.data(), u.data(), mode.data(), dxdt.data());
  }
  void JacobianInMode(double, const Eigen::Ref<const Eigen::VectorXd>& x,
                      const Eigen::Ref<const Eigen::VectorXd>& u,
                      const Eigen::Ref<const Eigen::VectorXd>& mode,
                      Eigen::Ref<Eigen::MatrixXd> jacobian) const override {
    model_.JacobianInMode(x.data(), u.data(), mode.data(), jacobian);
  }

 private:
  const SparseModel& model_;
};

class ModelMap final : public integrators::DiscreteMap {
 public:
  explicit ModelMap(const SparseModel& model) : model_(model) {}
  int state_dim() const override { return model_.state_dim(); }
  int control_dim() const override { return model_.control_dim(); }
  void Step(long, const Eigen::Ref<const Eigen::VectorXd>& x,
            const Eigen::Ref<const Eigen::VectorXd>& u,
            Eigen::Ref<Eigen::VectorXd> x_next) const override {
    model_.Evaluate(x.data(), u.data(), x_next.data());
  }

 private:
  const SparseModel& model_;
};

[[noreturn]] void FileError(std::string_view source, const std::string& what) {
  throw std::runtime_error(std::string(source) + ": " + what);
}

std::vector<std::string> StringList(const json& doc, const char* key, std::string_view source,
                                    bool required) {
  if (!doc.contains(key)) {
    if (required) FileError(source, std::string("missing key \"") + key + "\"");
    return {};
  }
  const json& value = doc.at(key);
  if (!value.is_array()) {
    FileError(source, std::string("\"") + key + "\" must be an array of strings");
  }
  std::vector<std::string> out;
  for (std::size_t i = 0; i < value.size(); ++i) {
    if (!value[i].is_string()) {
      FileError(source, std::string("\"") + key + "\"[" + std::to_string(i) +
                            "] is " + value[i].dump() + "; expected a string");
    }
    out.push_back(value[i].get<std::string>());
  }
  return out;
}

}  // namespace

const char* ToString(TimeKind kind) {
  return kind == TimeKind::kContinuous ? "continuous" : "discrete";
}

SparseModel::SparseModel(TimeKind time, double dt, std::vector<std::string> state_names,
                         std::vector<std::string> control_names, Library library,
                         Eigen::MatrixXd coefficients)
    : time_(time),
      dt_(dt),
      state_names_(std::move(state_names)),
      control_names_(std::move(control_names)),
      library_(std::move(library)),
      coefficients_(std::move(coefficients)) {
  if (state_names_.empty()) throw std::invalid_argument("SparseModel: no state variables");
  for (const std::string& name : state_names_) RequireValidVariableName(name, "SparseModel: state");
  for (const std::string& name : control_names_) {
    RequireValidVariableName(name, "SparseModel: control");
  }
  if (coefficients_.rows() != library_.size() ||
      coefficients_.cols() != static_cast<Eigen::Index>(state_names_.size())) {
    throw std::invalid_argument(
        "SparseModel: the coefficient matrix is " + std::to_string(coefficients_.rows()) + "x" +
        std::to_string(coefficients_.cols()) + "; expected terms x states = " +
        std::to_string(library_.size()) + "x" + std::to_string(state_names_.size()));
  }
  if (!coefficients_.allFinite()) {
    throw std::invalid_argument("SparseModel: a coefficient is not finite");
  }
  if (time_ == TimeKind::kDiscrete && !(dt_ > 0.0)) {
    throw std::invalid_argument("SparseModel: a discrete model needs dt > 0 (got " +
                                FormatDouble(dt_) + ")");
  }
  if (!(dt_ >= 0.0) || !std::isfinite(dt_)) {
    throw std::invalid_argument("SparseModel: dt = " + FormatDouble(dt_) + "; must be >= 0");
  }
  Compile();
}

void SparseModel::Compile() {
  const std::vector<std::string> variables = Concat(state_names_, control_names_);
  // Every term must be over known variables, even an inactive one (the file must read back).
  CompiledExpressions all(library_.terms(), variables);
  active_.clear();
  for (int j = 0; j < library_.size(); ++j) {
    if ((coefficients_.row(j).array() != 0.0).any()) active_.push_back(j);
  }
  std::vector<Expression> active_terms;
  std::vector<Expression> derivatives;
  active_coefficients_.resize(static_cast<Eigen::Index>(active_.size()), state_dim());
  for (std::size_t a = 0; a < active_.size(); ++a) {
    const Expression& term = library_.terms()[static_cast<std::size_t>(active_[a])];
    active_terms.push_back(term);
    active_coefficients_.row(static_cast<Eigen::Index>(a)) = coefficients_.row(active_[a]);
    for (const std::string& state : state_names_) derivatives.push_back(term.Derivative(state));
  }
  switches_ = SwitchRegistry{state_dim(), {}};
  if (time_ == TimeKind::kContinuous) {
    active_terms_ = CompiledExpressions(active_terms, variables, &switches_);
    active_derivatives_ = CompiledExpressions(derivatives, variables, &switches_);
  } else {  // a map has no events: its terms are evaluated as they are
    active_terms_ = CompiledExpressions(active_terms, variables);
    active_derivatives_ = CompiledExpressions(derivatives, variables);
  }
  std::vector<Expression> gradients;
  for (const Expression& g : switches_.arguments) {
    for (const std::string& state : state_names_) gradients.push_back(g.Derivative(state));
  }
  switch_values_ = CompiledExpressions(switches_.arguments, variables);
  switch_gradients_ = CompiledExpressions(gradients, variables);
}

void SparseModel::EvaluateSwitches(const double* x, const double* u, double* g) const {
  const int n = state_dim();
  const int m = control_dim();
  std::vector<double>& scratch = Scratch(static_cast<std::size_t>(n + m));
  std::copy(x, x + n, scratch.data());
  std::copy(u, u + m, scratch.data() + n);
  switch_values_.EvaluatePoint(scratch.data(), g);
}

void SparseModel::SwitchJacobian(const double* x, const double* u,
                                 Eigen::Ref<Eigen::MatrixXd> out) const {
  const int n = state_dim();
  const int m = control_dim();
  const int q = switch_dim();
  std::vector<double>& scratch =
      Scratch(static_cast<std::size_t>(n + m) + static_cast<std::size_t>(q * n));
  std::copy(x, x + n, scratch.data());
  std::copy(u, u + m, scratch.data() + n);
  double* values = scratch.data() + n + m;
  switch_gradients_.EvaluatePoint(scratch.data(), values);
  for (int i = 0; i < q; ++i) {
    for (int k = 0; k < n; ++k) out(i, k) = values[i * n + k];
  }
}

void SparseModel::EvaluateInMode(const double* x, const double* u, const double* mode,
                                 double* out) const {
  const int n = state_dim();
  const int m = control_dim();
  const std::size_t a = active_.size();
  std::vector<double>& scratch = Scratch(static_cast<std::size_t>(n + m) + a);
  double* point = scratch.data();
  double* values = point + n + m;
  for (int i = 0; i < n; ++i) point[i] = x[i];
  for (int i = 0; i < m; ++i) point[n + i] = u[i];
  active_terms_.EvaluatePointInMode(point, mode, values);  // mode null: as the terms are
  // out_k = Σ_a θ_a ξ_ak, summed in term order (the same order as EvaluateRows).
  for (int k = 0; k < n; ++k) {
    double sum = 0.0;
    for (std::size_t i = 0; i < a; ++i) {
      sum += values[i] * active_coefficients_(static_cast<Eigen::Index>(i), k);
    }
    out[k] = sum;
  }
}

void SparseModel::JacobianInMode(const double* x, const double* u, const double* mode,
                                 Eigen::Ref<Eigen::MatrixXd> out) const {
  const int n = state_dim();
  const int m = control_dim();
  const std::size_t a = active_.size();
  std::vector<double>& scratch = Scratch(static_cast<std::size_t>(n + m) + a * n);
  double* point = scratch.data();
  double* values = point + n + m;
  for (int i = 0; i < n; ++i) point[i] = x[i];
  for (int i = 0; i < m; ++i) point[n + i] = u[i];
  active_derivatives_.EvaluatePointInMode(point, mode, values);
  out.setZero();
  // ∂f_i/∂x_k = Σ_a ξ_ai ∂θ_a/∂x_k
  for (std::size_t t = 0; t < a; ++t) {
    for (int k = 0; k < n; ++k) {
      const double d = values[t * static_cast<std::size_t>(n) + static_cast<std::size_t>(k)];
      if (d == 0.0) continue;
      for (int i = 0; i < n; ++i) out(i, k) += active_coefficients_(static_cast<Eigen::Index>(t), i) * d;
    }
  }
}

int SparseModel::num_nonzero() const {
  return static_cast<int>((coefficients_.array() != 0.0).count());
}

void SparseModel::Evaluate(const double* x, const double* u, double* out) const {
  EvaluateInMode(x, u, nullptr, out);
}

Eigen::MatrixXd SparseModel::EvaluateRows(const Eigen::MatrixXd& x, const Eigen::MatrixXd& u) const {
  if (x.cols() != state_dim() || u.cols() != control_dim() || u.rows() != x.rows()) {
    throw std::invalid_argument("SparseModel::EvaluateRows: got states " +
                                std::to_string(x.rows()) + "x" + std::to_string(x.cols()) +
                                " and controls " + std::to_string(u.rows()) + "x" +
                                std::to_string(u.cols()) + "; expected N x " +
                                std::to_string(state_dim()) + " and N x " +
                                std::to_string(control_dim()));
  }
  Eigen::MatrixXd out(x.rows(), state_dim());
  std::vector<double> xi(static_cast<std::size_t>(state_dim()));
  Eigen::VectorXd xrow(state_dim());
  Eigen::VectorXd urow(control_dim());
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    xrow = x.row(r).transpose();
    urow = u.row(r).transpose();
    Evaluate(xrow.data(), urow.data(), xi.data());
    for (int k = 0; k < state_dim(); ++k) out(r, k) = xi[static_cast<std::size_t>(k)];
  }
  return out;
}

void SparseModel::Jacobian(const double* x, const double* u, Eigen::Ref<Eigen::MatrixXd> out) const {
  JacobianInMode(x, u, nullptr, out);
}

namespace {
// A term printed as a sum or difference at its top level ("x - 2 + abs(x - 2)") is put in
// parentheses after its coefficient, so that the coefficient visibly multiplies all of it.
bool IsTopLevelSum(const std::string& term) {
  int depth = 0;
  for (std::size_t i = 0; i < term.size(); ++i) {
    const char c = term[i];
    if (c == '(') ++depth;
    if (c == ')') --depth;
    const bool exponent = i >= 2 && (term[i - 1] == 'e' || term[i - 1] == 'E') &&
                          std::isdigit(static_cast<unsigned char>(term[i - 2]));
    if (depth == 0 && i > 0 && (c == '+' || c == '-') && !exponent) return true;
  }
  return false;
}
}  // namespace

std::string SparseModel::Equations(int significant_digits) const {
  std::ostringstream out;
  for (int k = 0; k < state_dim(); ++k) {
    out << state_names_[static_cast<std::size_t>(k)]
        << (time_ == TimeKind::kContinuous ? "' = " : "[k+1] = ");
    bool first = true;
    for (int j = 0; j < library_.size(); ++j) {
      const double c = coefficients_(j, k);
      if (c == 0.0) continue;
      std::string term = library_.terms()[static_cast<std::size_t>(j)].ToString();
      if (IsTopLevelSum(term)) term = "(" + term + ")";
      const bool is_one = term == "1";
      const std::string magnitude = FormatCoefficient(std::abs(c), significant_digits);
      if (first) {
        out << (c < 0 ? "-" : "");
      } else {
        out << (c < 0 ? " - " : " + ");
      }
      if (is_one) {
        out << magnitude;
      } else if (magnitude == "1") {
        out << term;
      } else {
        out << magnitude << ' ' << term;
      }
      first = false;
    }
    if (first) out << '0';
    out << '\n';
  }
  return out.str();
}

integrators::SimulationResult SparseModel::Simulate(const Eigen::VectorXd& x0,
                                                    const Eigen::VectorXd& times,
                                                    const Eigen::MatrixXd& controls,
                                                    const integrators::AdaptiveOptions& options) const {
  if (x0.size() != state_dim()) {
    throw std::invalid_argument("SparseModel::Simulate: x0 has " + std::to_string(x0.size()) +
                                " entries; the model has " + std::to_string(state_dim()) +
                                " states");
  }
  if (time_ == TimeKind::kContinuous) {
    const ModelOde ode(*this);
    return integrators::AdaptiveIntegrator(options).Integrate(ode, x0, times, controls);
  }
  const long steps = static_cast<long>(times.size()) - 1;
  if (steps < 0) throw std::invalid_argument("SparseModel::Simulate: no sample times");
  const ModelMap map(*this);
  integrators::SimulationResult result = integrators::IterateMap(map, x0, controls, steps, dt_);
  result.times.array() += times[0];
  result.time_reached += times[0];
  return result;
}

std::unique_ptr<integrators::OdeSystem> SparseModel::AsOde() const {
  return std::make_unique<ModelOde>(*this);
}

std::string SparseModel::ToJson(std::string_view extra_json) const {
  json doc = json::object();
  doc["format"] = kFormat;
  doc["version"] = kVersion;
  doc["time"] = ToString(time_);
  doc["dt"] = dt_;
  doc["state"] = state_names_;
  doc["control"] = control_names_;
  doc["terms"] = library_.names();
  json rows = json::array();
  for (int k = 0; k < state_dim(); ++k) {
    json row = json::array();
    for (int j = 0; j < library_.size(); ++j) row.push_back(coefficients_(j, k));
    rows.push_back(row);
  }
  doc["coefficients"] = rows;
  for (std::string_view text : {std::string_view(metadata_json_), extra_json}) {
    const json extra = CheckedMetadata(text, "SparseModel::ToJson");
    for (auto it = extra.begin(); it != extra.end(); ++it) doc[it.key()] = it.value();
  }
  return doc.dump(2) + "\n";
}

void SparseModel::SetMetadataJson(std::string_view metadata_json) {
  metadata_json_ = CheckedMetadata(metadata_json, "SparseModel::SetMetadataJson").dump();
  provenance_ = ParseProvenance(metadata_json_);
}

SparseModel SparseModel::FromJson(std::string_view text, std::string_view source) {
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    // nlohmann reports the byte offset; turn it into line:column.
    const std::size_t offset = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, text.size());
    long line = 1;
    long column = 1;
    for (std::size_t i = 0; i < offset; ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    std::string what = e.what();
    const std::size_t colon = what.find("parse error");
    throw std::runtime_error(std::string(source) + ":" + std::to_string(line) + ":" +
                             std::to_string(column) + ": not a JSON model file (" +
                             (colon == std::string::npos ? what : what.substr(colon)) + ")");
  } catch (const json::exception& e) {
    // Valid syntax the reader cannot hold, e.g. a number beyond the range of a double (found by
    // fuzzing: "-266.6E665").
    throw std::runtime_error(std::string(source) + ": not a readable JSON model file (" + e.what() +
                             ")");
  }
  if (!doc.is_object()) FileError(source, "the model file must hold a JSON object");
  if (!doc.contains("format") || !doc["format"].is_string() || doc["format"] != kFormat) {
    FileError(source, std::string("\"format\" is ") +
                          (doc.contains("format") ? doc["format"].dump() : "missing") +
                          "; expected \"" + kFormat + "\"");
  }
  if (!doc.contains("version") || !doc["version"].is_number_integer() ||
      doc["version"].get<long>() != kVersion) {
    FileError(source, std::string("\"version\" is ") +
                          (doc.contains("version") ? doc["version"].dump() : "missing") +
                          "; this build reads version " + std::to_string(kVersion));
  }
  if (!doc.contains("time") || !doc["time"].is_string() ||
      (doc["time"] != "continuous" && doc["time"] != "discrete")) {
    FileError(source, std::string("\"time\" is ") +
                          (doc.contains("time") ? doc["time"].dump() : "missing") +
                          "; expected \"continuous\" or \"discrete\"");
  }
  const TimeKind time = doc["time"] == "continuous" ? TimeKind::kContinuous : TimeKind::kDiscrete;
  double dt = 0.0;
  if (doc.contains("dt")) {
    if (!doc["dt"].is_number()) FileError(source, "\"dt\" is " + doc["dt"].dump() + "; expected a number");
    dt = doc["dt"].get<double>();
  }
  const std::vector<std::string> states = StringList(doc, "state", source, true);
  const std::vector<std::string> controls = StringList(doc, "control", source, false);
  const std::vector<std::string> term_texts = StringList(doc, "terms", source, true);
  std::vector<Expression> terms;
  for (std::size_t j = 0; j < term_texts.size(); ++j) {
    try {
      terms.push_back(Expression::Parse(term_texts[j]));
    } catch (const std::invalid_argument& e) {
      FileError(source, "\"terms\"[" + std::to_string(j) + "]: " + e.what());
    }
  }
  if (!doc.contains("coefficients") || !doc["coefficients"].is_array()) {
    FileError(source, "missing key \"coefficients\" (an array with one row per state)");
  }
  const json& rows = doc["coefficients"];
  if (rows.size() != states.size()) {
    FileError(source, "\"coefficients\" has " + std::to_string(rows.size()) +
                          " rows; expected one per state (" + std::to_string(states.size()) + ")");
  }
  Eigen::MatrixXd xi(static_cast<Eigen::Index>(terms.size()),
                     static_cast<Eigen::Index>(states.size()));
  for (std::size_t k = 0; k < rows.size(); ++k) {
    if (!rows[k].is_array() || rows[k].size() != terms.size()) {
      FileError(source, "\"coefficients\"[" + std::to_string(k) + "] has " +
                            (rows[k].is_array() ? std::to_string(rows[k].size()) : "no") +
                            " entries; expected one per term (" + std::to_string(terms.size()) +
                            ")");
    }
    for (std::size_t j = 0; j < terms.size(); ++j) {
      if (!rows[k][j].is_number()) {
        FileError(source, "\"coefficients\"[" + std::to_string(k) + "][" + std::to_string(j) +
                              "] is " + rows[k][j].dump() + "; expected a number");
      }
      xi(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(k)) = rows[k][j].get<double>();
    }
  }
  json extra = json::object();
  for (auto it = doc.begin(); it != doc.end(); ++it) {
    bool reserved = false;
    for (const char* key : kReservedKeys) reserved = reserved || it.key() == key;
    if (!reserved) extra[it.key()] = it.value();
  }
  try {
    SparseModel model(time, dt, states, controls, Library(std::move(terms)), xi);
    model.metadata_json_ = extra.dump();
    model.provenance_ = ParseProvenance(model.metadata_json_);
    return model;
  } catch (const std::invalid_argument& e) {
    FileError(source, e.what());
  }
}

void SparseModel::Save(const std::filesystem::path& path, std::string_view extra_json) const {
  WriteFileAtomically(path, ToJson(extra_json));
}

SparseModel SparseModel::Load(const std::filesystem::path& path) {
  return FromJson(ReadFileBounded(path), path.string());
}

}  // namespace sysid
