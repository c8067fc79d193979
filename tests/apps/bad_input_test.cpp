// The bad-input corpus: every malformed input a user can feed `sindy` gets exit code 2, a message
// that names the file, line and column (or the option) and what was expected, and leaves the
// output file untouched (an existing one keeps its contents, a missing one is not created).
#include <boost/test/unit_test.hpp>
#include <nlohmann/json.hpp>
#include <filesystem>
#include <sstream>

#include "test_util.hpp"

using test_util::Quote;
using test_util::ReadText;
using test_util::RunSindy;
using test_util::TempDir;
using test_util::WriteText;

namespace {

struct BadCase {
  std::string name;
  std::string file_text;  // written to in.csv (or in.json for model cases)
  std::string command;    // with IN for the input path and OUT for the output path
  std::vector<std::string> expected;  // substrings of stderr
};

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  for (std::size_t pos = text.find(from); pos != std::string::npos; pos = text.find(from, pos + to.size())) {
    text.replace(pos, from.size(), to);
  }
  return text;
}

const char* kGoodModel = R"({"format": "sindy-model", "version": 1, "time": "discrete", "dt": 0.05,
 "state": ["x", "v"], "control": ["u"], "terms": ["x", "v", "u"],
 "coefficients": [[1, 0.05, 0], [0, 1, 0.05]]})";

// A short episode in the layout of kGoodModel.
const char* kGoodData = "t,x,v,u\n0,1,0,0\n0.05,1,0,0\n0.1,1,0,0\n0.15,1,0,0\n0.2,1,0,0\n";

void RunCase(const BadCase& c, bool output_exists) {
  TempDir dir;
  const bool is_model = c.command.find("IN.json") != std::string::npos;
  const auto in = dir / (is_model ? "in.json" : "in.csv");
  WriteText(in, c.file_text);
  WriteText(dir / "model.json", kGoodModel);
  const auto out = dir / "out.file";
  if (output_exists) WriteText(out, "OLD CONTENTS\n");
  std::string command = Replace(c.command, is_model ? "IN.json" : "IN", Quote(in));
  command = Replace(command, "MODEL", Quote(dir / "model.json"));
  command = Replace(command, "OUT", Quote(out));
  const auto result = RunSindy(command, dir.path());
  BOOST_TEST(result.exit_code == 2, c.name << ": exit " << result.exit_code << "\n" << result.err);
  for (const std::string& needle : c.expected) {
    BOOST_TEST(result.err.find(needle) != std::string::npos,
               c.name << ": stderr lacks '" << needle << "':\n" << result.err);
  }
  if (output_exists) {
    BOOST_TEST(ReadText(out) == "OLD CONTENTS\n", c.name << ": the existing output changed");
  } else {
    BOOST_TEST(!std::filesystem::exists(out), c.name << ": an output file was created");
  }
  // No temporary files left beside the output.
  int entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++entries;
  BOOST_TEST(entries == (output_exists ? 5 : 4), c.name << ": stray files in the output directory");
}

std::string BigCsvWithBadRowNearTheEnd() {
  std::ostringstream csv;
  csv << "t,x\n";
  for (int k = 0; k < 200000; ++k) {
    if (k == 199990) {
      csv << k << ",oops\n";
    } else {
      csv << k << ',' << (k % 7) * 0.5 << '\n';
    }
  }
  return csv.str();
}

