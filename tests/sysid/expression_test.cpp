// Tests of sysid/expression.hpp: parsing, printing round trips, evaluation, derivatives.
#include "sysid/expression.hpp"

#include <boost/test/unit_test.hpp>
#include <cmath>
#include <random>

#include "test_util.hpp"

using sysid::CompiledExpressions;
using sysid::Expression;
using test_util::MessageContains;

namespace {

double EvalPoint(const Expression& e, const std::vector<std::string>& vars,
                 const std::vector<double>& point) {
  const CompiledExpressions compiled({e}, vars);
  double out = 0.0;
  compiled.EvaluatePoint(point.data(), &out);
  return out;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(expression)

BOOST_AUTO_TEST_CASE(precedence_and_associativity_follow_the_grammar) {
  const std::vector<std::string> vars{"x", "y"};
  const std::vector<double> p{2.0, 3.0};
  // -x^2 is -(x^2); x^y^2 is x^(y^2); a-b-c is (a-b)-c; a/b/c is (a/b)/c.
  BOOST_TEST(EvalPoint(Expression::Parse("-x^2"), vars, p) == -4.0);
  BOOST_TEST(EvalPoint(Expression::Parse("x^y^2"), vars, p) == std::pow(2.0, 9.0));
  BOOST_TEST(EvalPoint(Expression::Parse("x-y-1"), vars, p) == -2.0);
  BOOST_TEST(EvalPoint(Expression::Parse("x/y/2"), vars, p) == (2.0 / 3.0) / 2.0);
  BOOST_TEST(EvalPoint(Expression::Parse("2*x+y*3"), vars, p) == 13.0);
  BOOST_TEST(EvalPoint(Expression::Parse("x^-1"), vars, p) == 0.5);
  BOOST_TEST(EvalPoint(Expression::Parse("sign(x - 5) * abs(-y)"), vars, p) == -3.0);
  BOOST_TEST(EvalPoint(Expression::Parse("1.5e-3 * x"), vars, p) == 1.5e-3 * 2.0);
}

BOOST_AUTO_TEST_CASE(printed_text_parses_back_to_the_same_tree) {
  const char* texts[] = {"x",           "-x",          "x^2",          "-x^2",
                         "(-x)^2",      "x-(y-1)",     "x/(y*2)",      "(x+y)*(x-y)",
                         "x^y^2",       "(x^y)^2",     "sin(2*x)",     "x^(-2)",
                         "-1.25e-07*x", "tanh(x/0.1)", "--x",          "x*(-2)",
                         "sqrt(abs(x))*sign(y)",       "exp(-x^2/2)",  "0.1+0.2",
                         "x - -2",      "log(1 + y)*cos(3*x)"};
  for (const char* text : texts) {
    const Expression e = Expression::Parse(text);
    const Expression back = Expression::Parse(e.ToString());
    BOOST_TEST_INFO(text << " printed as " << e.ToString());
    BOOST_TEST((back == e));
    BOOST_TEST(back.ToString() == e.ToString());
  }
  BOOST_TEST(Expression::Parse("x*(y*2)").ToString() == "x*(y*2)");  // grouping is kept
  BOOST_TEST(Expression::Parse("( x  +  y )").ToString() == "x+y");
}

BOOST_AUTO_TEST_CASE(numbers_round_trip_bit_for_bit) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-300, 300);
  for (int i = 0; i < 2000; ++i) {
    const double value = std::ldexp(mantissa(rng), exponent(rng) / 10 * 10 / 3);
    const Expression e = Expression::Number(value) * Expression::Variable("x");
    const Expression back = Expression::Parse(e.ToString());
    BOOST_TEST((back == e), e.ToString());
  }
}

