// Diagnosis driver of issue 12's fifth round (not built by CMake): how far a note heard again is
// from the demonstration's perception of it, in ε, eight hearings per context (the note alone,
// after C:1, before C:1, between two C:1, and the whole demonstration again). Build like
// exploration-aims.cc (see its header), then: perception-repeats SEED RUN "GOALS" GOAL_INDEX
#include <cstdio>
#include "notereach/lab/experiments.h"
#include "notereach/lab/instrument.h"
#include "notereach/lab/world.h"
using namespace notereach;
int main(int argc, char** argv) {
  lab::ExperimentOptions o;
  o.seed = std::stoull(argv[1]);
  const int run = std::atoi(argv[2]);
  o.goals = argv[3];
  const int gi = std::atoi(argv[4]);
  lab::SimWorld world(lab::RunWorld(o, run));
  const auto notes = sim::ParseSequence(o.goals);
  const auto demo = world.Listen(notes);
  std::vector<Eigen::VectorXd> goals;
  for (const auto& h : demo) goals.push_back(h.sound);
  const double eps = lab::InstrumentLearner::Epsilon(goals, 0.5);
  const auto& p = notes[gi];
  const std::string ps = p.note + ":" + (p.duration_s == 0.5 ? "0.5" : p.duration_s == 1 ? "1" : "2");
  std::printf("eps %.3f goal %d %s; goal distances/eps:", eps, gi, ps.c_str());
  for (std::size_t h = 0; h < goals.size(); ++h) std::printf(" %.2f", (goals[h] - goals[gi]).norm() / eps);
  std::printf("\n");
  for (std::string seq : {ps, "C:1 " + ps, ps + " C:1", "C:1 " + ps + " C:1", o.goals}) {
    std::printf("  %-28s:", seq.c_str());
    const auto parsed = sim::ParseSequence(seq);
    int idx = seq == o.goals ? gi : (seq.rfind("C:1 ", 0) == 0 ? 1 : 0);
    for (int r = 0; r < 8; ++r) {
      const auto heard = world.Listen(parsed);
      std::printf(" %.2f", (heard[idx].sound - goals[gi]).norm() / eps);
    }
    std::printf("\n");
  }
}
