// libFuzzer harness: model files ("notereach.igmm" incremental models, "notereach.gmm" plain
// mixtures) from JSON text, as the CLI reads --model files and the server its snapshots
// (ParseJson, then DecodeModel / DecodeMixture).
//
// Documented failure: std::invalid_argument (json_codec.h, and the engine's documented
// refusals of a model it is then asked to use). Anything else is a crash, and so is a decoded
// model that does not survive EncodeModel → DecodeModel with the same fingerprint.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

#include "notereach/engine/gaussian_mixture.h"
#include "notereach/engine/incremental_gmm.h"
#include "notereach/server/json_codec.h"

namespace {

namespace engine = notereach::engine;
namespace server = notereach::server;

// Keeps each run short: the queries below are O(K·D²) or more.
constexpr int kMaxQueryDim = 64;
constexpr int kMaxQueryComponents = 64;

void UseMixture(const engine::GaussianMixture& gmm) {
  if (gmm.dim() > kMaxQueryDim || gmm.size() > kMaxQueryComponents) return;
  gmm.Validate();
  for (const engine::Gaussian& g : gmm.components) {
    (void)engine::LogDensity(gmm, g.mean);
    (void)engine::Responsibilities(gmm, g.mean);
  }
  if (gmm.dim() >= 2) {
    const engine::Indices first{0};
    (void)engine::Marginal(gmm, first);
    (void)engine::Condition(gmm, first, gmm.components.front().mean.head(1));
  }
}

void UseModel(const engine::IncrementalGmm& model) {
  const engine::IncrementalGmm again = server::DecodeModel(server::ParseJson(server::EncodeModel(model).dump()));
  if (again.Fingerprint() != model.Fingerprint()) std::abort();
  if (model.empty() || model.dim() > kMaxQueryDim || model.num_components() > kMaxQueryComponents) return;
  UseMixture(model.Mixture());
  // A restored model keeps learning: one sample at a component's mean, one far away.
  engine::IncrementalGmm learner = model;
  const engine::Vector x = model.components().front().gaussian.mean;
  learner.Update(x);
  learner.Update(x + engine::Vector::Constant(x.size(), 1e3));
  learner.Refactor();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  nlohmann::json j;
  try {
    j = server::ParseJson(text);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  // An incremental model, as the server restores its snapshots.
  try {
    UseModel(server::DecodeModel(j));
  } catch (const std::invalid_argument&) {
  }
  // Either format as a plain mixture, as `notereach` reads --model files.
  try {
    UseMixture(server::DecodeMixture(j));
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
