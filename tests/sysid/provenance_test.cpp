// Tests of sysid/provenance.hpp: the typed provenance of model files, parsed leniently and
// written back with the key names of docs/CLI.md.
#include "sysid/provenance.hpp"

#include <boost/test/unit_test.hpp>
#include <nlohmann/json.hpp>

#include "sysid/model.hpp"

BOOST_AUTO_TEST_SUITE(provenance)

BOOST_AUTO_TEST_CASE(round_trip_keeps_every_recorded_field) {
  sysid::Provenance p;
  p.command = "sindy fit data.csv --state x -o m.json";
  p.argv = {"sindy", "fit", "data.csv", "--state", "x", "-o", "m.json"};
  p.data = "data.csv";
  p.samples = 120;
  p.episodes = 3;
  p.library = {"poly:2"};
  p.extra_terms = {"sign(v)"};
  p.method = "best-subset";
  p.threshold = 0.05;
  p.alpha = 0.0;
  p.max_terms = 4;
  p.criterion = "aicc";
  p.normalize_columns = true;
  p.unbias = false;
  p.derivative = "savgol:21:3";
  p.derived_columns = {{"v", "x", "fd4"}};
  p.time_column = "time";
  p.env = "Pendulum-v1";
  p.seed = 7;
  const std::string text = std::string("{\"provenance\": ") + sysid::ProvenanceJson(p) + "}";
  const sysid::Provenance q = sysid::ParseProvenance(text);
  BOOST_TEST(q.command == p.command);
  BOOST_TEST(q.argv == p.argv);
  BOOST_TEST(q.data == p.data);
  BOOST_TEST(q.samples == 120);
  BOOST_TEST(q.episodes == 3);
  BOOST_TEST(q.library == p.library);
  BOOST_TEST(q.extra_terms == p.extra_terms);
  BOOST_TEST(q.method == "best-subset");
  BOOST_TEST(*q.threshold == 0.05);
  BOOST_TEST(*q.alpha == 0.0);
  BOOST_TEST(*q.max_terms == 4);
  BOOST_TEST(q.criterion == "aicc");
  BOOST_TEST(*q.normalize_columns);
  BOOST_TEST(!*q.unbias);
  BOOST_TEST(q.derivative == "savgol:21:3");
  BOOST_REQUIRE(q.derived_columns.size() == 1u);
  BOOST_TEST(q.derived_columns[0].name == "v");
  BOOST_TEST(q.derived_columns[0].source == "x");
  BOOST_TEST(q.derived_columns[0].derivative == "fd4");
  BOOST_TEST(q.time_column == "time");
  BOOST_TEST(q.env == "Pendulum-v1");
  BOOST_TEST(*q.seed == 7u);
  BOOST_TEST(!q.empty());
}

// Hand-edited and older files: a mistyped key is left unrecorded, the rest still read; no
// provenance at all is an empty one, not an error.
BOOST_AUTO_TEST_CASE(mistyped_and_missing_keys_are_left_unrecorded) {
  const sysid::Provenance p = sysid::ParseProvenance(
      R"({"provenance": {"time_column": 3, "argv": ["sindy", 1], "command": "sindy fit a.csv",
          "derived_columns": [{"name": "v", "source": "x"}, {"name": "w", "source": "y",
          "derivative": "fd"}], "threshold": "high", "samples": 1.5}})");
  BOOST_TEST(p.time_column.empty());
  BOOST_TEST(p.argv.empty());
  BOOST_TEST(p.command == "sindy fit a.csv");
  BOOST_REQUIRE(p.derived_columns.size() == 1u);  // the first lacks its derivative
  BOOST_TEST(p.derived_columns[0].name == "w");
  BOOST_TEST(!p.threshold);
  BOOST_TEST(p.samples == -1);
  BOOST_TEST(sysid::ParseProvenance("{}").empty());
  BOOST_TEST(sysid::ParseProvenance("not json").empty());
  BOOST_TEST(sysid::ParseProvenance(R"({"provenance": [1, 2]})").empty());
}

BOOST_AUTO_TEST_CASE(recorded_derivative_is_absent_for_discrete_fits) {
  sysid::Provenance p;
  BOOST_TEST(!p.recorded_derivative());
  p.derivative = "none";
  BOOST_TEST(!p.recorded_derivative());
  p.derivative = "fd4";
  BOOST_TEST(*p.recorded_derivative() == "fd4");
}

// The model carries its provenance: set with the metadata, written by ToJson, read back by
// FromJson.
BOOST_AUTO_TEST_CASE(model_files_carry_the_provenance) {
  Eigen::MatrixXd xi(1, 1);
  xi << -2.0;
  sysid::SparseModel model(sysid::TimeKind::kContinuous, 0.1, {"x"}, {},
                           sysid::Library::FromStrings({"x"}), xi);
  sysid::Provenance p;
  p.time_column = "time";
  p.derived_columns = {{"v", "x", "fd"}};
  model.SetMetadataJson(std::string("{\"provenance\": ") + sysid::ProvenanceJson(p) +
                        ", \"note\": 1}");
  BOOST_TEST(model.provenance().time_column == "time");
  const sysid::SparseModel back = sysid::SparseModel::FromJson(model.ToJson(), "inline");
  BOOST_TEST(back.provenance().time_column == "time");
  BOOST_TEST(back.provenance().derived_columns.size() == 1u);
  BOOST_TEST(nlohmann::json::parse(back.metadata_json())["note"] == 1);
  // Extra keys passed to ToJson replace metadata keys of the same name.
  BOOST_TEST(nlohmann::json::parse(model.ToJson(R"({"note": 2})"))["note"] == 2);
  BOOST_CHECK_THROW(model.SetMetadataJson(R"({"terms": []})"), std::invalid_argument);
  BOOST_CHECK_THROW(model.SetMetadataJson("[1]"), std::invalid_argument);
}

BOOST_AUTO_TEST_SUITE_END()