BOOST_AUTO_TEST_CASE(parse_errors_name_the_position_and_what_was_expected) {
  BOOST_CHECK_EXCEPTION(Expression::Parse("x+"), std::invalid_argument,
                        MessageContains("at character 3"));
  BOOST_CHECK_EXCEPTION(Expression::Parse("sin(x"), std::invalid_argument,
                        MessageContains("expected ')'"));
  BOOST_CHECK_EXCEPTION(Expression::Parse("foo(x)"), std::invalid_argument,
                        MessageContains("unknown function 'foo'"));
  BOOST_CHECK_EXCEPTION(Expression::Parse(""), std::invalid_argument, MessageContains("empty"));
  BOOST_CHECK_EXCEPTION(Expression::Parse("x $ y"), std::invalid_argument,
                        MessageContains("unexpected '$'"));
  BOOST_CHECK_EXCEPTION(Expression::Parse("1e999*x"), std::invalid_argument,
                        MessageContains("not a finite number"));
}

BOOST_AUTO_TEST_CASE(unknown_variable_is_reported_with_the_known_ones) {
  BOOST_CHECK_EXCEPTION(CompiledExpressions({Expression::Parse("sin(q)")}, {"x", "v"}),
                        std::invalid_argument, MessageContains("uses 'q', which is not one of: x, v"));
}

BOOST_AUTO_TEST_CASE(column_and_point_evaluation_agree_bit_for_bit) {
  const std::vector<std::string> vars{"x", "v", "u"};
  const std::vector<Expression> terms = {
      Expression::Parse("1"),          Expression::Parse("x*v^2"), Expression::Parse("sin(3*x)"),
      Expression::Parse("v*abs(v)"),   Expression::Parse("x^5"),   Expression::Parse("exp(-x)/(1+v^2)"),
      Expression::Parse("u^-3"),       Expression::Parse("x^2.5 + tanh(u)")};
  const CompiledExpressions compiled(terms, vars);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> dist(0.1, 2.0);
  Eigen::MatrixXd data(1000, 3);  // more rows than one evaluation block
  for (Eigen::Index i = 0; i < data.size(); ++i) data.data()[i] = dist(rng);
  Eigen::MatrixXd columns;
  compiled.EvaluateColumns(data, columns);
  BOOST_TEST(columns.rows() == 1000);
  BOOST_TEST(columns.cols() == 8);
  for (Eigen::Index i = 0; i < data.rows(); ++i) {
    const Eigen::VectorXd row = data.row(i).transpose();
    std::vector<double> out(terms.size());
    compiled.EvaluatePoint(row.data(), out.data());
    for (std::size_t j = 0; j < terms.size(); ++j) {
      BOOST_TEST(out[j] == columns(i, static_cast<Eigen::Index>(j)));
    }
  }
  // And against hand-written formulas (exact for products; libm for the rest, same calls).
  const double x = data(3, 0), v = data(3, 1), u = data(3, 2);
  BOOST_TEST(columns(3, 1) == x * (v * v));
  BOOST_TEST(columns(3, 2) == std::sin(3 * x));
  BOOST_TEST(columns(3, 3) == v * std::abs(v));
  BOOST_TEST(columns(3, 5) == std::exp(-x) / (1 + v * v));
  BOOST_TEST(std::abs(columns(3, 6) - std::pow(u, -3.0)) <= 4e-16 * std::abs(columns(3, 6)));
}

