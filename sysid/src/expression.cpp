#include "sysid/expression.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cstdint>
#include <cassert>
#include <charconv>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace sysid {

struct Expression::Node {
  ExprKind kind = ExprKind::kNumber;
  double value = 0.0;
  std::string name;
  ExprFunction function = ExprFunction::kSin;
  std::shared_ptr<const Node> a;
  std::shared_ptr<const Node> b;
  int depth = 1;  // levels of the tree below and including this node
};

namespace {

using NodePtr = std::shared_ptr<const Expression::Node>;

constexpr std::array<std::pair<std::string_view, ExprFunction>, 9> kFunctions = {{
    {"sin", ExprFunction::kSin},
    {"cos", ExprFunction::kCos},
    {"tan", ExprFunction::kTan},
    {"exp", ExprFunction::kExp},
    {"log", ExprFunction::kLog},
    {"sqrt", ExprFunction::kSqrt},
    {"abs", ExprFunction::kAbs},
    {"sign", ExprFunction::kSign},
    {"tanh", ExprFunction::kTanh},
}};

std::string NumberText(double value) {
  std::array<char, 64> buffer{};
  const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  return std::string(buffer.data(), result.ptr);
}

double Sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : x); }

double ApplyFunction(ExprFunction function, double x) {
  switch (function) {
    case ExprFunction::kSin: return std::sin(x);
    case ExprFunction::kCos: return std::cos(x);
    case ExprFunction::kTan: return std::tan(x);
    case ExprFunction::kExp: return std::exp(x);
    case ExprFunction::kLog: return std::log(x);
    case ExprFunction::kSqrt: return std::sqrt(x);
    case ExprFunction::kAbs: return std::abs(x);
    case ExprFunction::kSign: return Sign(x);
    case ExprFunction::kTanh: return std::tanh(x);
  }
  return x;
}

// Precedence for printing: 1 (+ -), 2 (* /), 3 (unary -, negative numbers), 4 (^), 5 (atoms).
int Precedence(const Expression::Node& node) {
  switch (node.kind) {
    case ExprKind::kAdd:
    case ExprKind::kSubtract: return 1;
    case ExprKind::kMultiply:
    case ExprKind::kDivide: return 2;
    case ExprKind::kNegate: return 3;
    case ExprKind::kPower: return 4;
    case ExprKind::kNumber: return std::signbit(node.value) ? 3 : 5;
    case ExprKind::kVariable:
    case ExprKind::kFunction: return 5;
  }
  return 5;
}

void Print(const Expression::Node& node, std::string& out);

void PrintChild(const Expression::Node& child, int min_precedence, std::string& out) {
  if (Precedence(child) < min_precedence) {
    out += '(';
    Print(child, out);
    out += ')';
  } else {
    Print(child, out);
  }
}

void Print(const Expression::Node& node, std::string& out) {
  switch (node.kind) {
    case ExprKind::kNumber: out += NumberText(node.value); return;
    case ExprKind::kVariable: out += node.name; return;
    case ExprKind::kNegate:
      out += '-';
      PrintChild(*node.a, 3, out);
      return;
    case ExprKind::kFunction:
      out += ToString(node.function);
      out += '(';
      Print(*node.a, out);
      out += ')';
      return;
    case ExprKind::kPower:
      PrintChild(*node.a, 5, out);
      out += '^';
      PrintChild(*node.b, 4, out);
      return;
    default: break;
  }
  const int precedence = Precedence(node);
  const char op = node.kind == ExprKind::kAdd        ? '+'
                  : node.kind == ExprKind::kSubtract ? '-'
                  : node.kind == ExprKind::kMultiply ? '*'
                                                     : '/';
  PrintChild(*node.a, precedence, out);
  out += op;
  PrintChild(*node.b, precedence + 1, out);
}

NodePtr MakeNumber(double value) {
  if (!std::isfinite(value)) {
    throw std::invalid_argument("Expression::Number: " + NumberText(value) +
                                " is not a finite number");
  }
  auto node = std::make_shared<Expression::Node>();
  node->kind = ExprKind::kNumber;
  node->value = value;
  return node;
}

