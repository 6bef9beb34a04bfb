// Diagnosis driver of issue 12's sixth round (oracle-side, for diagnosis only; not built by CMake):
// at sample N of each run, for each goal, the components whose mean sound lies within 2 ε of it:
// support, distance of the mean sound in ε, the goal's squared Mahalanobis distance under the
// component's S marginal (against χ²_|S|(0.95)), whether the component's mean position lies on a
// key of the goal's note (oracle), and the goal's real / estimated precision.
// Build like exploration-aims.cc (see its header), then: goal-components SEED RUNS N "GOALS" [multimodal]
#include <cstdio>
#include "notereach/engine/active_learning.h"
#include "notereach/engine/special_functions.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/teaching_run.h"
#include "diag_args.h"
using namespace notereach;
int main(int argc, char** argv) {
  const diag::Args args = diag::ParseArgs(argc, argv);
  const lab::ExperimentOptions& o = args.experiment;
  const auto notes = sim::ParseSequence(o.goals);
  const int G = (int)notes.size();
  for (int run = 0; run < args.runs; ++run) {
    const auto run_ptr = diag::DemonstratedRun(o, run, notes);
    lab::TeachingRun& teaching = *run_ptr;
    std::vector<double> real, est;
    teaching.Explore(args.samples, lab::ExploreSettings{engine::Strategy::kPrior, 300, 0.05, false}, false,
                     [&](const lab::ExploredSample& s) {
                       if (s.step.sample == args.samples) { real = s.real; est = s.estimated; }
                       return true;
                     });
    const auto& L = teaching.instrument();
    const int D = L.model().dim();
    const int S = D - 2;
    engine::Indices s_dims;
    for (int i = 2; i < D; ++i) s_dims.push_back(i);
    const double chi2 = engine::ChiSquareQuantile(0.95, S);
    const sim::Oracle& oracle = teaching.world().oracle();
    for (int g = 0; g < G; ++g) {
      std::printf("run %d goal %d (%s) real %.2f est %.2f eps %.3f\n", run, g, (notes[g].note + ":" + std::to_string(notes[g].duration_s).substr(0,3)).c_str(), real[g], est[g], L.epsilon());
      for (const auto& c : L.model().components()) {
        const Eigen::VectorXd mu_s = c.gaussian.mean(s_dims);
        const double d = (mu_s - L.goals()[g]).norm() / L.epsilon();
        if (d > 2) continue;
        const Eigen::MatrixXd cov = c.gaussian.covariance(s_dims, s_dims);
        const Eigen::VectorXd e = L.goals()[g] - mu_s;
        const double m2 = e.dot(cov.ldlt().solve(e));
        const double spread = std::sqrt(cov.trace()) / L.epsilon();
        const bool right = oracle.Produces(c.gaussian.mean.head(2), notes[g]);
        std::printf("   sup %6.1f  d %.2f eps  m2 %9.1f (chi2 %.1f)  sqrt(trS) %.2f eps  %s\n", c.support, d, m2, chi2, spread,
                    right ? "RIGHT" : "other");
      }
    }
    std::fflush(stdout);
  }
}
