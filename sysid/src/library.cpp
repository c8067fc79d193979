#include "sysid/library.hpp"

#include <algorithm>
#include <charconv>
#include <set>
#include <sstream>
#include <stdexcept>

namespace sysid {

namespace {

Expression Monomial(const std::vector<std::string>& variables, const std::vector<int>& powers) {
  Expression result = Expression::Number(1.0);
  for (std::size_t i = 0; i < variables.size(); ++i) {
    if (powers[i] == 0) continue;
    Expression factor = Expression::Variable(variables[i]);
    if (powers[i] > 1) factor = Pow(factor, Expression::Number(powers[i]));
    result = result * factor;
  }
  return result;
}

// All exponent vectors of total degree `degree`, first variable's power descending, which gives
// x^2, x*y, y^2 for (x, y).
void Compositions(int num_variables, int degree, int index, std::vector<int>& current,
                  std::vector<std::vector<int>>& out) {
  if (index == num_variables - 1) {
    current[index] = degree;
    out.push_back(current);
    return;
  }
  for (int p = degree; p >= 0; --p) {
    current[index] = p;
    Compositions(num_variables, degree - p, index + 1, current, out);
  }
  current[index] = 0;
}

std::vector<std::string> SplitList(std::string_view text) {
  std::vector<std::string> items;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = text.find(',', start);
    const std::size_t end = comma == std::string_view::npos ? text.size() : comma;
    items.emplace_back(text.substr(start, end - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return items;
}

[[noreturn]] void BadSpec(std::string_view spec, const std::string& what) {
  throw std::invalid_argument("--library '" + std::string(spec) + "': " + what +
                              "; expected poly:DEGREE[:VARS], polync:DEGREE[:VARS], "
                              "trig:K[:VARS], paper:pendulum, paper:mountaincar or paper:cartpole");
}

int ParsePositive(std::string_view spec, std::string_view text, const char* what, int max) {
  int value = 0;
  const auto result = std::from_chars(text.data(), text.data() + text.size(), value);
  if (result.ec != std::errc() || result.ptr != text.data() + text.size() || value < 1 ||
      value > max) {
    BadSpec(spec, std::string(what) + " '" + std::string(text) + "' is not an integer in 1.." +
                      std::to_string(max));
  }
  return value;
}

}  // namespace

Library::Library(std::vector<Expression> terms) : terms_(std::move(terms)) {
  std::set<std::string> seen;
  for (const Expression& term : terms_) {
    if (!seen.insert(term.ToString()).second) {
      throw std::invalid_argument("Library: the term '" + term.ToString() +
                                  "' appears twice; every term must be distinct");
    }
  }
}

Library Library::FromStrings(const std::vector<std::string>& texts) {
  std::vector<Expression> terms;
  terms.reserve(texts.size());
  for (const std::string& text : texts) terms.push_back(Expression::Parse(text));
  return Library(std::move(terms));
}

std::vector<std::string> Library::names() const {
  std::vector<std::string> out;
  out.reserve(terms_.size());
  for (const Expression& term : terms_) out.push_back(term.ToString());
  return out;
}

int Library::IndexOf(std::string_view text) const {
  const std::string canonical = Expression::Parse(text).ToString();
  for (int i = 0; i < size(); ++i) {
    if (terms_[i].ToString() == canonical) return i;
  }
  return -1;
}

Library Library::Concatenate(const Library& other) const {
  std::vector<Expression> terms = terms_;
  std::set<std::string> seen;
  for (const Expression& term : terms_) seen.insert(term.ToString());
  for (const Expression& term : other.terms_) {
    if (seen.insert(term.ToString()).second) terms.push_back(term);
  }
  return Library(std::move(terms));
}

Library Library::Product(const Library& other) const {
  std::vector<Expression> terms;
  std::set<std::string> seen;
  for (const Expression& a : terms_) {
    for (const Expression& b : other.terms_) {
      Expression product = a * b;
      if (seen.insert(product.ToString()).second) terms.push_back(product);
    }
  }
  return Library(std::move(terms));
}

Library PolynomialLibrary(const std::vector<std::string>& variables, int degree,
                          bool include_constant) {
  if (degree < 0) {
    throw std::invalid_argument("PolynomialLibrary: degree = " + std::to_string(degree) +
                                "; must be >= 0");
  }
  std::vector<Expression> terms;
  if (include_constant) terms.push_back(Expression::Number(1.0));
  if (variables.empty()) return Library(std::move(terms));
  for (int d = 1; d <= degree; ++d) {
    std::vector<std::vector<int>> powers;
    std::vector<int> current(variables.size(), 0);
    Compositions(static_cast<int>(variables.size()), d, 0, current, powers);
    for (const auto& p : powers) terms.push_back(Monomial(variables, p));
  }
  return Library(std::move(terms));
}

Library TrigLibrary(const std::vector<std::string>& variables, int max_frequency) {
  if (max_frequency < 1) {
    throw std::invalid_argument("TrigLibrary: max_frequency = " + std::to_string(max_frequency) +
                                "; must be >= 1");
  }
  std::vector<Expression> terms;
  for (const std::string& name : variables) {
    for (int k = 1; k <= max_frequency; ++k) {
      const Expression argument = Expression::Number(k) * Expression::Variable(name);
      terms.push_back(Expression::Function(ExprFunction::kSin, argument));
      terms.push_back(Expression::Function(ExprFunction::kCos, argument));
    }
  }
  return Library(std::move(terms));
}

Library LibraryFromSpec(std::string_view spec, const std::vector<std::string>& states,
                        const std::vector<std::string>& controls) {
  std::vector<std::string> all = states;
  all.insert(all.end(), controls.begin(), controls.end());
  const std::size_t colon = spec.find(':');
  if (colon == std::string_view::npos) BadSpec(spec, "no ':'");
  const std::string_view kind = spec.substr(0, colon);
  std::string_view rest = spec.substr(colon + 1);
  std::string_view vars_text;
  const std::size_t second = rest.find(':');
  if (second != std::string_view::npos) {
    vars_text = rest.substr(second + 1);
    rest = rest.substr(0, second);
  }
  auto variables = [&](const std::vector<std::string>& fallback) {
    if (vars_text.empty()) return fallback;
    std::vector<std::string> list = SplitList(vars_text);
    for (const std::string& v : list) {
      if (std::find(all.begin(), all.end(), v) == all.end()) {
        std::string known;
        for (const auto& a : all) known += (known.empty() ? "" : ", ") + a;
        BadSpec(spec, "'" + v + "' is not a state or control (" + known + ")");
      }
    }
    return list;
  };
  if (kind == "poly" || kind == "polync") {
    const int degree = ParsePositive(spec, rest, "degree", 12);
    return PolynomialLibrary(variables(all), degree, kind == "poly");
  }
  if (kind == "trig") {
    const int k = ParsePositive(spec, rest, "frequency", 50);
    return TrigLibrary(variables(states), k);
  }
  if (kind == "paper") {
    if (!vars_text.empty()) BadSpec(spec, "the paper's libraries take no variable list");
    if (rest == "pendulum" || rest == "mountaincar") {
      // 1, then per state x: x, x^2, sin(kx), cos(kx) for k = 1, 2, 3; then the controls.
      std::vector<Expression> terms{Expression::Number(1.0)};
      for (const std::string& name : states) {
        const Expression x = Expression::Variable(name);
        terms.push_back(x);
        terms.push_back(Pow(x, Expression::Number(2.0)));
        const Library trig = TrigLibrary({name}, 3);
        for (const Expression& t : trig.terms()) terms.push_back(t);
      }
      for (const std::string& name : controls) terms.push_back(Expression::Variable(name));
      return Library(std::move(terms));
    }
    if (rest == "cartpole") {
      // 1, a, a^2, a*b (a before b), a^2*b (a ≠ b) over the states and the controls.
      std::vector<Expression> terms{Expression::Number(1.0)};
      std::vector<Expression> vars;
      for (const std::string& name : all) vars.push_back(Expression::Variable(name));
      const Expression two = Expression::Number(2.0);
      for (const Expression& a : vars) terms.push_back(a);
      for (const Expression& a : vars) terms.push_back(Pow(a, two));
      for (std::size_t i = 0; i < vars.size(); ++i) {
        for (std::size_t j = i + 1; j < vars.size(); ++j) terms.push_back(vars[i] * vars[j]);
      }
      for (std::size_t i = 0; i < vars.size(); ++i) {
        for (std::size_t j = 0; j < vars.size(); ++j) {
          if (i != j) terms.push_back(Pow(vars[i], two) * vars[j]);
        }
      }
      return Library(std::move(terms));
    }
    BadSpec(spec, "unknown paper library '" + std::string(rest) + "'");
  }
  BadSpec(spec, "unknown library kind '" + std::string(kind) + "'");
}

}  // namespace sysid