NodePtr MakeUnary(ExprKind kind, NodePtr a, ExprFunction function = ExprFunction::kSin) {
  auto node = std::make_shared<Expression::Node>();
  node->kind = kind;
  node->function = function;
  node->depth = a->depth + 1;
  node->a = std::move(a);
  return node;
}

NodePtr MakeBinary(ExprKind kind, NodePtr a, NodePtr b) {
  auto node = std::make_shared<Expression::Node>();
  node->kind = kind;
  node->depth = std::max(a->depth, b->depth) + 1;
  node->a = std::move(a);
  node->b = std::move(b);
  return node;
}

bool IsNumber(const NodePtr& n, double value) {
  return n->kind == ExprKind::kNumber && n->value == value;
}

// Builders that apply the trivial identities and fold numbers. The parser only folds the negation
// of a number (so that printed negative numbers read back as the same node).
NodePtr Negate(NodePtr a) {
  if (a->kind == ExprKind::kNumber) return MakeNumber(-a->value);
  if (a->kind == ExprKind::kNegate) return a->a;
  return MakeUnary(ExprKind::kNegate, std::move(a));
}

NodePtr Add(NodePtr a, NodePtr b) {
  if (IsNumber(a, 0.0)) return b;
  if (IsNumber(b, 0.0)) return a;
  if (a->kind == ExprKind::kNumber && b->kind == ExprKind::kNumber) {
    return MakeNumber(a->value + b->value);
  }
  return MakeBinary(ExprKind::kAdd, std::move(a), std::move(b));
}

NodePtr Subtract(NodePtr a, NodePtr b) {
  if (IsNumber(b, 0.0)) return a;
  if (IsNumber(a, 0.0)) return Negate(std::move(b));
  if (a->kind == ExprKind::kNumber && b->kind == ExprKind::kNumber) {
    return MakeNumber(a->value - b->value);
  }
  return MakeBinary(ExprKind::kSubtract, std::move(a), std::move(b));
}

NodePtr Multiply(NodePtr a, NodePtr b) {
  if (IsNumber(a, 0.0) || IsNumber(b, 0.0)) return MakeNumber(0.0);
  if (IsNumber(a, 1.0)) return b;
  if (IsNumber(b, 1.0)) return a;
  if (IsNumber(a, -1.0)) return Negate(std::move(b));
  if (IsNumber(b, -1.0)) return Negate(std::move(a));
  if (a->kind == ExprKind::kNumber && b->kind == ExprKind::kNumber) {
    return MakeNumber(a->value * b->value);
  }
  return MakeBinary(ExprKind::kMultiply, std::move(a), std::move(b));
}

NodePtr Divide(NodePtr a, NodePtr b) {
  if (IsNumber(b, 1.0)) return a;
  if (IsNumber(a, 0.0) && !IsNumber(b, 0.0)) return MakeNumber(0.0);
  return MakeBinary(ExprKind::kDivide, std::move(a), std::move(b));
}

NodePtr Power(NodePtr a, NodePtr b) {
  if (IsNumber(b, 1.0)) return a;
  if (IsNumber(b, 0.0)) return MakeNumber(1.0);
  // (a^p)^q = a^(p q) for integer p, q ≥ 1 keeps products of monomials tidy.
  if (a->kind == ExprKind::kPower && a->b->kind == ExprKind::kNumber &&
      b->kind == ExprKind::kNumber && a->b->value >= 1 && b->value >= 1 &&
      a->b->value == std::floor(a->b->value) && b->value == std::floor(b->value)) {
    return MakeBinary(ExprKind::kPower, a->a, MakeNumber(a->b->value * b->value));
  }
  return MakeBinary(ExprKind::kPower, std::move(a), std::move(b));
}

NodePtr Func(ExprFunction f, NodePtr a) { return MakeUnary(ExprKind::kFunction, std::move(a), f); }