BOOST_AUTO_TEST_CASE(derivatives_match_central_differences) {
  // Symbolic ∂/∂x against a central difference with h = 1e-6: truncation O(h²) ~ 1e-12 and
  // rounding ~ ε/h ~ 1e-10 times the function scale, so 1e-7 relative is a safe bound.
  const std::vector<std::string> vars{"x", "y"};
  const char* texts[] = {"x^3*y",     "sin(2*x)*cos(y)", "exp(x*y)",   "x/(1+y^2)",
                         "sqrt(x)",   "log(x)*y",        "tanh(x/0.3)", "x^y",
                         "tan(x)",    "abs(x)*x",        "(x+y)^2/x"};
  const double x = 0.7, y = 1.3, h = 1e-6;
  for (const char* text : texts) {
    const Expression e = Expression::Parse(text);
    const Expression d = e.Derivative("x");
    const double symbolic = EvalPoint(d, vars, {x, y});
    const double numeric =
        (EvalPoint(e, vars, {x + h, y}) - EvalPoint(e, vars, {x - h, y})) / (2 * h);
    BOOST_TEST_INFO(text << "  d/dx = " << d.ToString());
    BOOST_TEST(std::abs(symbolic - numeric) <= 1e-7 * std::max(1.0, std::abs(numeric)));
  }
  // Simplification: no 0* or 1* leftovers.
  BOOST_TEST(Expression::Parse("x^2").Derivative("x").ToString() == "2*x");
  BOOST_TEST(Expression::Parse("3*y").Derivative("x").ToString() == "0");
  BOOST_TEST(Expression::Parse("sin(x)").Derivative("x").ToString() == "cos(x)");
  BOOST_TEST(Expression::Parse("sign(x)").Derivative("x").ToString() == "0");
}

BOOST_AUTO_TEST_CASE(variables_are_listed_once_in_order) {
  const auto names = Expression::Parse("y*x + sin(y) - z").Variables();
  BOOST_TEST(names == (std::vector<std::string>{"y", "x", "z"}), boost::test_tools::per_element());
}

// Hostile terms never crash: deep nesting and long flat sums are refused with a message (they
// would overflow the stack of the recursive tree walks), terms within the bounds still work.
BOOST_AUTO_TEST_CASE(deep_or_huge_terms_are_refused_with_a_message_not_a_crash) {
  const std::string nested = std::string(20000, '(') + "x" + std::string(20000, ')');
  BOOST_CHECK_EXCEPTION(Expression::Parse(nested), std::invalid_argument,
                        MessageContains("nests more than 256 levels"));
  std::string sum = "x";
  for (int k = 1; k < 50000; ++k) sum += "+x";
  BOOST_CHECK_EXCEPTION(Expression::Parse(sum), std::invalid_argument,
                        MessageContains("characters, more than the 65536"));
  std::string flat = "x";
  for (int k = 1; k < 5000; ++k) flat += "+x";
  BOOST_CHECK_EXCEPTION(Expression::Parse(flat), std::invalid_argument,
                        MessageContains("nests more than 256 levels"));
  BOOST_CHECK_EXCEPTION(Expression::Parse(std::string(10000, '-') + "x"), std::invalid_argument,
                        MessageContains("nests more than 256 levels"));
  std::string powers = "x";
  for (int k = 0; k < 1000; ++k) powers += "^x";
  BOOST_CHECK_EXCEPTION(Expression::Parse(powers), std::invalid_argument,
                        MessageContains("nests more than 256 levels"));
  // Within the bounds: a 200-term sum and 100 nested functions parse, print back and compile.
  std::string ok = "x";
  for (int k = 1; k < 200; ++k) ok += "+x";
  BOOST_TEST(Expression::Parse(Expression::Parse(ok).ToString()).ToString() ==
             Expression::Parse(ok).ToString());
  std::string functions = "x";
  for (int k = 0; k < 100; ++k) functions = "sin(" + functions + ")";
  BOOST_CHECK_NO_THROW(Expression::Parse(functions));
}

BOOST_AUTO_TEST_CASE(variable_names_must_be_identifiers_of_the_grammar) {
  for (const char* good : {"x", "theta_dot", "_v", "V2_V", "x1"}) {
    BOOST_TEST(sysid::IsValidVariableName(good), good);
  }
  // Each of these would read back as something else: a number, an expression, two names.
  for (const char* bad : {"1e3", "2", "x*y", "theta dot", "0x10", "", "x-1", "a.b", "(x)"}) {
    BOOST_TEST(!sysid::IsValidVariableName(bad), bad);
  }
  BOOST_CHECK_EXCEPTION(sysid::RequireValidVariableName("1e3", "--state"), std::invalid_argument,
                        MessageContains("--state '1e3': not a valid variable name"));
}

BOOST_AUTO_TEST_SUITE_END()
