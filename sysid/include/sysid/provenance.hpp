#pragma once
// Where a model came from: the "provenance" object of a model file (docs/CLI.md, "Model files"),
// as a typed struct. Every reader of a model's history (the time column, the columns the fit
// derived, the differentiator, the command that made it) goes through this one parser.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace sysid {

/// A column the fit added to the data: NAME = d(SOURCE)/dt by the method DERIVATIVE (`sindy fit
/// --derive NAME=d(SOURCE)`). Readers of the model add it again to new data.
struct DerivedColumn {
  std::string name;
  std::string source;
  std::string derivative;  // a derivative spec (sysid::ParseDerivativeSpec), e.g. "fd"
};

/// The provenance of a fitted model. Every field is optional in a file: a string left empty, a
/// count of -1, an absent optional means "not recorded". Files written by older versions of the
/// tool, or by hand, simply record less.
struct Provenance {
  /// The command line as printed (shell words joined by spaces) and its exact words; argv[0] is
  /// the program and argv[1] the subcommand ("fit", "train").
  std::string command;
  std::vector<std::string> argv;
  /// The data file the model was fitted to, its regression rows and episodes.
  std::string data;
  long samples = -1;
  long episodes = -1;
  /// The library specs and the extra terms (`--library`, `--term`).
  std::vector<std::string> library;
  std::vector<std::string> extra_terms;
  /// Terms removed from the library (`--exclude`).
  std::vector<std::string> excluded_terms;
  /// The fit's method ("stlsq", "best-subset") and its settings.
  std::string method;
  std::optional<double> threshold;
  std::optional<double> alpha;
  std::optional<int> max_terms;
  std::string criterion;  // "bic", "aicc"
  std::optional<bool> normalize_columns;
  std::optional<bool> unbias;
  /// The differentiator of a continuous fit (a derivative spec, "auto" included), or "none" for a
  /// discrete one.
  std::string derivative;
  /// "strong" (dx/dt from `derivative`) or "weak" (`--weak`, sysid/weak.hpp) for continuous fits.
  std::string formulation;
  /// The weak form's test functions: degree p, the radius used [s], the radius requested (0:
  /// automatic), test functions per episode (0: automatic), the response at the corner frequency
  /// and the control hold ("zoh", "linear").
  struct Weak {
    int degree = 0;
    double radius = 0.0;
    double requested_radius = 0.0;
    int per_episode = 0;
    double corner_response = 0.0;
    std::string hold;
  };
  std::optional<Weak> weak;
  std::vector<DerivedColumn> derived_columns;
  /// The data's time column.
  std::string time_column;
  /// For models learned by `sindy train`: the env id and the training seed.
  std::string env;
  std::optional<std::uint64_t> seed;

  /// True when nothing at all is recorded.
  bool empty() const;
  /// The differentiator to use on new data: derivative unless it is empty or "none".
  std::optional<std::string> recorded_derivative() const;
};

/// The provenance object of a model file's metadata (a JSON object text, as
/// SparseModel::metadata_json gives). Lenient by design: a missing or mistyped key is left
/// unrecorded, so that hand-edited and older files still load; a metadata text without a
/// "provenance" object gives an empty Provenance.
Provenance ParseProvenance(std::string_view metadata_json);
/// The JSON object text of `provenance`, with only the recorded fields, in the key names of
/// docs/CLI.md.
std::string ProvenanceJson(const Provenance& provenance);

}  // namespace sysid