const std::vector<BadCase>& Cases() {
  static const std::vector<BadCase> cases = {
      {"empty file", "", "fit IN --state x -o OUT", {"in.csv:1:1:", "empty"}},
      {"header only", "t,x\n", "fit IN --state x -o OUT", {"in.csv:", "no data rows"}},
      {"missing column", "t,x\n0,1\n1,2\n2,3\n", "fit IN --state x,v -o OUT", {"in.csv:1:", "'v'"}},
      {"duplicated column", "t,x,x\n0,1,1\n1,2,2\n", "fit IN --state x -o OUT",
       {"in.csv:1:5:", "'x' appears twice"}},
      {"not a number", "t,x\n0,1\n1,abc\n2,3\n", "fit IN --state x -o OUT", {"in.csv:3:3:", "'abc'"}},
      {"NaN", "t,x\n0,1\n1,NaN\n2,3\n", "fit IN --state x -o OUT", {"in.csv:3:3:", "NaN"}},
      {"Inf", "t,x\n0,1\n1,inf\n2,3\n", "fit IN --state x -o OUT", {"in.csv:3:3:", "inf"}},
      {"ragged row", "t,x\n0,1\n1,2,3\n2,3\n", "fit IN --state x -o OUT", {"in.csv:3:", "3 fields"}},
      {"UTF-8 byte-order mark", "\xEF\xBB\xBFt,x\n0,1\n", "fit IN --state x -o OUT",
       {"in.csv:1:1:", "byte-order mark"}},
      {"time goes backwards", "t,x\n0,1\n1,2\n0.5,3\n3,4\n", "fit IN --state x -o OUT",
       {"in.csv:4:1:", "0.5"}},
      {"time repeats", "t,x\n0,1\n1,2\n1,3\n3,4\n", "fit IN --state x -o OUT", {"in.csv:4:1:"}},
      {"episode shorter than the stencil", "t,x\n0,1\n1,2\n2,3\n3,4\n",
       "fit IN --state x --derivative savgol:7:2 -o OUT", {"in.csv:2", "needs at least 7"}},
      {"window larger than the data", "t,x\n0,1\n1,2\n2,3\n3,4\n",
       "fit IN --state x --derivative savgol:99:3 -o OUT", {"needs at least 99"}},
      {"even Savitzky-Golay window", "t,x\n0,1\n1,2\n2,3\n",
       "fit IN --state x --derivative savgol:8:3 -o OUT", {"--derivative", "window = 8", "odd"}},
      {"constant column makes the library singular", "t,x,c\n0,1,5\n1,2,5\n2,4,5\n3,8,5\n4,16,5\n",
       "fit IN --state x --control c --library poly:1 -o OUT", {"rank-deficient", "'1' and 'c'"}},
      {"huge file with one bad row near its end", BigCsvWithBadRowNearTheEnd(),
       "fit IN --state x -o OUT", {"in.csv:199992:8:", "'oops'"}},
      {"negative threshold", "t,x\n0,1\n1,2\n2,3\n", "fit IN --state x --threshold -0.5 -o OUT",
       {"threshold", "-0.5", ">= 0"}},
      {"unknown library", "t,x\n0,1\n1,2\n2,3\n", "fit IN --state x --library fourier:3 -o OUT",
       {"--library 'fourier:3'", "expected poly"}},
      {"term that does not parse", "t,x\n0,1\n1,2\n2,3\n", "fit IN --state x --term 'x*(1' -o OUT",
       {"--term", "cannot parse term 'x*(1'"}},
      {"unknown option", "t,x\n0,1\n1,2\n2,3\n", "fit IN --state x --bogus 3 -o OUT", {"--bogus"}},
      {"model file that is not JSON", "{\"format\": \"sindy-model\",\n oops}",
       "simulate IN.json --x0 1,2 --steps 3 -o OUT", {"in.json:2:", "not a JSON model file"}},
      {"model file of another format", Replace(kGoodModel, "sindy-model", "other"),
       "simulate IN.json --x0 1,2 --steps 3 -o OUT", {"in.json:", "\"format\"", "sindy-model"}},
      {"model file of another version", Replace(kGoodModel, "\"version\": 1", "\"version\": 9"),
       "simulate IN.json --x0 1,2 --steps 3 -o OUT", {"in.json:", "\"version\" is 9"}},
      {"coefficients that do not match the terms",
       Replace(kGoodModel, "[0, 1, 0.05]", "[0, 1]"), "simulate IN.json --x0 1,2 --steps 3 -o OUT",
       {"in.json:", "\"coefficients\"[1] has 2 entries", "one per term (3)"}},
      {"term that does not parse in a model file", Replace(kGoodModel, "\"u\"]", "\"u)\"]"),
       "simulate IN.json --x0 1,2 --steps 3 -o OUT", {"in.json:", "\"terms\"[2]", "cannot parse"}},
      {"wrong number of initial values", "", "simulate MODEL --x0 1,2,3 --steps 3 -o OUT",
       {"--x0", "3 values", "2 states"}},
      {"predict on points without a control column", "x,v\n1,2\n", "predict MODEL IN -o OUT",
       {"in.csv:1:", "'u'"}},
      {"unknown environment", "", "record --env Acrobot-v9 -o OUT", {"Acrobot-v9"}},
      {"unknown effect", "", "record --env pendulum --effect friction=0.1 -o OUT", {"friction"}},
      {"train with a library that does not parse", "",
       "train --env pendulum --agent dyna-sindy --library fourier:3 --out OUT",
       {"--library 'fourier:3'", "expected poly"}},
      {"unwritable output directory", "t,x\n0,1\n1,2\n2,4\n3,8\n",
       "fit IN --state x -o IN/sub/model.json", {"model.json"}},
      // predict, simulate, record: options.
      {"predict into an unwritable directory", "x,v,u\n1,2,0\n", "predict MODEL IN -o IN/sub/out.csv",
       {"out.csv"}},
      {"simulate with a negative step count", "", "simulate MODEL --x0 1,2 --steps -3 -o OUT",
       {"--steps"}},
      {"simulate with an unknown option", "", "simulate MODEL --x0 1,2 --steps 3 --bogus -o OUT",
       {"--bogus"}},
      {"record with an unknown policy", "", "record --env pendulum --policy chaos -o OUT",
       {"--policy", "chaos"}},
      {"record with a negative step count", "", "record --env pendulum --steps -1 -o OUT",
       {"--steps"}},
      // compare: the model against data; --report is a directory.
      {"compare with --horizon 0", kGoodData, "compare MODEL IN --horizon 0 --report OUT",
       {"--horizon 0", ">= 1"}},
      {"compare with a --horizon that is not a number", kGoodData,
       "compare MODEL IN --horizon abc --report OUT", {"--horizon", "abc"}},
      {"compare on data without the model's states", "t,x\n0,1\n0.05,2\n0.1,3\n",
       "compare MODEL IN --report OUT", {"in.csv:1:", "'v'"}},
      {"compare on data without the model's control", "t,x,v\n0,1,0\n0.05,2,0\n0.1,3,0\n",
       "compare MODEL IN --report OUT", {"in.csv:1:", "'u'"}},
      {"compare with an unknown control hold", kGoodData, "compare MODEL IN --hold cubic --report OUT",
       {"--hold 'cubic'", "zoh or linear"}},
      {"compare with a negative --skip", kGoodData, "compare MODEL IN --skip -1 --report OUT",
       {"--skip -1"}},
      {"compare with a model file that is not JSON", "{\"format\": \"sindy-model\",\n oops}",
       "compare IN.json MODEL --report OUT", {"in.json:2:", "not a JSON model file"}},
      {"compare with an unknown option", kGoodData, "compare MODEL IN --bogus --report OUT",
       {"--bogus"}},
      {"compare into an unwritable report directory", kGoodData, "compare MODEL IN --report IN/rep",
       {"rep", "Not a directory"}},
      // validate.
      {"validate an unknown env", "", "validate --env Acrobot-v9 --report OUT", {"--env", "Acrobot-v9"}},
      {"validate with a negative tolerance", "", "validate --env pendulum --tolerance -1 --report OUT",
       {"--tolerance", "-1"}},
      {"validate into an unwritable report directory", "", "validate --env pendulum --report MODEL/rep",
       {"--report", "rep"}},
      {"validate --ablation with a report directory", "", "validate --ablation --report OUT",
       {"--ablation", "--report"}},
      {"validate --ablation with no seeds", "", "validate --ablation --seeds 0 --report OUT",
       {"--seeds 0", ">= 1"}},
      {"validate --seeds without --ablation", "", "validate --env pendulum --seeds 3 --report OUT",
       {"--seeds 3", "--ablation"}},
      // train: every option is checked before the output directory is made.
      {"train an unknown env", "", "train --env Acrobot-v9 --out OUT", {"--env", "Acrobot-v9"}},
      {"train an unknown agent", "", "train --env pendulum --agent ppo --out OUT",
       {"--agent 'ppo'", "dyna-sindy, sac or mbpo"}},
      {"train with a negative step budget", "", "train --env pendulum --steps -5 --out OUT",
       {"total_steps = -5", "--steps"}},
      {"train with a zero-width network", "", "train --env pendulum --hidden 0 --out OUT",
       {"hidden", "--hidden"}},
      {"train with a zero checkpoint interval", "", "train --env pendulum --checkpoint-seconds 0 --out OUT",
       {"--checkpoint-seconds"}},
      {"train into an unwritable directory", "", "train --env pendulum --steps 10 --out MODEL/run",
       {"run"}},
      {"train --resume of a directory that is no run", "", "train --resume OUT", {"--resume", "config.json"}},
      {"train with balance exploration on an env without a pole", "",
       "train --env mountaincar --exploration balance --out OUT",
       {"--exploration", "theta"}},
      {"train with an unknown exploration policy", "",
       "train --env cartpole --exploration wild --out OUT", {"--exploration", "wild"}},
      {"train with a warm-up correlation of 1", "",
       "train --env mountaincar --warmup-correlation 1 --out OUT", {"warmup_correlation", "[0, 1)"}},
      // Column names that the expression grammar would read as something else.
      {"a column named like a number", "t,1e3\n0,1\n1,2\n2,3\n", "fit IN --state 1e3 -o OUT",
       {"--state '1e3'", "not a valid variable name"}},
      {"a column name with a blank", "t,theta dot\n0,1\n1,2\n2,3\n",
       "fit IN --state 'theta dot' -o OUT", {"'theta dot'", "not a valid variable name"}},
      {"a control named like an expression", "t,x,a*b\n0,1,0\n1,2,0\n2,3,0\n",
       "fit IN --state x --control 'a*b' -o OUT", {"--control 'a*b'"}},
      // Text that is not ours, named for what it is.
      {"a NUL byte", std::string("t,x\n0,1\n1,\0" "2\n2,3\n", 16), "fit IN --state x -o OUT",
       {"in.csv:3:3:", "NUL byte"}},
      {"CR-only line ends", "t,x\r0,1\r1,2\r2,3\r", "fit IN --state x -o OUT",
       {"in.csv:1:4:", "CR-only"}},
      {"semicolon separators", "t;x\n0;1\n1;2\n", "fit IN --state x -o OUT",
       {"in.csv:1:2:", "separated by ';'"}},
      {"a quoted header", "\"t\",\"x\"\n0,1\n1,2\n", "fit IN --state x -o OUT", {"in.csv:1:1:", "quoted"}},
      {"an endless device as data", "", "fit /dev/zero --state x -o OUT", {"/dev/zero", "longer than"}},
      // Terms that would exhaust the stack.
      {"a model term nested 20,000 deep",
       R"({"format": "sindy-model", "version": 1, "time": "discrete", "dt": 0.05, "state": ["x"],
 "control": [], "terms": [")" + std::string(20000, '(') + "x" + std::string(20000, ')') +
           R"("], "coefficients": [[1]]})",
       "simulate IN.json --x0 1 --steps 3 -o OUT", {"in.json", "nests more than 256"}},
      {"a --term of 50,000 terms", "t,x\n0,1\n1,2\n2,3\n",
       [] {
         std::string sum = "x";
         for (int k = 1; k < 50000; ++k) sum += "+x";
         return "fit IN --state x --term '" + sum + "' -o OUT";
       }(),
       {"--term", "more than the 65536"}},
      // An output that is one of the inputs, under any spelling.
      {"fit -o onto its data", "t,x\n0,1\n1,2\n2,3\n", "fit IN --state x -o IN", {"-o", "is the input"}},
      {"predict -o onto its points", "t,x,v,u\n0,1,0,0\n", "predict MODEL IN -o IN", {"is the input"}},
      {"simulate -o onto --from", kGoodData, "simulate MODEL --from IN -o IN", {"is the input"}},
      {"simulate -o onto its model", "", "simulate MODEL --x0 1,1 --steps 3 -o MODEL", {"is the input"}},
      // Options that were read as "not given".
      {"simulate --dt 0", "", "simulate MODEL --x0 1,1 --steps 3 --dt 0 -o OUT", {"--dt 0", "> 0"}},
      {"a NaN option value", "", "simulate MODEL --x0 1,1 --t-end nan -o OUT", {"--t-end 'nan'", "finite"}},
      {"an infinite option value", "", "fit IN --state x --threshold=-inf -o OUT", {"--threshold '-inf'"}},
      {"an unknown subcommand", "", "frobnicate IN", {"unknown subcommand 'frobnicate'", "fit, predict"}},
      // Results that would be silently wrong.
      {"a discrete model on data at another interval", "t,x,v,u\n0,1,0,0\n0.1,1,0,0\n0.2,1,0,0\n",
       "compare MODEL IN", {"in.csv", "sampled every 0.1", "steps 0.05"}},
      {"diagnose --term that is not finite on the data",
       "t,x,v,u\n0,-1,0,0\n0.05,-1,0.1,0\n0.1,-1,0.2,0\n0.15,-1,0.1,0\n0.2,-1,0,0\n",
       "diagnose MODEL IN --term 'log(x)'", {"--term 'log(x)'", "finite on the data"}},
  };
  return cases;
}

}  // namespace

