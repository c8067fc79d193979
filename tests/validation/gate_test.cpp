// Tests of validation/gate.hpp: the training gate accepts Pendulum-v1's exact discrete map and
// rejects a wrong one, with its reasons.
#include "validation/gate.hpp"

#include <boost/test/unit_test.hpp>

#include "envs/envs.hpp"
#include "test_util.hpp"

namespace {

// Pendulum-v1's exact map (envs::Task::TrueModel) with every coefficient of `term` scaled.
sysid::SparseModel PendulumModel(const std::string& scaled_term = "", double scale = 1.0) {
  const std::unique_ptr<envs::Env> env = envs::MakeEnv("Pendulum-v1");
  const envs::EnvSpec& spec = env->spec();
  std::vector<std::string> terms;
  const std::vector<envs::TrueTerm> truth = envs::GetTask(spec.id).TrueModel();
  for (const envs::TrueTerm& t : truth) {
    if (std::find(terms.begin(), terms.end(), t.term) == terms.end()) terms.push_back(t.term);
  }
  Eigen::MatrixXd xi = Eigen::MatrixXd::Zero(static_cast<long>(terms.size()), spec.state_dim());
  for (const envs::TrueTerm& t : truth) {
    const long row = std::find(terms.begin(), terms.end(), t.term) - terms.begin();
    const long col = std::find(spec.state_names.begin(), spec.state_names.end(), t.state) -
                     spec.state_names.begin();
    xi(row, col) = t.coefficient * (t.term == scaled_term ? scale : 1.0);
  }
  return sysid::SparseModel(sysid::TimeKind::kDiscrete, spec.dt, spec.state_names,
                            {spec.control_name}, sysid::Library::FromStrings(terms), xi);
}

}  // namespace

BOOST_AUTO_TEST_SUITE(gate)

BOOST_AUTO_TEST_CASE(accepts_the_exact_map) {
  const validation::GateVerdict v = validation::TrainingGate(PendulumModel(), "Pendulum-v1", 1);
  BOOST_TEST(v.accepted, v.reason);
  BOOST_TEST(test_util::Contains(v.reason, "accepted by the validation gate"));
  BOOST_TEST(test_util::Contains(v.reason, "none spurious or missed"));
}

// sin(theta)'s coefficients 20% off: far beyond the coefficient tolerance.
BOOST_AUTO_TEST_CASE(rejects_a_wrong_coefficient_with_reasons) {
  const validation::GateVerdict v =
      validation::TrainingGate(PendulumModel("sin(theta)", 1.2), "Pendulum-v1", 1);
  BOOST_TEST(!v.accepted);
  BOOST_TEST(test_util::Contains(v.reason, "rejected by the validation gate"), v.reason);
  // 0.2 × the true 0.75 of sin(theta) in theta_dot's equation.
  BOOST_TEST(test_util::Contains(v.reason, "largest coefficient error 0.15 exceeds"), v.reason);
}

// A model of other variables cannot be checked: rejected with the reason, never thrown.
BOOST_AUTO_TEST_CASE(rejects_what_it_cannot_check) {
  Eigen::MatrixXd xi(1, 1);
  xi << 0.5;
  const sysid::SparseModel other(sysid::TimeKind::kDiscrete, 0.05, {"y"}, {"u"},
                                 sysid::Library::FromStrings({"y"}), xi);
  const validation::GateVerdict v = validation::TrainingGate(other, "Pendulum-v1", 1);
  BOOST_TEST(!v.accepted);
  BOOST_TEST(test_util::Contains(v.reason, "cannot check this model"), v.reason);
}

BOOST_AUTO_TEST_SUITE_END()
