#include "sysid/provenance.hpp"

#include <nlohmann/json.hpp>

namespace sysid {

namespace {

using nlohmann::json;

void ReadString(const json& object, const char* key, std::string& out) {
  if (object.contains(key) && object[key].is_string()) out = object[key].get<std::string>();
}

void ReadStrings(const json& object, const char* key, std::vector<std::string>& out) {
  if (!object.contains(key) || !object[key].is_array()) return;
  std::vector<std::string> words;
  for (const json& word : object[key]) {
    if (!word.is_string()) return;  // one mistyped word: the list is not recorded
    words.push_back(word.get<std::string>());
  }
  out = std::move(words);
}

template <typename T>
void ReadNumber(const json& object, const char* key, std::optional<T>& out) {
  if (!object.contains(key)) return;
  const json& value = object[key];
  if constexpr (std::is_same_v<T, bool>) {
    if (value.is_boolean()) out = value.get<bool>();
  } else if constexpr (std::is_integral_v<T>) {
    if (value.is_number_integer()) out = value.get<T>();
  } else {
    if (value.is_number()) out = value.get<T>();
  }
}

}  // namespace

bool Provenance::empty() const {
  return command.empty() && argv.empty() && data.empty() && samples < 0 && episodes < 0 &&
         library.empty() && extra_terms.empty() && method.empty() && !threshold && !alpha &&
         !max_terms && criterion.empty() && !normalize_columns && !unbias && derivative.empty() &&
         formulation.empty() && !weak &&
         derived_columns.empty() && time_column.empty() && env.empty() && !seed;
}

std::optional<std::string> Provenance::recorded_derivative() const {
  if (derivative.empty() || derivative == "none") return std::nullopt;
  return derivative;
}

Provenance ParseProvenance(std::string_view metadata_json) {
  Provenance p;
  const json meta = json::parse(metadata_json.begin(), metadata_json.end(), nullptr, false);
  if (meta.is_discarded() || !meta.is_object() || !meta.contains("provenance")) return p;
  const json& o = meta["provenance"];
  if (!o.is_object()) return p;
  ReadString(o, "command", p.command);
  ReadStrings(o, "argv", p.argv);
  ReadString(o, "data", p.data);
  std::optional<long> count;
  ReadNumber(o, "samples", count);
  if (count) p.samples = *count;
  count.reset();
  ReadNumber(o, "episodes", count);
  if (count) p.episodes = *count;
  ReadStrings(o, "library", p.library);
  ReadStrings(o, "extra_terms", p.extra_terms);
  ReadStrings(o, "excluded_terms", p.excluded_terms);
  ReadString(o, "method", p.method);
  ReadNumber(o, "threshold", p.threshold);
  ReadNumber(o, "alpha", p.alpha);
  ReadNumber(o, "max_terms", p.max_terms);
  ReadString(o, "criterion", p.criterion);
  ReadNumber(o, "normalize_columns", p.normalize_columns);
  ReadNumber(o, "unbias", p.unbias);
  ReadString(o, "derivative", p.derivative);
  ReadString(o, "formulation", p.formulation);
  if (o.contains("weak") && o["weak"].is_object()) {
    const json& w = o["weak"];
    Provenance::Weak weak;
    std::optional<int> integer;
    std::optional<double> number;
    ReadNumber(w, "degree", integer);
    weak.degree = integer.value_or(0);
    integer.reset();
    ReadNumber(w, "per_episode", integer);
    weak.per_episode = integer.value_or(0);
    ReadNumber(w, "radius", number);
    weak.radius = number.value_or(0.0);
    number.reset();
    ReadNumber(w, "requested_radius", number);
    weak.requested_radius = number.value_or(0.0);
    number.reset();
    ReadNumber(w, "corner_response", number);
    weak.corner_response = number.value_or(0.0);
    ReadString(w, "hold", weak.hold);
    p.weak = weak;
  }
  if (o.contains("derived_columns") && o["derived_columns"].is_array()) {
    for (const json& d : o["derived_columns"]) {
      if (!d.is_object()) continue;
      DerivedColumn column;
      ReadString(d, "name", column.name);
      ReadString(d, "source", column.source);
      ReadString(d, "derivative", column.derivative);
      // A derivation without all three parts cannot be repeated on new data.
      if (!column.name.empty() && !column.source.empty() && !column.derivative.empty()) {
        p.derived_columns.push_back(std::move(column));
      }
    }
  }
  ReadString(o, "time_column", p.time_column);
  ReadString(o, "env", p.env);
  ReadNumber(o, "seed", p.seed);
  return p;
}

std::string ProvenanceJson(const Provenance& p) {
  json o = json::object();
  if (!p.command.empty()) o["command"] = p.command;
  if (!p.argv.empty()) o["argv"] = p.argv;
  if (!p.data.empty()) o["data"] = p.data;
  if (p.samples >= 0) o["samples"] = p.samples;
  if (p.episodes >= 0) o["episodes"] = p.episodes;
  if (!p.library.empty()) o["library"] = p.library;
  if (!p.extra_terms.empty() || !p.library.empty()) o["extra_terms"] = p.extra_terms;
  if (!p.excluded_terms.empty()) o["excluded_terms"] = p.excluded_terms;
  if (p.threshold) o["threshold"] = *p.threshold;
  if (!p.method.empty()) o["method"] = p.method;
  if (p.max_terms) o["max_terms"] = *p.max_terms;
  if (!p.criterion.empty()) o["criterion"] = p.criterion;
  if (p.alpha) o["alpha"] = *p.alpha;
  if (p.normalize_columns) o["normalize_columns"] = *p.normalize_columns;
  if (p.unbias) o["unbias"] = *p.unbias;
  if (!p.derivative.empty()) o["derivative"] = p.derivative;
  if (!p.formulation.empty()) o["formulation"] = p.formulation;
  if (p.weak) {
    o["weak"] = {{"degree", p.weak->degree},
                 {"radius", p.weak->radius},
                 {"requested_radius", p.weak->requested_radius},
                 {"per_episode", p.weak->per_episode},
                 {"corner_response", p.weak->corner_response},
                 {"hold", p.weak->hold}};
  }
  if (!p.derived_columns.empty() || !p.library.empty()) {
    json derived = json::array();
    for (const DerivedColumn& d : p.derived_columns) {
      derived.push_back({{"name", d.name}, {"source", d.source}, {"derivative", d.derivative}});
    }
    o["derived_columns"] = derived;
  }
  if (!p.time_column.empty()) o["time_column"] = p.time_column;
  if (!p.env.empty()) o["env"] = p.env;
  if (p.seed) o["seed"] = *p.seed;
  return o.dump();
}

}  // namespace sysid
