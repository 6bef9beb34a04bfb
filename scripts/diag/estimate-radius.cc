// Diagnosis driver of issue 12's fifth round (oracle-side, for diagnosis only; not built by CMake):
// estimated vs real precision at sample N under other recognition radii (ε × 1, 1.25, 1.5, 2, and
// "nearest goal within 2ε"), 500 draws per goal. Build like exploration-aims.cc (see its header),
// then: estimate-radius SEED RUNS N "GOALS" [multimodal]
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
  const int at = args.samples;
  const std::vector<double> fs = {1, 1.25, 1.5, 2};
  std::vector<double> err(fs.size() + 1, 0), sgn(fs.size() + 1, 0);
  int cells = 0;
  for (int run = 0; run < runs; ++run) {
    const auto notes = sim::ParseSequence(o.goals);
    const auto run_ptr = diag::DemonstratedRun(o, run, notes, /*real_draws=*/10, /*estimated_draws=*/0);
    lab::TeachingRun& teaching = *run_ptr;
    teaching.Explore(at, lab::ExploreSettings{engine::Strategy::kPrior, 300, 0.05, false}, false, [&](const lab::ExploredSample&) { return true; });
    const auto& L = teaching.instrument();
    const auto& oracle = teaching.world().oracle();
    const auto joint = L.model().Mixture();
    const int G = (int)notes.size();
    std::printf("run %d:", run);
    for (int g = 0; g < G; ++g) {
      std::mt19937_64 rng(run * 31 + g);
      const auto xs = L.SampleGoal(g, 500, rng);
      std::vector<double> est(fs.size() + 1, 0);
      double real = 0;
      for (const auto& x : xs) {
        real += oracle.Produces(x, notes[g]);
        const auto c = engine::Condition(joint, {0, 1}, x, engine::WeightOptions{.mapping = engine::WeightMapping::kPosterior});
        for (std::size_t k = 0; k < c.weights.size(); ++k) {
          if (c.weights[k] < 1e-6) continue;
          const Eigen::VectorXd& m = c.components[k].mean;
          const double d = (m - L.goals()[g]).norm();
          for (std::size_t i = 0; i < fs.size(); ++i) est[i] += c.weights[k] * (d < fs[i] * L.epsilon());
          bool nearest = true;
          for (int h = 0; h < G; ++h) if (h != g && (m - L.goals()[h]).norm() < d) nearest = false;
          est[fs.size()] += c.weights[k] * (nearest && d < 2 * L.epsilon());
        }
      }
      real /= xs.size();
      std::printf("  g%d real %.2f est", g, real);
      for (std::size_t i = 0; i <= fs.size(); ++i) {
        est[i] /= xs.size();
        std::printf(" %.2f", est[i]);
        err[i] += std::abs(est[i] - real);
        sgn[i] += est[i] - real;
      }
      ++cells;
    }
    std::printf("\n");
    std::fflush(stdout);
  }
  std::printf("mean |est-real| at %d:", at);
  for (std::size_t i = 0; i <= fs.size(); ++i) std::printf("  %s %.3f (signed %+.3f)", i < fs.size() ? ("eps*" + std::to_string(fs[i]).substr(0, 4)).c_str() : "voronoi2", err[i] / cells, sgn[i] / cells);
  std::printf("\n");
}
