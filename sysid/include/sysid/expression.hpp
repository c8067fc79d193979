#pragma once
// Symbolic expressions over named signals: the candidate terms of a SINDy library.
//
// Grammar (docs/CLI.md): numbers, names, + - * / ^, parentheses, and the functions
// sin cos tan exp log sqrt abs sign tanh. Precedence, lowest first: + -, * /, unary -, ^ (right
// associative, so -x^2 = -(x^2) and x^y^z = x^(y^z)). An expression prints to text that parses
// back to the same tree, so model files read back exactly as they were written.

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace sysid {

/// Bounds on a parsed term: its tree at most this many levels deep (a sum or product of N
/// terms nests N − 1 levels, each parenthesis, function or sign one more) ...
inline constexpr int kMaxExpressionDepth = 256;
/// ... and at most this many characters long. Parse refuses a longer or deeper term with a
/// message, so that no input can exhaust the stack of the recursive tree walks.
inline constexpr std::size_t kMaxExpressionLength = 65536;

/// Whether `name` can name a variable of the grammar: a letter or '_' followed by letters, digits
/// and '_' (so "theta_dot" yes; "1e3", "2", "x*y", "theta dot", "0x10" no: they would parse as
/// a number or an expression, and a model using them would mean something else).
bool IsValidVariableName(std::string_view name);
/// Throws std::invalid_argument "<role> '<name>': not a valid variable name; ..." (with the rule)
/// unless IsValidVariableName(name).
void RequireValidVariableName(std::string_view name, std::string_view role);

/// The kinds of node in an expression tree.
enum class ExprKind { kNumber, kVariable, kNegate, kAdd, kSubtract, kMultiply, kDivide, kPower,
                      kFunction };
/// The built-in functions. sign(x) is -1, 0 or 1; abs' = sign; sign' = 0 (almost everywhere).
enum class ExprFunction { kSin, kCos, kTan, kExp, kLog, kSqrt, kAbs, kSign, kTanh };

/// An immutable expression tree. Copies share nodes (cheap). The default value is the number 0.
class Expression {
 public:
  Expression();
  /// Parses `text`. Throws std::invalid_argument "cannot parse term 'x+': at character 3:
  /// expected a number, a name or '('" (the position is 1-based), also for a term beyond
  /// kMaxExpressionDepth or kMaxExpressionLength.
  static Expression Parse(std::string_view text);
  static Expression Number(double value);
  static Expression Variable(std::string name);
  static Expression Function(ExprFunction function, const Expression& argument);

  ExprKind kind() const;
  /// For kNumber.
  double number() const;
  /// For kVariable.
  const std::string& name() const;
  /// For kFunction.
  ExprFunction function() const;
  /// Operands: one for kNegate and kFunction, two for the binary operators, none otherwise.
  int num_operands() const;
  Expression operand(int i) const;

  /// The canonical text: minimal parentheses, numbers in shortest round-trip form.
  std::string ToString() const;
  /// The distinct variable names, in order of first appearance.
  std::vector<std::string> Variables() const;
  /// True when the tree is a single number.
  bool is_number() const { return kind() == ExprKind::kNumber; }
  /// Structural equality (same tree, numbers compared bit for bit).
  bool operator==(const Expression& other) const;

  /// ∂/∂variable, simplified (0·a → 0, 1·a → a, a + 0 → a, numbers folded).
  Expression Derivative(std::string_view variable) const;

  friend Expression operator+(const Expression& a, const Expression& b);
  friend Expression operator-(const Expression& a, const Expression& b);
  friend Expression operator*(const Expression& a, const Expression& b);
  friend Expression operator/(const Expression& a, const Expression& b);
  friend Expression operator-(const Expression& a);
  friend Expression Pow(const Expression& base, const Expression& exponent);

  struct Node;

 private:
  explicit Expression(std::shared_ptr<const Node> node);
  std::shared_ptr<const Node> node_;
  friend class CompiledExpressions;
};

const char* ToString(ExprFunction function);

/// The switching functions of compiled expressions (integrators/switching.hpp): the distinct
/// arguments g of sign(g) and abs(g) that use one of the first `num_state_variables` variables
/// (the states; a function of the controls alone is constant under a held control).
struct SwitchRegistry {
  int num_state_variables = 0;
  /// Filled by CompiledExpressions, in order of first appearance; one instance may serve several
  /// CompiledExpressions (a model's terms and their derivatives share their switches).
  std::vector<Expression> arguments;
};

/// Expressions compiled against a fixed list of variables (by index) into one postfix program per
/// expression, for fast evaluation on whole columns (blocked, vectorised) or at single points.
class CompiledExpressions {
 public:
  CompiledExpressions() = default;
  /// Throws std::invalid_argument "term 'sin(q)' uses 'q', which is not one of: x, v, u" when an
  /// expression names a variable outside `variables`. With `switches`, each sign() and abs() of a
  /// state-dependent argument is tied to its entry of switches->arguments (added when new), so
  /// that EvaluatePoint can evaluate it in a mode.
  CompiledExpressions(const std::vector<Expression>& expressions,
                      const std::vector<std::string>& variables,
                      SwitchRegistry* switches = nullptr);
  int size() const { return static_cast<int>(programs_.size()); }
  int num_variables() const { return num_variables_; }

  /// out(i, j) = expression j at the variables in row i of `data` (N × num_variables).
  /// `out` is resized to N × size(). Rows are processed in blocks that stay in cache.
  void EvaluateColumns(const Eigen::Ref<const Eigen::MatrixXd>& data, Eigen::MatrixXd& out) const;
  /// The same for rows [row_begin, row_begin + num_rows) of `data`, written into the top rows of
  /// `out` (which must have ≥ num_rows rows and size() columns).
  void EvaluateBlock(const Eigen::Ref<const Eigen::MatrixXd>& data, long row_begin, long num_rows,
                     Eigen::Ref<Eigen::MatrixXd> out) const;
  /// out(j) = expression j at one point (size num_variables). No heap allocation.
  void EvaluatePoint(const double* point, double* out) const;
  /// The same in a mode (one entry per registered switch, in [−1, 1]): sign(g_i) is mode[i] and
  /// abs(g_i) is mode[i]·g_i for the registered switches; everything else as EvaluatePoint.
  void EvaluatePointInMode(const double* point, const double* mode, double* out) const;

  /// One postfix instruction (public for the implementation; not part of the stable API).
  struct Instruction {
    enum class Op : unsigned char { kNumber, kVariable, kNegate, kAdd, kSubtract, kMultiply,
                                    kDivide, kPower, kSquare, kCube, kIntPower, kFunction };
    Op op;
    ExprFunction function = ExprFunction::kSin;
    int index = 0;       // variable index, integer exponent for kIntPower, 1 + switch for kFunction
    double value = 0.0;  // number
  };

 private:
  std::vector<std::vector<Instruction>> programs_;
  int num_variables_ = 0;
  int max_stack_ = 1;
};

}  // namespace sysid
