// sindy predict MODEL.json POINTS.csv [-o OUT.csv]: the model's right-hand side at each row.
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "sysid/model.hpp"

namespace app {

namespace {

struct PredictArgs {
  std::string model;
  std::string points;
  std::string output;
  bool json = false;
};

void RunPredict(const PredictArgs& args) {
  RefuseOutputOverInputs(args.output, {args.model, args.points}, "-o");
  const sysid::SparseModel model = sysid::SparseModel::Load(args.model);
  const sysid::Table table = sysid::ReadCsv(args.points);
  std::vector<int> state_columns;
  std::vector<int> control_columns;
  for (const std::string& name : model.state_names()) {
    state_columns.push_back(table.RequireColumn(name, "a state of " + args.model));
  }
  for (const std::string& name : model.control_names()) {
    control_columns.push_back(table.RequireColumn(name, "a control of " + args.model));
  }
  const long rows = table.num_rows();
  Eigen::MatrixXd out(rows, model.state_dim());
  Eigen::VectorXd x(model.state_dim());
  Eigen::VectorXd u(model.control_dim());
  Eigen::VectorXd f(model.state_dim());
  for (long r = 0; r < rows; ++r) {
    for (int k = 0; k < model.state_dim(); ++k) {
      x[k] = table.values(r, state_columns[k]);
      if (std::isnan(x[k])) table.ThrowAtCell(r, state_columns[k], "empty state value");
    }
    for (int k = 0; k < model.control_dim(); ++k) {
      u[k] = table.values(r, control_columns[k]);
      if (std::isnan(u[k])) table.ThrowAtCell(r, control_columns[k], "empty control value");
    }
    model.Evaluate(x.data(), u.data(), f.data());
    if (!f.allFinite()) {
      table.ThrowAtCell(r, state_columns[0],
                        "the model's right-hand side is not finite at this point");
    }
    out.row(r) = f.transpose();
  }
  if (args.json) {
    nlohmann::json doc = {{"columns", model.state_names()},
                          {"time", sysid::ToString(model.time())}};
    nlohmann::json data = nlohmann::json::array();
    for (long r = 0; r < rows; ++r) {
      data.push_back(nlohmann::json::array());
      for (int k = 0; k < model.state_dim(); ++k) data.back().push_back(out(r, k));
    }
    doc["rows"] = data;
    std::cout << doc.dump() << '\n';
    if (!args.output.empty()) WriteOutput(args.output, sysid::FormatCsv(model.state_names(), out));
    return;
  }
  WriteOutput(args.output, sysid::FormatCsv(model.state_names(), out));
}

}  // namespace

void AddPredictCommand(CLI::App& app);
namespace {
const CommandRegistration kRegistration{20, &AddPredictCommand};
}  // namespace

void AddPredictCommand(CLI::App& app) {
  auto args = std::make_shared<PredictArgs>();
  CLI::App* cmd = app.add_subcommand(
      "predict", "Evaluate the model at each row: dx/dt (continuous) or the next state (discrete)");
  cmd->add_option("MODEL", args->model, "Model file (JSON) from sindy fit")->required()->check(CLI::ExistingFile);
  cmd->add_option("POINTS", args->points, "CSV with the model's state and control columns")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", args->output, "Write the CSV here (default: stdout)");
  cmd->add_flag("--json", args->json, "Print one JSON object with the predictions");
  cmd->callback([args] { RunPredict(*args); });
}

}  // namespace app
