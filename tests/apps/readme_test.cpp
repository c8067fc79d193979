// The README's walk-through on the Silverbox measurements (docs/data), run as written, so its
// numbers cannot go stale: the fit keeps the cubic spring, and refinement brings the free-run test
// RMSE below 1 mV.
#include <boost/test/unit_test.hpp>
#include <nlohmann/json.hpp>

#include "sysid/model.hpp"
#include "test_util.hpp"

using test_util::RunSindy;

BOOST_AUTO_TEST_SUITE(readme)

BOOST_AUTO_TEST_CASE(silverbox_walk_through) {
  test_util::TempDir dir;
  const std::string data = std::string(SINDY_DOCS_DIR) + "/data/";
  const std::string common = "fit '" + data + "Silverbox_train_multisine.csv' --time t_s --state V2_V,ydot "
                             "--control V1_V --derive 'ydot=d(V2_V)' --derivative fd4 --library poly:3 "
                             "--normalize --threshold 0.01";
  const auto fit = RunSindy(common + " -o '" + (dir / "sb.json").string() + "'", dir.path());
  BOOST_TEST_REQUIRE(fit.exit_code == 0, fit.err);
  const sysid::SparseModel model = sysid::SparseModel::Load(dir / "sb.json");
  const int cubic = model.library().IndexOf("V2_V^3");
  // The Duffing structure: the cubic stiffness term is kept, with a hardening (negative) sign.
  BOOST_TEST(model.coefficients()(cubic, 1) < -1e5);
  BOOST_TEST(model.num_nonzero() <= 8);

  const std::string test_file = "'" + data + "Silverbox_test_multisine.csv'";
  const auto plain = RunSindy("compare '" + (dir / "sb.json").string() + "' " + test_file +
                                  " --hold linear --skip 50 --json",
                              dir.path());
  BOOST_TEST_REQUIRE(plain.exit_code == 0, plain.err);
  const double plain_rmse =
      nlohmann::json::parse(plain.out)["states"]["V2_V"]["simulation"]["rmse"].get<double>();

  const auto refined_fit = RunSindy(common + " --refine --refine-hold linear --refine-segment 50 -o '" +
                                        (dir / "refined.json").string() + "'",
                                    dir.path());
  BOOST_TEST_REQUIRE(refined_fit.exit_code == 0, refined_fit.err);
  const auto refined = RunSindy("compare '" + (dir / "refined.json").string() + "' " + test_file +
                                    " --hold linear --skip 50 --json",
                                dir.path());
  BOOST_TEST_REQUIRE(refined.exit_code == 0, refined.err);
  const double refined_rmse =
      nlohmann::json::parse(refined.out)["states"]["V2_V"]["simulation"]["rmse"].get<double>();
  BOOST_TEST_MESSAGE("Silverbox free-run test RMSE: STLSQ " << plain_rmse * 1e3 << " mV, refined "
                                                            << refined_rmse * 1e3 << " mV");
  // The README reports 16.5 mV and 0.91 mV; the bounds leave room for last-digit changes only
  // in the derivative and solver arithmetic, not for a different result.
  BOOST_TEST(plain_rmse < 0.020);
  BOOST_TEST(refined_rmse < 0.0010);
}

BOOST_AUTO_TEST_SUITE_END()
