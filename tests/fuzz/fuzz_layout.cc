// libFuzzer harness: a keyboard layout from JSON text, as `POST /api/v1/sessions` and the CLI's
// --layout read it (ParseJson, then DecodeLayout).
//
// Documented failure: std::invalid_argument (json_codec.h: malformed or too deep JSON; a layout
// naming its problem). Anything else is a crash, and so is a decoded layout that breaks what
// DecodeLayout promises: it passes sim::ValidateLayout, has 1..kMaxLayoutKeys keys, and
// EncodeLayout gives it back unchanged.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

#include "notereach/server/json_codec.h"
#include "notereach/sim/keyboard.h"

namespace {

using notereach::server::DecodeLayout;
using notereach::server::EncodeLayout;

bool SameLayout(const notereach::sim::Layout& a, const notereach::sim::Layout& b) {
  if (a.name != b.name || a.width_m != b.width_m || a.height_m != b.height_m || a.keys.size() != b.keys.size()) {
    return false;
  }
  for (std::size_t i = 0; i < a.keys.size(); ++i) {
    const auto &p = a.keys[i], &q = b.keys[i];
    if (!(p.sound == q.sound) || p.x0_m != q.x0_m || p.y0_m != q.y0_m || p.x1_m != q.x1_m || p.y1_m != q.y1_m ||
        p.column != q.column || p.row != q.row) {
      return false;
    }
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  notereach::sim::Layout layout;
  try {
    layout = DecodeLayout(notereach::server::ParseJson(text));
  } catch (const std::invalid_argument&) {
    return 0;  // refused, as documented
  }
  if (layout.keys.empty() || layout.keys.size() > static_cast<std::size_t>(notereach::server::kMaxLayoutKeys)) {
    std::abort();
  }
  notereach::sim::ValidateLayout(layout);  // throws (→ crash) if DecodeLayout let a bad one through
  const notereach::sim::Layout again = DecodeLayout(notereach::server::ParseJson(EncodeLayout(layout).dump()));
  if (!SameLayout(layout, again)) std::abort();
  // The oracle answers for every key centre and the corners without failing.
  const notereach::sim::Oracle oracle(layout);
  for (const auto& k : layout.keys) {
    (void)oracle.KeyAt(k.center_K());
    (void)oracle.KeysFor(k.sound);
  }
  (void)oracle.KeyAt({layout.width_m, layout.height_m});
  (void)oracle.DistinctSounds();
  return 0;
}