NodePtr Differentiate(const NodePtr& n, std::string_view v) {
  switch (n->kind) {
    case ExprKind::kNumber: return MakeNumber(0.0);
    case ExprKind::kVariable: return MakeNumber(n->name == v ? 1.0 : 0.0);
    case ExprKind::kNegate: return Negate(Differentiate(n->a, v));
    case ExprKind::kAdd: return Add(Differentiate(n->a, v), Differentiate(n->b, v));
    case ExprKind::kSubtract: return Subtract(Differentiate(n->a, v), Differentiate(n->b, v));
    case ExprKind::kMultiply:
      return Add(Multiply(Differentiate(n->a, v), n->b), Multiply(n->a, Differentiate(n->b, v)));
    case ExprKind::kDivide: {
      // (a/b)' = a'/b − a b'/b²
      const NodePtr da = Differentiate(n->a, v);
      const NodePtr db = Differentiate(n->b, v);
      return Subtract(Divide(da, n->b),
                      Divide(Multiply(n->a, db), Power(n->b, MakeNumber(2.0))));
    }
    case ExprKind::kPower: {
      const NodePtr da = Differentiate(n->a, v);
      const NodePtr db = Differentiate(n->b, v);
      if (n->b->kind == ExprKind::kNumber || IsNumber(db, 0.0)) {
        // (a^c)' = c a^(c−1) a'
        if (IsNumber(da, 0.0)) return MakeNumber(0.0);
        const NodePtr c = n->b;
        const NodePtr lowered =
            c->kind == ExprKind::kNumber ? MakeNumber(c->value - 1.0) : Subtract(c, MakeNumber(1.0));
        return Multiply(Multiply(c, Power(n->a, lowered)), da);
      }
      // (a^b)' = a^b (b' log a + b a'/a)
      return Multiply(n, Add(Multiply(db, Func(ExprFunction::kLog, n->a)),
                             Divide(Multiply(n->b, da), n->a)));
    }
    case ExprKind::kFunction: {
      const NodePtr da = Differentiate(n->a, v);
      if (IsNumber(da, 0.0)) return MakeNumber(0.0);
      const NodePtr& a = n->a;
      NodePtr outer;
      switch (n->function) {
        case ExprFunction::kSin: outer = Func(ExprFunction::kCos, a); break;
        case ExprFunction::kCos: outer = Negate(Func(ExprFunction::kSin, a)); break;
        case ExprFunction::kTan:
          outer = Add(MakeNumber(1.0), Power(Func(ExprFunction::kTan, a), MakeNumber(2.0)));
          break;
        case ExprFunction::kExp: outer = n; break;
        case ExprFunction::kLog: outer = Divide(MakeNumber(1.0), a); break;
        case ExprFunction::kSqrt: outer = Divide(MakeNumber(0.5), n); break;
        case ExprFunction::kAbs: outer = Func(ExprFunction::kSign, a); break;
        case ExprFunction::kSign: return MakeNumber(0.0);
        case ExprFunction::kTanh:
          outer = Subtract(MakeNumber(1.0), Power(Func(ExprFunction::kTanh, a), MakeNumber(2.0)));
          break;
      }
      return Multiply(outer, da);
    }
  }
  return MakeNumber(0.0);
}

bool Equal(const NodePtr& x, const NodePtr& y) {
  if (x == y) return true;
  if (x->kind != y->kind) return false;
  switch (x->kind) {
    case ExprKind::kNumber:
      return std::bit_cast<std::uint64_t>(x->value) == std::bit_cast<std::uint64_t>(y->value);
    case ExprKind::kVariable: return x->name == y->name;
    case ExprKind::kNegate: return Equal(x->a, y->a);
    case ExprKind::kFunction: return x->function == y->function && Equal(x->a, y->a);
    default: return Equal(x->a, y->a) && Equal(x->b, y->b);
  }
}

void CollectVariables(const Expression::Node& n, std::vector<std::string>& names) {
  if (n.kind == ExprKind::kVariable) {
    if (std::find(names.begin(), names.end(), n.name) == names.end()) names.push_back(n.name);
    return;
  }
  if (n.a) CollectVariables(*n.a, names);
  if (n.b) CollectVariables(*n.b, names);
}