BOOST_AUTO_TEST_SUITE(bad_input)

BOOST_AUTO_TEST_CASE(every_bad_input_exits_2_names_the_place_and_writes_nothing) {
  for (const BadCase& c : Cases()) {
    BOOST_TEST_CONTEXT(c.name) {
      RunCase(c, /*output_exists=*/false);
      RunCase(c, /*output_exists=*/true);
    }
  }
}

// CRLF line ends and comments are read as the same file with LF ends: the fitted model (its
// terms, coefficients bit for bit, states, dt and samples) is the same.
BOOST_AUTO_TEST_CASE(crlf_line_ends_and_comments_are_accepted) {
  TempDir dir;
  const std::string lf = "# a comment\nt,x\n0,1\n\n1,2\n2,4\n3,8\n4,16\n5,32\n";
  std::string crlf;
  for (const char c : lf) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  WriteText(dir / "crlf.csv", crlf);
  WriteText(dir / "lf.csv", lf);
  for (const char* name : {"crlf", "lf"}) {
    const auto result = RunSindy("fit " + Quote(dir / (std::string(name) + ".csv")) +
                                     " --state x --library poly:1 -o " +
                                     Quote(dir / (std::string(name) + ".json")),
                                 dir.path());
    BOOST_TEST_REQUIRE(result.exit_code == 0, name << ": " << result.err);
  }
  const nlohmann::json a = nlohmann::json::parse(ReadText(dir / "crlf.json"));
  const nlohmann::json b = nlohmann::json::parse(ReadText(dir / "lf.json"));
  for (const char* key : {"terms", "coefficients", "state", "dt", "time"}) {
    BOOST_TEST(a.at(key) == b.at(key), key << ": " << a.at(key).dump() << " vs " << b.at(key).dump());
  }
  BOOST_TEST(a.at("provenance").at("samples") == b.at("provenance").at("samples"));
  BOOST_TEST(a.at("provenance").at("samples").get<long>() == 6);
}

BOOST_AUTO_TEST_SUITE_END()
