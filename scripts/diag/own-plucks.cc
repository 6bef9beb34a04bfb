// Diagnosis driver of issue 12's fifth round (oracle-side, for diagnosis only; not built by CMake):
// per run and goal, how many of the robot's own plucks of the goal's note (the oracle's truth)
// it heard within ε of the goal, and the estimated − real precision after SAMPLES samples.
// Build like exploration-aims.cc (see its header), then: own-plucks SEED RUNS SAMPLES "GOALS" [multimodal]
#include <cstdio>
#include <cstdlib>
#include "notereach/engine/active_learning.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/teaching_run.h"
#include "diag_args.h"
using namespace notereach;
int main(int argc, char** argv) {
  const diag::Args args = diag::ParseArgs(argc, argv);
  const lab::ExperimentOptions& o = args.experiment;
  const int runs = args.runs;
  const int samples = args.samples;
  const auto notes = sim::ParseSequence(o.goals);
  const int G = (int)notes.size();
  std::vector<int> within(G, 0), total(G, 0);
  double gap_sum = 0, gap_n = 0, low_gap = 0, low_n = 0, high_gap = 0, high_n = 0;
  for (int run = 0; run < runs; ++run) {
    const auto run_ptr = diag::DemonstratedRun(o, run, notes);
    lab::TeachingRun& teaching = *run_ptr;
    std::vector<int> w(G, 0), n(G, 0);
    std::vector<double> real, est;
    teaching.Explore(samples, lab::ExploreSettings{engine::Strategy::kPrior, 300, 0.05, false}, false, [&](const lab::ExploredSample& s) {
      const auto& L = teaching.instrument();
      for (int g = 0; g < G; ++g) {
        if (s.step.truth.note == notes[g].note && s.step.truth.duration_s == notes[g].duration_s) {
          ++n[g];
          w[g] += (s.step.sound - L.goals()[g]).norm() < L.epsilon();
        }
      }
      if (s.step.sample == samples) { real = s.real; est = s.estimated; }
      return true;
    });
    std::printf("run %d:", run);
    for (int g = 0; g < G; ++g) {
      within[g] += w[g]; total[g] += n[g];
      const double share = n[g] ? double(w[g]) / n[g] : -1;
      const double gap = est.size() > (size_t)g ? est[g] - real[g] : 0;
      std::printf("  g%d plucks %d within %.2f est-real %+.2f", g, n[g], share, gap);
      if (n[g] >= 3) { (share < 0.5 ? low_gap : high_gap) += std::abs(gap); (share < 0.5 ? low_n : high_n) += 1; }
      gap_sum += std::abs(gap); gap_n += 1;
    }
    std::printf("\n");
    std::fflush(stdout);
  }
  std::printf("share of own plucks of a goal's note within eps of the goal:");
  int W = 0, T = 0;
  for (int g = 0; g < G; ++g) { std::printf(" g%d %d/%d", g, within[g], total[g]); W += within[g]; T += total[g]; }
  std::printf("  all %.2f\n|est-real| at %d: %.3f overall; %.3f where under half the plucks were within eps (%d goal-runs), %.3f elsewhere (%d)\n",
              double(W) / T, samples, gap_sum / gap_n, low_n ? low_gap / low_n : 0, (int)low_n, high_n ? high_gap / high_n : 0, (int)high_n);
}