// Recursive-descent parser over the grammar in the header. The recursion and the tree are bounded
// (kMaxExpressionDepth levels, kMaxExpressionLength characters), so that every function that
// walks a tree recursively (printing, compiling, differentiating, freeing) stays far from the
// stack's limit whatever the input.
class Parser {
 public:
  explicit Parser(std::string_view text) : text_(text) {}

  NodePtr ParseAll() {
    if (text_.size() > kMaxExpressionLength) {
      std::ostringstream message;
      message << "cannot parse term '" << text_.substr(0, 40) << "...': it has " << text_.size()
              << " characters, more than the " << kMaxExpressionLength
              << " a term may have";
      throw std::invalid_argument(message.str());
    }
    SkipSpace();
    if (pos_ == text_.size()) Fail("the term is empty; expected an expression");
    NodePtr result = ParseSum();
    SkipSpace();
    if (pos_ != text_.size()) {
      Fail(std::string("unexpected '") + text_[pos_] + "'; expected an operator or the end");
    }
    return result;
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    std::ostringstream message;
    message << "cannot parse term '";
    if (text_.size() > 200) {
      message << text_.substr(0, 200) << "...";
    } else {
      message << text_;
    }
    message << "': at character " << pos_ + 1 << ": " << what;
    throw std::invalid_argument(message.str());
  }
  // `node` if its tree is within the depth bound.
  NodePtr Bounded(NodePtr node) const {
    if (node->depth > kMaxExpressionDepth) {
      Fail("the expression nests more than " + std::to_string(kMaxExpressionDepth) +
           " levels deep (parentheses, operators and functions inside one another, or a sum or "
           "product of that many terms); expected a smaller term");
    }
    return node;
  }
  // Counts the recursion of ParseUnary, through which every nested construct passes.
  struct NestingGuard {
    NestingGuard(Parser& parser) : parser_(parser) {
      if (++parser_.nesting_ > kMaxExpressionDepth) {
        parser_.Fail("the expression nests more than " + std::to_string(kMaxExpressionDepth) +
                     " levels deep; expected a smaller term");
      }
    }
    ~NestingGuard() { --parser_.nesting_; }
    Parser& parser_;
  };
  void SkipSpace() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t')) ++pos_;
  }
  bool Accept(char c) {
    SkipSpace();
    if (pos_ < text_.size() && text_[pos_] == c) {
      ++pos_;
      return true;
    }
    return false;
  }

  NodePtr ParseSum() {
    NodePtr left = ParseProduct();
    for (;;) {
      if (Accept('+')) {
        left = Bounded(MakeBinary(ExprKind::kAdd, left, ParseProduct()));
      } else if (Accept('-')) {
        left = Bounded(MakeBinary(ExprKind::kSubtract, left, ParseProduct()));
      } else {
        return left;
      }
    }
  }
  NodePtr ParseProduct() {
    NodePtr left = ParseUnary();
    for (;;) {
      if (Accept('*')) {
        left = Bounded(MakeBinary(ExprKind::kMultiply, left, ParseUnary()));
      } else if (Accept('/')) {
        left = Bounded(MakeBinary(ExprKind::kDivide, left, ParseUnary()));
      } else {
        return left;
      }
    }
  }
  NodePtr ParseUnary() {
    const NestingGuard guard(*this);
    if (Accept('-')) {
      NodePtr operand = ParseUnary();
      if (operand->kind == ExprKind::kNumber) return MakeNumber(-operand->value);
      return Bounded(MakeUnary(ExprKind::kNegate, operand));
    }
    if (Accept('+')) return ParseUnary();
    return ParsePower();
  }
  NodePtr ParsePower() {
    NodePtr base = ParsePrimary();
    if (Accept('^')) return Bounded(MakeBinary(ExprKind::kPower, base, ParseUnary()));
    return base;
  }
  NodePtr ParsePrimary() {
    SkipSpace();
    if (pos_ >= text_.size()) Fail("the term ends early; expected a number, a name or '('");
    const char c = text_[pos_];
    if (c == '(') {
      ++pos_;
      NodePtr inner = ParseSum();
      if (!Accept(')')) Fail("expected ')'");
      return inner;
    }
    if ((c >= '0' && c <= '9') || c == '.') return ParseNumber();
    if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
      const std::size_t start = pos_;
      while (pos_ < text_.size() &&
             (std::isalnum(static_cast<unsigned char>(text_[pos_])) || text_[pos_] == '_')) {
        ++pos_;
      }
      const std::string_view name = text_.substr(start, pos_ - start);
      const std::size_t after_name = pos_;
      if (Accept('(')) {
        const auto it = std::find_if(kFunctions.begin(), kFunctions.end(),
                                     [&](const auto& f) { return f.first == name; });
        if (it == kFunctions.end()) {
          pos_ = start;
          Fail("unknown function '" + std::string(name) +
               "'; expected one of sin cos tan exp log sqrt abs sign tanh");
        }
        NodePtr argument = ParseSum();
        if (!Accept(')')) Fail("expected ')' to close " + std::string(name) + "(");
        return Bounded(Func(it->second, argument));
      }
      pos_ = after_name;
      auto node = std::make_shared<Expression::Node>();
      node->kind = ExprKind::kVariable;
      node->name = std::string(name);
      return node;
    }
    Fail(std::string("unexpected '") + c + "'; expected a number, a name or '('");
  }
  NodePtr ParseNumber() {
    // digits [. digits] [e|E [+|-] digits], read with from_chars (exact, locale-free).
    const std::size_t start = pos_;
    auto digits = [&] {
      while (pos_ < text_.size() && text_[pos_] >= '0' && text_[pos_] <= '9') ++pos_;
    };
    digits();
    if (pos_ < text_.size() && text_[pos_] == '.') {
      ++pos_;
      digits();
    }
    if (pos_ < text_.size() && (text_[pos_] == 'e' || text_[pos_] == 'E')) {
      std::size_t look = pos_ + 1;
      if (look < text_.size() && (text_[look] == '+' || text_[look] == '-')) ++look;
      if (look < text_.size() && text_[look] >= '0' && text_[look] <= '9') {
        pos_ = look;
        digits();
      }
    }
    double value = 0.0;
    const auto result = std::from_chars(text_.data() + start, text_.data() + pos_, value);
    if (result.ec != std::errc() || result.ptr != text_.data() + pos_ || !std::isfinite(value)) {
      pos_ = start;
      Fail("'" + std::string(text_.substr(start, pos_ - start)) + "' is not a finite number");
    }
    return MakeNumber(value);
  }

  std::string_view text_;
  std::size_t pos_ = 0;
  int nesting_ = 0;
};

