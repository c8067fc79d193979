// `sindy latent` as a user runs it: the README's cascaded-tanks walk-through, the model file it
// writes, and its errors.
#include <boost/test/unit_test.hpp>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sanitized.hpp"
#include "readme_util.hpp"
#include "test_util.hpp"

using test_util::Contains;
using test_util::Quote;
using test_util::ReadText;
using test_util::TempDir;

namespace {

const std::string kTrain = "docs/data/CascadedTanks_train.csv";
const std::string kTest = "docs/data/CascadedTanks_test.csv";
const std::string kStart = "docs/examples/cascaded_tanks_linear.json";

// build/sindy run from the source folder (the README's relative paths); streams kept in `dir`.
test_util::RunResult RunInSource(const std::string& args, const TempDir& dir) {
  return test_util::RunCommand("cd " + Quote(SINDY_SOURCE_DIR) + " && " + test_util::SindyExe() +
                                   " " + args,
                               dir.path());
}

}  // namespace

BOOST_AUTO_TEST_SUITE(latent_cli)

// The commands run from the source folder with its relative data paths, as the README's do; the
// models go to a temporary folder.
// Skipped under the sanitizers as the other README-number checks are (they check numbers only).
BOOST_AUTO_TEST_CASE(readme_walk_through_prints_what_the_readme_quotes,
                     *test_util::kNotSanitized) {
  const std::vector<std::string> quoted = test_util::ReadmeTextLines("## Unmeasured states");
  BOOST_TEST_REQUIRE(quoted.size() >= 10u, "the README's latent-state section was not found");
  TempDir dir("latent_readme");
  const auto at = [&](const char* name) { return Quote(dir.path() / name); };
  std::string printed;
  const std::string tail = " --time t_s --test " + kTest;
  for (const std::string& args :
       {"latent " + kStart + " " + kTrain + tail + " -o " + at("tanks0.json"),
        "latent " + at("tanks0.json") + " " + kTrain + " --time t_s --diagnose",
        "latent " + at("tanks0.json") + " " + kTrain + " --add 'all:x1-10.69+abs(x1-10.69)'" +
            tail + " -o " + at("tanks1.json"),
        "latent " + at("tanks1.json") + " " + kTrain + " --time t_s --diagnose",
        "latent " + at("tanks1.json") + " " + kTrain + " --add 'y_V:x1*y_V'" + tail + " -o " +
            at("tanks2.json")}) {
    const auto r = RunInSource(args, dir);
    BOOST_TEST_REQUIRE(r.exit_code == 0, args << ": " << r.err);
    printed += r.out + r.err;
  }
  test_util::CheckQuotedLines("## Unmeasured states", quoted, printed);
  // The diagnosis prints the command that adds its winner, the one the README runs next.
  BOOST_TEST(Contains(printed, "--add 'all:x1-10.69+abs(x1-10.69)'"));
  BOOST_TEST(Contains(printed, "--add 'y_V:x1*y_V'"));
  // The third round, which the README describes: its winner's refit fits the training file worse.
  const auto next = RunInSource("latent " + at("tanks2.json") + " " + kTrain +
                                 " --time t_s --diagnose --json", dir);
  BOOST_TEST_REQUIRE(next.exit_code == 0, next.err);
  const nlohmann::json d = nlohmann::json::parse(next.out);
  const std::string command = d.at("diagnosis").at("command").get<std::string>();
  const std::size_t add = command.find("--add '");
  BOOST_TEST_REQUIRE(add != std::string::npos, command);
  const std::string term = command.substr(add + 7, command.find('\'', add + 7) - add - 7);
  const auto third = RunInSource("latent " + at("tanks2.json") + " " + kTrain + " --add '" + term +
                                  "'" + tail + " --json", dir);
  BOOST_TEST_REQUIRE(third.exit_code == 0, third.err);
  const nlohmann::json t = nlohmann::json::parse(third.out);
  BOOST_TEST(t.contains("warnings"), third.out);
  // "leaves the test error at 0.34": within 0.005 V of it.
  BOOST_TEST(std::abs(t["test"]["rmse"]["y_V"].get<double>() - 0.34) < 0.005, third.out);

  // The model file records the latent state, its estimated start and the sensor limit.
  const nlohmann::json model = nlohmann::json::parse(ReadText(dir.path() / "tanks2.json"));
  BOOST_TEST(model["latent"]["states"] == nlohmann::json::array({"x1"}));
  BOOST_TEST(model["latent"]["sensor_max"]["y_V"].get<double>() == 10.0);
  BOOST_TEST(model["latent"]["initial"][0].get<double>() != 7.0);  // estimated, not the guess
  BOOST_TEST(model["latent_fit"]["test"]["rmse"]["y_V"].get<double>() < 0.34);
}

BOOST_AUTO_TEST_CASE(bad_options_name_the_option) {
  TempDir dir("latent_bad");
  const std::string source = SINDY_SOURCE_DIR;
  // A model without a latent record needs --latent.
  const std::string plain = Quote(dir.path() / "plain.json");
  {
    nlohmann::json m = nlohmann::json::parse(ReadText(source + "/" + kStart));
    m.erase("latent");
    std::ofstream(dir.path() / "plain.json") << m.dump();
  }
  const auto missing = RunInSource("latent " + plain + " " + kTrain + " --time t_s", dir);
  BOOST_TEST(missing.exit_code == 2);
  BOOST_TEST(Contains(missing.err, "--latent NAME=GUESS is required"), missing.err);
  const auto guess = RunInSource("latent " + plain + " " + kTrain + " --time t_s --latent x1", dir);
  BOOST_TEST(guess.exit_code == 2);
  BOOST_TEST(Contains(guess.err, "--latent 'x1': expected NAME=VALUE"), guess.err);
  const auto unknown = RunInSource("latent " + plain + " " + kTrain + " --time t_s --latent z=1",
                                dir);
  BOOST_TEST(unknown.exit_code == 2);
  BOOST_TEST(Contains(unknown.err, "--latent z: not a state of"), unknown.err);
  const auto sensor = RunInSource("latent " + kStart + " " + kTrain +
                                   " --time t_s --sensor-max x1=3", dir);
  BOOST_TEST(sensor.exit_code == 2);
  BOOST_TEST(Contains(sensor.err, "--sensor-max x1 (given, or in"), sensor.err);
  BOOST_TEST(Contains(sensor.err, "not a measured state of the model (its latent states: x1)"),
             sensor.err);
  const auto add = RunInSource("latent " + kStart + " " + kTrain + " --time t_s --add 'sqrt(x1)'",
                            dir);
  BOOST_TEST(add.exit_code == 2);
  BOOST_TEST(Contains(add.err, "expected STATES:TERM"), add.err);
  const auto term = RunInSource("latent " + kStart + " " + kTrain + " --time t_s --add 'x1:q^2'",
                             dir);
  BOOST_TEST(term.exit_code == 2);
  BOOST_TEST(Contains(term.err, "--add 'x1:q^2'"), term.err);
  // The output never replaces an input.
  const auto over = RunInSource("latent " + kStart + " " + kTrain + " --time t_s -o " + kStart,
                             dir);
  BOOST_TEST(over.exit_code == 2);
}

BOOST_AUTO_TEST_SUITE_END()
