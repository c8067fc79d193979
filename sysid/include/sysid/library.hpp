#pragma once
// Candidate-term libraries Θ(x; u): ordered lists of expressions over the state and control names.

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

#include "sysid/expression.hpp"

namespace sysid {

/// An ordered list of distinct candidate terms. The feature names are the expressions themselves.
class Library {
 public:
  Library() = default;
  /// Throws std::invalid_argument when two terms print the same.
  explicit Library(std::vector<Expression> terms);
  /// Parses each text with Expression::Parse.
  static Library FromStrings(const std::vector<std::string>& texts);

  const std::vector<Expression>& terms() const { return terms_; }
  int size() const { return static_cast<int>(terms_.size()); }
  std::vector<std::string> names() const;
  /// Index of the term printing as `text` (after parsing it), or -1.
  int IndexOf(std::string_view text) const;

  /// This library followed by the terms of `other` not already in it.
  Library Concatenate(const Library& other) const;
  /// Every product a·b, a from this library, b from `other`, in row-major order, duplicates
  /// (by printed form) dropped. With 1 in both, the product contains both factors' terms.
  Library Product(const Library& other) const;

 private:
  std::vector<Expression> terms_;
};

/// All monomials of `variables` of total degree 0..degree (degree 0 is the constant 1, omitted
/// when include_constant is false), ordered by degree, then lexicographically by variable order
/// (x, y → 1, x, y, x^2, x*y, y^2, ...). Count: C(n + d, d).
Library PolynomialLibrary(const std::vector<std::string>& variables, int degree,
                          bool include_constant = true);
/// sin(k·x), cos(k·x) for each variable x and k = 1..max_frequency, ordered by variable, then k.
Library TrigLibrary(const std::vector<std::string>& variables, int max_frequency);

/// The libraries of the paper and of the command line, by SPEC:
///   poly:D            PolynomialLibrary(states and controls, D)
///   poly:D:VARS       over the comma-separated VARS only (e.g. poly:3:x,v)
///   polync:D[:VARS]   the same without the constant
///   trig:K[:VARS]     TrigLibrary(states (or VARS), K)
///   paper:pendulum, paper:mountaincar  1, x, x^2, sin(kx), cos(kx), k = 1,2,3 for each state x,
///                     plus the controls (the paper's Section 4 library)
///   paper:cartpole    the paper's cart-pole library 1, a, a^2, a·b, a^2·b over the states and
///                     the control (a ≠ b)
/// Throws std::invalid_argument "--library 'poly:x': ..." naming what was expected.
Library LibraryFromSpec(std::string_view spec, const std::vector<std::string>& states,
                        const std::vector<std::string>& controls);

}  // namespace sysid