using Instruction = CompiledExpressions::Instruction;
using Op = Instruction::Op;

// Whether the tree uses a variable among the first `limit` of `variables`.
bool UsesVariableBelow(const Expression::Node& n, const std::vector<std::string>& variables,
                       int limit) {
  if (n.kind == ExprKind::kVariable) {
    const auto it = std::find(variables.begin(), variables.end(), n.name);
    return it != variables.end() && (it - variables.begin()) < limit;
  }
  return (n.a && UsesVariableBelow(*n.a, variables, limit)) ||
         (n.b && UsesVariableBelow(*n.b, variables, limit));
}

// The registered switching arguments while compiling (CompiledExpressions turns them into
// Expressions).
struct SwitchNodes {
  int num_state_variables = 0;
  std::vector<NodePtr> arguments;
};

void Emit(const Expression::Node& n, const std::vector<std::string>& variables,
          std::vector<Instruction>& program, int& depth, int& max_depth,
          const std::string& term_text, SwitchNodes* switches = nullptr) {
  auto push = [&](Instruction ins) {
    program.push_back(ins);
    ++depth;
    max_depth = std::max(max_depth, depth);
  };
  switch (n.kind) {
    case ExprKind::kNumber: push({Op::kNumber, ExprFunction::kSin, 0, n.value}); return;
    case ExprKind::kVariable: {
      const auto it = std::find(variables.begin(), variables.end(), n.name);
      if (it == variables.end()) {
        std::string list;
        for (const auto& v : variables) list += (list.empty() ? "" : ", ") + v;
        throw std::invalid_argument("term '" + term_text + "' uses '" + n.name +
                                    "', which is not one of: " + list);
      }
      push({Op::kVariable, ExprFunction::kSin, static_cast<int>(it - variables.begin()), 0.0});
      return;
    }
    case ExprKind::kNegate:
      Emit(*n.a, variables, program, depth, max_depth, term_text, switches);
      program.push_back({Op::kNegate});
      return;
    case ExprKind::kFunction:
      Emit(*n.a, variables, program, depth, max_depth, term_text, switches);
      if (switches != nullptr &&
          (n.function == ExprFunction::kSign || n.function == ExprFunction::kAbs) &&
          UsesVariableBelow(*n.a, variables, switches->num_state_variables)) {
        auto& known = switches->arguments;
        auto it = std::find_if(known.begin(), known.end(),
                               [&](const NodePtr& g) { return Equal(g, n.a); });
        if (it == known.end()) it = known.insert(known.end(), n.a);
        program.push_back({Op::kFunction, n.function, 1 + static_cast<int>(it - known.begin())});
        return;
      }
      program.push_back({Op::kFunction, n.function});
      return;
    case ExprKind::kPower:
      if (n.b->kind == ExprKind::kNumber && n.b->value == std::floor(n.b->value) &&
          std::abs(n.b->value) <= 64) {
        Emit(*n.a, variables, program, depth, max_depth, term_text, switches);
        const int exponent = static_cast<int>(n.b->value);
        if (exponent == 2) {
          program.push_back({Op::kSquare});
        } else if (exponent == 3) {
          program.push_back({Op::kCube});
        } else {
          program.push_back({Op::kIntPower, ExprFunction::kSin, exponent, 0.0});
        }
        return;
      }
      break;
    default: break;
  }
  Emit(*n.a, variables, program, depth, max_depth, term_text, switches);
  Emit(*n.b, variables, program, depth, max_depth, term_text, switches);
  Op op = Op::kAdd;
  switch (n.kind) {
    case ExprKind::kAdd: op = Op::kAdd; break;
    case ExprKind::kSubtract: op = Op::kSubtract; break;
    case ExprKind::kMultiply: op = Op::kMultiply; break;
    case ExprKind::kDivide: op = Op::kDivide; break;
    case ExprKind::kPower: op = Op::kPower; break;
    default: assert(false);
  }
  program.push_back({op});
  --depth;
}

