#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "notereach/engine/gaussian_mixture.h"
#include "notereach/engine/incremental_gmm.h"
#include "notereach/sim/keyboard.h"

namespace notereach::server {

/// Maximum nesting depth accepted in any JSON document (nlohmann's serializer recurses).
inline constexpr int kMaxJsonDepth = 64;

/// Parses JSON text after checking its nesting depth without recursion. Throws
/// std::invalid_argument with a one-line message on malformed or too deeply nested input.
nlohmann::json ParseJson(std::string_view text, int max_depth = kMaxJsonDepth);

/// The incremental model as JSON ("format": "notereach.igmm"): options, sample count and each
/// component's weight, support, age, mean, covariance, precision and log-determinant. Doubles are
/// written in shortest round-trip form, so decoding gives back the identical model.
nlohmann::json EncodeModel(const engine::IncrementalGmm& model);
/// Inverse of EncodeModel. Throws std::invalid_argument naming the offending field.
engine::IncrementalGmm DecodeModel(const nlohmann::json& j);

/// A plain mixture as JSON ("format": "notereach.gmm": weights, means, covariances, and the
/// dimension labels `dims` it is defined over).
nlohmann::json EncodeMixture(const engine::GaussianMixture& gmm, const engine::Indices& dims = {});
/// Accepts "notereach.gmm" or "notereach.igmm" (whose mixture it returns). Precisions are
/// recomputed from the covariances. Throws std::invalid_argument naming the offending field.
engine::GaussianMixture DecodeMixture(const nlohmann::json& j);

nlohmann::json EncodeVector(const engine::Vector& v);
nlohmann::json EncodeMatrix(const engine::Matrix& m);
/// Throws std::invalid_argument (naming `what`) unless j is an array of finite numbers of size n
/// (any size if n < 0).
engine::Vector DecodeVector(const nlohmann::json& j, const std::string& what, int n = -1);
engine::Matrix DecodeMatrix(const nlohmann::json& j, const std::string& what, int rows, int cols);

/// A keyboard layout from JSON: a built-in name ("unimodal", "multimodal"); a grid
/// {"name", "columns": ["A",..], "durations": [0.5,..], "column_width_m", "row_height_m"}; or
/// explicit keys {"name", "width_m", "height_m", "keys": [{"note", "duration_s", "x0_m", "y0_m",
/// "x1_m", "y1_m"}, ..]}. Throws std::invalid_argument naming the problem (unknown notes,
/// overlaps, sizes, at most kMaxLayoutKeys keys).
inline constexpr int kMaxLayoutKeys = 512;
sim::Layout DecodeLayout(const nlohmann::json& j);
/// The explicit-keys form, which DecodeLayout reads back.
nlohmann::json EncodeLayout(const sim::Layout& layout);

}  // namespace notereach::server
