#include "notereach/server/json_codec.h"

#include <cmath>
#include <set>
#include <stdexcept>

namespace notereach::server {
namespace {

using nlohmann::json;
[[noreturn]] void Invalid(const std::string& what) { throw std::invalid_argument(what); }

const json& Field(const json& j, const char* name, const std::string& where) {
  if (!j.is_object()) Invalid(where + " must be a JSON object");
  const auto it = j.find(name);
  if (it == j.end()) Invalid(where + " lacks the field '" + name + "'");
  return *it;
}

double Number(const json& j, const std::string& what) {
  if (!j.is_number()) Invalid(what + " must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) Invalid(what + " must be finite");
  return v;
}

std::int64_t Integer(const json& j, const std::string& what) {
  if (!j.is_number_integer()) Invalid(what + " must be an integer");
  return j.get<std::int64_t>();
}

}  // namespace

json ParseJson(std::string_view text, int max_depth) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') {
      if (++depth > max_depth) Invalid("JSON nested deeper than " + std::to_string(max_depth) + " levels");
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  try {
    return json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number like 1e400
    std::string msg = e.what();
    const auto pos = msg.find("parse error");
    Invalid("malformed JSON: " + (pos == std::string::npos ? msg : msg.substr(pos)));
  }
}

json EncodeVector(const engine::Vector& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

json EncodeMatrix(const engine::Matrix& m) {
  json a = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) a.push_back(EncodeVector(m.row(i).transpose()));
  return a;
}

engine::Vector DecodeVector(const json& j, const std::string& what, int n) {
  if (!j.is_array()) Invalid(what + " must be an array of numbers");
  if (n >= 0 && static_cast<int>(j.size()) != n) {
    Invalid(what + " must have " + std::to_string(n) + " entries, has " + std::to_string(j.size()));
  }
  engine::Vector v(static_cast<Eigen::Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) v[static_cast<Eigen::Index>(i)] = Number(j[i], what + "[" + std::to_string(i) + "]");
  return v;
}

engine::Matrix DecodeMatrix(const json& j, const std::string& what, int rows, int cols) {
  if (!j.is_array() || static_cast<int>(j.size()) != rows) {
    Invalid(what + " must be an array of " + std::to_string(rows) + " rows");
  }
  engine::Matrix m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    m.row(i) = DecodeVector(j[static_cast<std::size_t>(i)], what + "[" + std::to_string(i) + "]", cols).transpose();
  }
  return m;
}

json EncodeModel(const engine::IncrementalGmm& model) {
  const engine::IncrementalGmmOptions& o = model.options();
  json j;
  j["format"] = "notereach.igmm";
  j["version"] = 1;
  j["dim"] = model.dim();
  j["num_samples"] = model.num_samples();
  j["options"] = {{"initial_scale", EncodeVector(o.initial_scale)},
                  {"novelty_quantile", o.novelty_quantile},
                  {"min_posterior", o.min_posterior},
                  {"prune_min_age", o.prune_min_age},
                  {"prune_min_support", o.prune_min_support},
                  {"refactor_every", o.refactor_every},
                  {"min_scale", EncodeVector(model.min_scale())}};
  j["fingerprint"] = model.Fingerprint();
  json comps = json::array();
  for (int k = 0; k < model.num_components(); ++k) {
    const engine::ComponentState& c = model.components()[static_cast<std::size_t>(k)];
    comps.push_back({{"weight", model.weight(k)},
                     {"support", c.support},
                     {"created_at", c.created_at},
                     {"updates_since_refactor", c.updates_since_refactor},
                     {"mean", EncodeVector(c.gaussian.mean)},
                     {"covariance", EncodeMatrix(c.gaussian.covariance)},
                     {"precision", EncodeMatrix(c.gaussian.precision)},
                     {"log_det_covariance", c.gaussian.log_det_covariance}});
  }
  j["components"] = std::move(comps);
  return j;
}

