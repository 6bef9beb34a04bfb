// Diagnosis driver of issue 12's sixth round (not built by CMake): how often a note's BoF toggles
// (some pooled component differs by > 0.5) between a hearing of it between two other notes and
// (a) another such hearing, (b) a hearing where it ends the recording, (c) one where it starts it;
// 7 notes × {0.5, 1} s × 4 hearings per world, for each of the four perception settings
// (event frames inside / centred × held / max pooling). Build like exploration-aims.cc (see its
// header), then: perception-contexts SEED... (the README's figures: 7 8 9 10)
#include <cstdio>
#include <cstdlib>
#include "notereach/lab/world.h"
using namespace notereach;
static Eigen::VectorXd Bof(const lab::HeardEvent& h) { return h.sound.head(h.sound.size() - 1); }
int main(int argc, char** argv) {
  for (int mode = 0; mode < 4; ++mode) {
    const bool inside = mode & 1, held = mode & 2;
    int toggled[3] = {0, 0, 0}, n = 0;
    for (int a = 1; a < argc; ++a) {
      lab::WorldOptions w;
      w.seed = std::strtoull(argv[a], nullptr, 10);
      w.perception.frames_inside = inside;
      w.bof.pooling = held ? lab::Pooling::kHeld : lab::Pooling::kMax;
      lab::SimWorld world(w);
      const char* notes[] = {"C", "D", "E", "F", "G", "A", "B"};
      for (int i = 0; i < 7; ++i) {
        for (double duration : {0.5, 1.0}) {
          const sim::Sound x{notes[i], duration}, other{notes[(i + 3) % 7], 1.0};
          for (int r = 0; r < 4; ++r) {
            const auto last = world.Listen({other, x});
            const auto middle = world.Listen({other, x, other});
            const auto again = world.Listen({other, x, other});
            const auto first = world.Listen({x, other});
            const Eigen::VectorXd q[3] = {Bof(again[1]), Bof(last[1]), Bof(first[0])};
            for (int k = 0; k < 3; ++k) toggled[k] += (q[k] - Bof(middle[1])).cwiseAbs().maxCoeff() > 0.5;
            ++n;
          }
        }
      }
    }
    std::printf("frames %-7s pooling %-4s: toggled of %d: again %d, ending the recording %d, starting it %d (all %.1f %%)\n",
                inside ? "inside" : "centred", held ? "held" : "max", n, toggled[0], toggled[1], toggled[2],
                100.0 * (toggled[0] + toggled[1] + toggled[2]) / (3 * n));
  }
}