double IntPower(double x, int exponent) {
  // Exponentiation by squaring; a negative exponent inverts the result.
  const bool invert = exponent < 0;
  unsigned e = static_cast<unsigned>(invert ? -exponent : exponent);
  double result = 1.0;
  double base = x;
  while (e != 0) {
    if (e & 1u) result *= base;
    base *= base;
    e >>= 1u;
  }
  return invert ? 1.0 / result : result;
}

constexpr long kBlockRows = 256;

}  // namespace

Expression::Expression() : node_(MakeNumber(0.0)) {}
Expression::Expression(std::shared_ptr<const Node> node) : node_(std::move(node)) {}

Expression Expression::Parse(std::string_view text) { return Expression(Parser(text).ParseAll()); }

bool IsValidVariableName(std::string_view name) {
  if (name.empty()) return false;
  if (!(std::isalpha(static_cast<unsigned char>(name[0])) || name[0] == '_')) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
  });
}

void RequireValidVariableName(std::string_view name, std::string_view role) {
  if (IsValidVariableName(name)) return;
  throw std::invalid_argument(
      std::string(role) + " '" + std::string(name) +
      "': not a valid variable name; a name is a letter or '_' followed by letters, digits and "
      "'_' (e.g. theta_dot), since model terms are expressions over the names (rename the "
      "column)");
}
Expression Expression::Number(double value) { return Expression(MakeNumber(value)); }
Expression Expression::Variable(std::string name) {
  auto node = std::make_shared<Node>();
  node->kind = ExprKind::kVariable;
  node->name = std::move(name);
  return Expression(node);
}
Expression Expression::Function(ExprFunction function, const Expression& argument) {
  return Expression(Func(function, argument.node_));
}