engine::IncrementalGmm DecodeModel(const json& j) {
  const json& format = Field(j, "format", "model");
  if (format != "notereach.igmm") Invalid("model: format must be \"notereach.igmm\" (an incremental model)");
  const std::int64_t dim = Integer(Field(j, "dim", "model"), "model.dim");
  if (dim < 1 || dim > 4096) Invalid("model.dim must lie in [1, 4096]");
  const int d = static_cast<int>(dim);
  const json& o = Field(j, "options", "model");
  engine::IncrementalGmmState state;
  state.options.initial_scale = DecodeVector(Field(o, "initial_scale", "model.options"), "options.initial_scale", d);
  state.options.novelty_quantile = Number(Field(o, "novelty_quantile", "model.options"), "options.novelty_quantile");
  state.options.min_posterior = Number(Field(o, "min_posterior", "model.options"), "options.min_posterior");
  state.options.prune_min_age = Integer(Field(o, "prune_min_age", "model.options"), "options.prune_min_age");
  state.options.prune_min_support = Number(Field(o, "prune_min_support", "model.options"), "options.prune_min_support");
  state.options.refactor_every = static_cast<int>(Integer(Field(o, "refactor_every", "model.options"), "options.refactor_every"));
  if (o.contains("min_scale")) state.options.min_scale = DecodeVector(o["min_scale"], "options.min_scale", d);
  state.num_samples = Integer(Field(j, "num_samples", "model"), "model.num_samples");
  const json& comps = Field(j, "components", "model");
  if (!comps.is_array()) Invalid("model.components must be an array");
  for (std::size_t k = 0; k < comps.size(); ++k) {
    const std::string where = "model.components[" + std::to_string(k) + "]";
    const json& c = comps[k];
    engine::ComponentState cs;
    cs.support = Number(Field(c, "support", where), where + ".support");
    cs.created_at = Integer(Field(c, "created_at", where), where + ".created_at");
    cs.updates_since_refactor = static_cast<int>(Integer(Field(c, "updates_since_refactor", where), where + ".updates_since_refactor"));
    cs.gaussian.mean = DecodeVector(Field(c, "mean", where), where + ".mean", d);
    cs.gaussian.covariance = DecodeMatrix(Field(c, "covariance", where), where + ".covariance", d, d);
    cs.gaussian.precision = DecodeMatrix(Field(c, "precision", where), where + ".precision", d, d);
    cs.gaussian.log_det_covariance = Number(Field(c, "log_det_covariance", where), where + ".log_det_covariance");
    state.components.push_back(std::move(cs));
  }
  return engine::IncrementalGmm::FromState(std::move(state));
}

json EncodeMixture(const engine::GaussianMixture& gmm, const engine::Indices& dims) {
  json j;
  j["format"] = "notereach.gmm";
  j["version"] = 1;
  j["dim"] = gmm.dim();
  if (!dims.empty()) j["dims"] = dims;
  json comps = json::array();
  for (std::size_t k = 0; k < gmm.components.size(); ++k) {
    comps.push_back({{"weight", gmm.weights[k]},
                     {"mean", EncodeVector(gmm.components[k].mean)},
                     {"covariance", EncodeMatrix(gmm.components[k].covariance)}});
  }
  j["components"] = std::move(comps);
  return j;
}

engine::GaussianMixture DecodeMixture(const json& j) {
  const json& format = Field(j, "format", "model");
  if (format == "notereach.igmm") return DecodeModel(j).Mixture();
  if (format != "notereach.gmm") Invalid("model: format must be \"notereach.gmm\" or \"notereach.igmm\"");
  const std::int64_t dim = Integer(Field(j, "dim", "model"), "model.dim");
  if (dim < 1 || dim > 4096) Invalid("model.dim must lie in [1, 4096]");
  const int d = static_cast<int>(dim);
  const json& comps = Field(j, "components", "model");
  if (!comps.is_array() || comps.empty()) Invalid("model.components must be a non-empty array");
  engine::GaussianMixture gmm;
  double total = 0;
  for (std::size_t k = 0; k < comps.size(); ++k) {
    const std::string where = "model.components[" + std::to_string(k) + "]";
    const double w = Number(Field(comps[k], "weight", where), where + ".weight");
    if (w < 0) Invalid(where + ".weight must be >= 0");
    total += w;
    gmm.weights.push_back(w);
    try {
      gmm.components.push_back(engine::Gaussian::FromCovariance(
          DecodeVector(Field(comps[k], "mean", where), where + ".mean", d),
          DecodeMatrix(Field(comps[k], "covariance", where), where + ".covariance", d, d)));
    } catch (const std::invalid_argument& e) {
      Invalid(where + ": " + e.what());
    }
  }
  if (!(total > 0)) Invalid("model: weights sum to zero");
  for (double& w : gmm.weights) w /= total;
  return gmm;
}

