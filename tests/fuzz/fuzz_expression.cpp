// libFuzzer target: the expression parser. A parsed expression must print to text that parses back
// to the same tree, and evaluate (at a point and on columns, identically) without crashing.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string_view>

#include "sysid/expression.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  sysid::Expression expression;
  try {
    expression = sysid::Expression::Parse(text);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  const sysid::Expression back = sysid::Expression::Parse(expression.ToString());
  if (!(back == expression)) std::abort();
  // Derivatives of a parsed expression parse back too.
  for (const std::string& name : expression.Variables()) {
    const sysid::Expression d = expression.Derivative(name);
    if (!(sysid::Expression::Parse(d.ToString()) == d)) std::abort();
  }
  const std::vector<std::string> variables = expression.Variables();
  const sysid::CompiledExpressions compiled({expression}, variables);
  Eigen::MatrixXd points(3, static_cast<Eigen::Index>(variables.size()));
  for (Eigen::Index i = 0; i < points.size(); ++i) points.data()[i] = 0.25 * static_cast<double>(i) - 0.3;
  Eigen::MatrixXd columns;
  compiled.EvaluateColumns(points, columns);
  for (Eigen::Index r = 0; r < points.rows(); ++r) {
    const Eigen::VectorXd row = points.row(r).transpose();
    double value = 0.0;
    compiled.EvaluatePoint(row.data(), &value);
    // Column and point evaluation are the same arithmetic: equal, or both NaN.
    if (!(value == columns(r, 0) || (std::isnan(value) && std::isnan(columns(r, 0))))) std::abort();
  }
  return 0;
}