ExprKind Expression::kind() const { return node_->kind; }
double Expression::number() const { return node_->value; }
const std::string& Expression::name() const { return node_->name; }
ExprFunction Expression::function() const { return node_->function; }
int Expression::num_operands() const { return node_->b ? 2 : (node_->a ? 1 : 0); }
Expression Expression::operand(int i) const { return Expression(i == 0 ? node_->a : node_->b); }

std::string Expression::ToString() const {
  std::string out;
  Print(*node_, out);
  return out;
}

std::vector<std::string> Expression::Variables() const {
  std::vector<std::string> names;
  CollectVariables(*node_, names);
  return names;
}

bool Expression::operator==(const Expression& other) const { return Equal(node_, other.node_); }

Expression Expression::Derivative(std::string_view variable) const {
  return Expression(Differentiate(node_, variable));
}

Expression operator+(const Expression& a, const Expression& b) {
  return Expression(Add(a.node_, b.node_));
}
Expression operator-(const Expression& a, const Expression& b) {
  return Expression(Subtract(a.node_, b.node_));
}
Expression operator*(const Expression& a, const Expression& b) {
  return Expression(Multiply(a.node_, b.node_));
}
Expression operator/(const Expression& a, const Expression& b) {
  return Expression(Divide(a.node_, b.node_));
}
Expression operator-(const Expression& a) { return Expression(Negate(a.node_)); }
Expression Pow(const Expression& base, const Expression& exponent) {
  return Expression(Power(base.node_, exponent.node_));
}

const char* ToString(ExprFunction function) {
  for (const auto& [name, f] : kFunctions) {
    if (f == function) return name.data();
  }
  return "?";
}

CompiledExpressions::CompiledExpressions(const std::vector<Expression>& expressions,
                                         const std::vector<std::string>& variables,
                                         SwitchRegistry* switches)
    : num_variables_(static_cast<int>(variables.size())) {
  SwitchNodes nodes;
  if (switches != nullptr) {
    nodes.num_state_variables = switches->num_state_variables;
    for (const Expression& g : switches->arguments) nodes.arguments.push_back(g.node_);
  }
  programs_.reserve(expressions.size());
  for (const Expression& e : expressions) {
    std::vector<Instruction> program;
    int depth = 0;
    int max_depth = 1;
    Emit(*e.node_, variables, program, depth, max_depth, e.ToString(),
         switches != nullptr ? &nodes : nullptr);
    max_stack_ = std::max(max_stack_, max_depth);
    programs_.push_back(std::move(program));
  }
  if (switches != nullptr) {
    for (std::size_t i = switches->arguments.size(); i < nodes.arguments.size(); ++i) {
      switches->arguments.push_back(Expression(nodes.arguments[i]));
    }
  }
}

void CompiledExpressions::EvaluateColumns(const Eigen::Ref<const Eigen::MatrixXd>& data,
                                          Eigen::MatrixXd& out) const {
  out.resize(data.rows(), size());
  for (long begin = 0; begin < data.rows(); begin += kBlockRows) {
    const long rows = std::min(kBlockRows, static_cast<long>(data.rows()) - begin);
    EvaluateBlock(data, begin, rows, out.middleRows(begin, rows));
  }
}