sim::Layout DecodeLayout(const json& j) {
  if (j.is_string()) return sim::BuiltinLayout(j.get<std::string>());
  if (!j.is_object()) Invalid("layout must be a name or an object");
  // The JSON rules live here (types, known fields, integers); the geometry is sim::ValidateLayout's.
  const bool explicit_keys = j.contains("keys");
  static const std::set<std::string> kKeyForm = {"name", "width_m", "height_m", "keys"};
  static const std::set<std::string> kGridForm = {"name", "columns", "durations", "column_width_m", "row_height_m"};
  const std::set<std::string>& known = explicit_keys ? kKeyForm : kGridForm;
  for (const auto& [field, value] : j.items()) {
    if (!known.count(field)) {
      Invalid("layout." + field.substr(0, 40) + " is not a layout field (" +
           (explicit_keys ? "name, width_m, height_m, keys" : "name, columns, durations, column_width_m, row_height_m") + ")");
    }
  }
  std::string name = "custom";
  if (j.contains("name")) {
    const json& n = j["name"];
    if (!n.is_string() || n.get_ref<const std::string&>().empty()) Invalid("layout.name must be a non-empty string");
    name = n.get<std::string>();
    if (name.size() > 64) Invalid("layout.name must have at most 64 characters");
    for (unsigned char c : name) {
      if (c < 0x20 || c == 0x7f) Invalid("layout.name must not contain control characters");
    }
  }
  auto note_of = [](const json& n, const std::string& what) {
    if (!n.is_string()) Invalid(what + " must be a note name string");
    const std::string s = n.get<std::string>();
    if (!sim::IsValidNote(s)) Invalid(what + ": unknown note '" + s.substr(0, 8) + "' (A..G with optional # or b)");
    return s;
  };
  auto index_of = [](const json& v, const std::string& what) {
    if (!v.is_number_integer() || v.get<std::int64_t>() < 0 || v.get<std::int64_t>() > kMaxLayoutKeys) {
      Invalid(what + " must be a non-negative integer (at most " + std::to_string(kMaxLayoutKeys) + ")");
    }
    return static_cast<int>(v.get<std::int64_t>());
  };
  if (explicit_keys) {
    const json& keys = j["keys"];
    if (!keys.is_array() || keys.empty() || keys.size() > kMaxLayoutKeys) {
      Invalid("layout.keys must be an array of 1.." + std::to_string(kMaxLayoutKeys) + " keys");
    }
    static const std::set<std::string> kKeyFields = {"note", "duration_s", "x0_m", "y0_m", "x1_m", "y1_m", "column", "row"};
    sim::Layout layout;
    layout.name = name;
    layout.width_m = Number(Field(j, "width_m", "layout"), "layout.width_m");
    layout.height_m = Number(Field(j, "height_m", "layout"), "layout.height_m");
    for (std::size_t i = 0; i < keys.size(); ++i) {
      const std::string w = "layout.keys[" + std::to_string(i) + "]";
      if (!keys[i].is_object()) Invalid(w + " must be a JSON object");
      for (const auto& [field, value] : keys[i].items()) {
        if (!kKeyFields.count(field)) {
          Invalid(w + "." + field.substr(0, 40) + " is not a key field (note, duration_s, x0_m, y0_m, x1_m, y1_m, column, row)");
        }
      }
      sim::Key k{sim::Sound{note_of(Field(keys[i], "note", w), w + ".note"),
                            Number(Field(keys[i], "duration_s", w), w + ".duration_s")},
                 Number(Field(keys[i], "x0_m", w), w + ".x0_m"), Number(Field(keys[i], "y0_m", w), w + ".y0_m"),
                 Number(Field(keys[i], "x1_m", w), w + ".x1_m"), Number(Field(keys[i], "y1_m", w), w + ".y1_m"),
                 keys[i].contains("column") ? index_of(keys[i]["column"], w + ".column") : static_cast<int>(i),
                 keys[i].contains("row") ? index_of(keys[i]["row"], w + ".row") : 0};
      layout.keys.push_back(std::move(k));
    }
    sim::ValidateLayout(layout);
    return layout;
  }
  const json& columns = Field(j, "columns", "layout");
  const json& durations = Field(j, "durations", "layout");
  if (!columns.is_array() || !durations.is_array() || columns.empty() || durations.empty() ||
      columns.size() * durations.size() > kMaxLayoutKeys) {
    Invalid("layout.columns and layout.durations must be non-empty arrays with at most " +
         std::to_string(kMaxLayoutKeys) + " keys in all");
  }
  std::vector<std::string> notes;
  for (std::size_t i = 0; i < columns.size(); ++i) notes.push_back(note_of(columns[i], "layout.columns[" + std::to_string(i) + "]"));
  std::vector<double> rows;
  for (std::size_t i = 0; i < durations.size(); ++i) rows.push_back(Number(durations[i], "layout.durations[" + std::to_string(i) + "]"));
  return sim::MakeGrid(name, notes, rows, Number(Field(j, "column_width_m", "layout"), "layout.column_width_m"),
                       Number(Field(j, "row_height_m", "layout"), "layout.row_height_m"));
}

json EncodeLayout(const sim::Layout& layout) {
  json keys = json::array();
  for (const sim::Key& k : layout.keys) {
    keys.push_back({{"note", k.sound.note}, {"duration_s", k.sound.duration_s}, {"x0_m", k.x0_m}, {"y0_m", k.y0_m},
                    {"x1_m", k.x1_m}, {"y1_m", k.y1_m}, {"column", k.column}, {"row", k.row}});
  }
  return {{"name", layout.name}, {"width_m", layout.width_m}, {"height_m", layout.height_m}, {"keys", std::move(keys)}};
}

}  // namespace notereach::server
