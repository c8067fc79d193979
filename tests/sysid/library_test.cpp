// Tests of sysid/library.hpp: polynomial, trigonometric, product and paper libraries.
#include "sysid/library.hpp"

#include <boost/test/unit_test.hpp>

#include "test_util.hpp"

using test_util::MessageContains;

BOOST_AUTO_TEST_SUITE(library)

BOOST_AUTO_TEST_CASE(polynomial_library_lists_every_monomial_once) {
  const sysid::Library lib = sysid::PolynomialLibrary({"x", "y"}, 2);
  BOOST_TEST(lib.names() == (std::vector<std::string>{"1", "x", "y", "x^2", "x*y", "y^2"}),
             boost::test_tools::per_element());
  // C(n + d, d) terms: 4 states + 1 control at degree 3 gives C(8, 3) = 56 (the benchmark size).
  BOOST_TEST(sysid::PolynomialLibrary({"a", "b", "c", "d", "u"}, 3).size() == 56);
  BOOST_TEST(sysid::PolynomialLibrary({"x", "y", "z"}, 2, false).size() == 9);
}

BOOST_AUTO_TEST_CASE(trig_library_uses_integer_frequencies) {
  const sysid::Library lib = sysid::TrigLibrary({"th"}, 2);
  BOOST_TEST(lib.names() == (std::vector<std::string>{"sin(th)", "cos(th)", "sin(2*th)", "cos(2*th)"}),
             boost::test_tools::per_element());
}

BOOST_AUTO_TEST_CASE(product_and_concatenation_drop_duplicates) {
  const sysid::Library a = sysid::Library::FromStrings({"1", "x"});
  const sysid::Library b = sysid::Library::FromStrings({"1", "sin(y)"});
  BOOST_TEST(a.Product(b).names() ==
                 (std::vector<std::string>{"1", "sin(y)", "x", "x*sin(y)"}),
             boost::test_tools::per_element());
  BOOST_TEST(a.Concatenate(b).names() == (std::vector<std::string>{"1", "x", "sin(y)"}),
             boost::test_tools::per_element());
  BOOST_TEST(a.IndexOf("x") == 1);
  BOOST_TEST(a.IndexOf(" x ") == 1);
  BOOST_TEST(a.IndexOf("y") == -1);
}

BOOST_AUTO_TEST_CASE(paper_libraries_have_the_documented_terms) {
  // Pendulum/MountainCar: 1, then x, x^2, sin(kx), cos(kx) (k = 1..3) per state, then u.
  const sysid::Library pendulum =
      sysid::LibraryFromSpec("paper:pendulum", {"theta", "theta_dot"}, {"u"});
  BOOST_TEST(pendulum.size() == 1 + 2 * 8 + 1);
  BOOST_TEST(pendulum.IndexOf("sin(theta)") >= 0);
  BOOST_TEST(pendulum.IndexOf("cos(3*theta_dot)") >= 0);
  // Cart-pole: 1, a, a^2, a*b (a<b), a^2*b (a≠b) over 4 states + the force: 1+5+5+10+20 = 41.
  const sysid::Library cartpole =
      sysid::LibraryFromSpec("paper:cartpole", {"x", "x_dot", "theta", "theta_dot"}, {"force"});
  BOOST_TEST(cartpole.size() == 41);
  BOOST_TEST(cartpole.IndexOf("theta_dot^2*theta") >= 0);
  BOOST_TEST(cartpole.IndexOf("theta*force") >= 0);
}

BOOST_AUTO_TEST_CASE(spec_variable_lists_and_errors) {
  const sysid::Library lib = sysid::LibraryFromSpec("poly:3:x", {"x", "v"}, {"u"});
  BOOST_TEST(lib.names() == (std::vector<std::string>{"1", "x", "x^2", "x^3"}),
             boost::test_tools::per_element());
  BOOST_CHECK_EXCEPTION(sysid::LibraryFromSpec("poly:x", {"x"}, {}), std::invalid_argument,
                        MessageContains("--library 'poly:x': degree 'x' is not an integer"));
  BOOST_CHECK_EXCEPTION(sysid::LibraryFromSpec("fourier:2", {"x"}, {}), std::invalid_argument,
                        MessageContains("unknown library kind 'fourier'"));
  BOOST_CHECK_EXCEPTION(sysid::LibraryFromSpec("poly:2:q", {"x"}, {}), std::invalid_argument,
                        MessageContains("'q' is not a state or control"));
  BOOST_CHECK_EXCEPTION(sysid::Library::FromStrings({"x", "x"}), std::invalid_argument,
                        MessageContains("appears twice"));
}

BOOST_AUTO_TEST_SUITE_END()
