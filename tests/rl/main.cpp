// The rl test executable: Boost.Test's main, with the suites from the *_test.cpp files.
#define BOOST_TEST_MODULE rl_tests
#include <boost/test/unit_test.hpp>