void CompiledExpressions::EvaluateBlock(const Eigen::Ref<const Eigen::MatrixXd>& data,
                                        long row_begin, long num_rows,
                                        Eigen::Ref<Eigen::MatrixXd> out) const {
  if (data.cols() != num_variables_) {
    throw std::invalid_argument("CompiledExpressions: data has " + std::to_string(data.cols()) +
                                " columns; expected one per variable (" +
                                std::to_string(num_variables_) + ")");
  }
  // The stack holds max_stack_ arrays of kBlockRows values; blocks longer than that are split.
  thread_local std::vector<double> storage;
  storage.resize(static_cast<std::size_t>(max_stack_) * kBlockRows);
  for (long done = 0; done < num_rows; done += kBlockRows) {
    const long n = std::min(kBlockRows, num_rows - done);
    const long first = row_begin + done;
    for (int j = 0; j < size(); ++j) {
      int top = -1;  // index of the top array
      auto slot = [&](int k) { return Eigen::Map<Eigen::ArrayXd>(storage.data() + k * kBlockRows, n); };
      for (const Instruction& ins : programs_[j]) {
        switch (ins.op) {
          case Op::kNumber: slot(++top).setConstant(ins.value); break;
          case Op::kVariable: slot(++top) = data.col(ins.index).segment(first, n).array(); break;
          case Op::kNegate: slot(top) = -slot(top); break;
          case Op::kAdd: --top; slot(top) += slot(top + 1); break;
          case Op::kSubtract: --top; slot(top) -= slot(top + 1); break;
          case Op::kMultiply: --top; slot(top) *= slot(top + 1); break;
          case Op::kDivide: --top; slot(top) /= slot(top + 1); break;
          case Op::kPower: {
            --top;
            auto a = slot(top);
            auto b = slot(top + 1);
            for (long i = 0; i < n; ++i) a[i] = std::pow(a[i], b[i]);
            break;
          }
          case Op::kSquare: slot(top) = slot(top).square(); break;
          case Op::kCube: slot(top) = slot(top).square() * slot(top); break;
          case Op::kIntPower: {
            auto a = slot(top);
            for (long i = 0; i < n; ++i) a[i] = IntPower(a[i], ins.index);
            break;
          }
          case Op::kFunction: {
            auto a = slot(top);
            for (long i = 0; i < n; ++i) a[i] = ApplyFunction(ins.function, a[i]);
            break;
          }
        }
      }
      out.col(j).segment(done, n) = slot(0).matrix();
    }
  }
}

void CompiledExpressions::EvaluatePoint(const double* point, double* out) const {
  EvaluatePointInMode(point, nullptr, out);
}

void CompiledExpressions::EvaluatePointInMode(const double* point, const double* mode,
                                              double* out) const {
  std::array<double, 64> fixed;  // not zeroed: every slot is written before it is read
  std::vector<double> dynamic;
  double* stack = fixed.data();
  if (max_stack_ > static_cast<int>(fixed.size())) {
    dynamic.resize(max_stack_);
    stack = dynamic.data();
  }
  for (int j = 0; j < size(); ++j) {
    int top = -1;
    for (const Instruction& ins : programs_[j]) {
      switch (ins.op) {
        case Op::kNumber: stack[++top] = ins.value; break;
        case Op::kVariable: stack[++top] = point[ins.index]; break;
        case Op::kNegate: stack[top] = -stack[top]; break;
        case Op::kAdd: --top; stack[top] += stack[top + 1]; break;
        case Op::kSubtract: --top; stack[top] -= stack[top + 1]; break;
        case Op::kMultiply: --top; stack[top] *= stack[top + 1]; break;
        case Op::kDivide: --top; stack[top] /= stack[top + 1]; break;
        case Op::kPower: --top; stack[top] = std::pow(stack[top], stack[top + 1]); break;
        case Op::kSquare: stack[top] = stack[top] * stack[top]; break;
        case Op::kCube: stack[top] = stack[top] * stack[top] * stack[top]; break;
        case Op::kIntPower: stack[top] = IntPower(stack[top], ins.index); break;
        case Op::kFunction:
          if (mode != nullptr && ins.index > 0) {
            const double s = mode[ins.index - 1];
            stack[top] = ins.function == ExprFunction::kSign ? s : s * stack[top];
          } else {
            stack[top] = ApplyFunction(ins.function, stack[top]);
          }
          break;
      }
    }
    out[j] = stack[0];
  }
}

}  // namespace sysid
