#pragma once

#include <memory>
#include <string>

#include "notereach/lab/world.h"

namespace notereach::server::app {

/// The bag-of-features model of a world (lab::LearnWorldBof), learnt once per (layout, timbre,
/// seed) and shared by the sessions that need it; `layout_key` names the layout (a built-in name
/// or a custom layout's JSON). Sessions that ask at once wait for one computation.
std::shared_ptr<const lab::BagOfFeatures> SharedBof(const lab::WorldOptions& o, const std::string& layout_key);

}  // namespace notereach::server::app
