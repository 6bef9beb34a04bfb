#include "notereach/lab/bag_of_features.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "notereach/engine/statistics.h"
#include "notereach/lab/sound_separation.h"
#include "notereach/lab/world.h"
#include "notereach/sim/event_clock.h"

namespace notereach::lab {
namespace {

TEST(BagOfFeatures, PoolingIsTheMaxOfPerFramePosteriorsOrOfWhatTwoConsecutiveFramesHold) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0, 0.2);
  std::vector<Eigen::MatrixXd> events;
  for (int e = 0; e < 20; ++e) {
    Eigen::MatrixXd m(3, 30);
    for (int c = 0; c < 30; ++c) m.col(c) = Eigen::Vector3d(e % 2 ? 5 : -5, n(rng), n(rng)) + Eigen::Vector3d(n(rng), 0, 0);
    events.push_back(m);
  }
  for (Pooling pooling : {Pooling::kMax, Pooling::kHeld}) {
    const BagOfFeatures bof = BagOfFeatures::Learn(events, {.scale_factor = 0.5, .pooling = pooling});
    EXPECT_EQ(bof.pooling(), pooling);
    EXPECT_GE(bof.size(), 2);
    // One frame of the other cluster in the middle of event 3: a blip of one frame.
    Eigen::MatrixXd blip = events[3];
    blip.col(15) = events[4].col(15);
    for (const Eigen::MatrixXd* m : {&events[3], &blip}) {
      const Eigen::VectorXd pooled = bof.Pool(*m);
      Eigen::VectorXd expect = Eigen::VectorXd::Zero(bof.size());
      std::vector<double> previous;
      for (Eigen::Index c = 0; c < m->cols(); ++c) {
        const std::vector<double> r = engine::Responsibilities(bof.mixture(), m->col(c));
        for (int k = 0; k < bof.size(); ++k) {
          const auto ku = static_cast<std::size_t>(k);
          if (pooling == Pooling::kMax) expect[k] = std::max(expect[k], r[ku]);
          else if (c > 0) expect[k] = std::max(expect[k], std::min(r[ku], previous[ku]));
        }
        previous = r;
      }
      EXPECT_LT((pooled - expect).norm(), 1e-12);
      EXPECT_TRUE((pooled.array() >= 0).all() && (pooled.array() <= 1).all());
    }
    // Max-pooling counts the blip's component fully; held pooling ignores a single frame.
    const Eigen::VectorXd change = bof.Pool(blip) - bof.Pool(events[3]);
    if (pooling == Pooling::kMax) EXPECT_GT(change.cwiseMax(0.0).sum(), 0.9);
    else EXPECT_LT(change.cwiseAbs().maxCoeff(), 1e-6);
    // One frame is pooled as itself.
    const std::vector<double> r = engine::Responsibilities(bof.mixture(), events[3].col(0));
    EXPECT_LT((bof.Pool(events[3].leftCols(1)) - Eigen::Map<const Eigen::VectorXd>(r.data(), bof.size())).norm(), 1e-12);
    EXPECT_EQ(bof.Pool(Eigen::MatrixXd(3, 0)), Eigen::VectorXd::Zero(bof.size()));
    EXPECT_THROW(bof.Pool(Eigen::MatrixXd::Zero(4, 2)), std::invalid_argument);
  }
  EXPECT_THROW(BagOfFeatures::Learn({}), std::invalid_argument);
}

// Issue 12, sixth round: a note heard again, alone or where another note came before or after it,
// sounds like itself. The BoF part of a note's sound vector, heard between two other notes, is
// compared with another such hearing, with the note ending the audio and with the note starting it;
// a comparison "toggles" if some pooled component differs by more than 0.5 (one component more or
// less). Frames inside the event and held pooling (the defaults) toggle less than half as often as
// frames from their centre on and plain max-pooling.
TEST(BagOfFeatures, ANoteHeardAgainOrInAnotherPlaceSoundsLikeItself) {
  auto toggles = [](bool inside, Pooling pooling) {
    int count = 0;
    for (std::uint64_t seed : {3u, 4u}) {
      WorldOptions w;
      w.seed = seed;
      w.perception.frames_inside = inside;
      w.bof.pooling = pooling;
      SimWorld world(w);
      auto bof_of = [](const HeardEvent& h) { return Eigen::VectorXd(h.sound.head(h.sound.size() - 1)); };
      const char* notes[] = {"C", "D", "E", "F", "G", "A", "B"};
      for (int i = 0; i < 7; ++i) {
        for (double duration : {0.5, 1.0}) {
          const sim::Sound x{notes[i], duration}, other{notes[(i + 3) % 7], 1.0};
          for (int r = 0; r < 2; ++r) {
            const Eigen::VectorXd middle = bof_of(world.Listen({other, x, other})[1]);
            for (const Eigen::VectorXd& v : {bof_of(world.Listen({other, x, other})[1]), bof_of(world.Listen({other, x})[1]),
                                             bof_of(world.Listen({x, other})[0])}) {
              count += (v - middle).cwiseAbs().maxCoeff() > 0.5;
            }
          }
        }
      }
    }
    return count;
  };
  const int now = toggles(true, Pooling::kHeld);
  const int before = toggles(false, Pooling::kMax);
  std::cout << "[ figures  ] toggled comparisons of 168: inside + held " << now << ", centred + max " << before << "\n";
  EXPECT_LT(2 * now, before);
}

// Issue 3 acceptance: S = [BoF, IOI] of fresh events (not used to learn the BoF model) tells the
// 21 sounds apart by nearest centroid (centroids from another 300 events).
TEST(SoundSeparation, NearestCentroidSeparatesEverySoundForEachTimbre) {
  const sim::Layout layout = sim::Unimodal();
  for (sim::Timbre timbre : {sim::Timbre::kGuitar, sim::Timbre::kBanjo}) {
    const BagOfFeatures bof = LearnBagOfFeatures(layout, timbre, 200, 1);
    const LabelledSounds train = HearRandomEvents(bof, layout, timbre, 300, 11);
    const LabelledSounds test = HearRandomEvents(bof, layout, timbre, 300, 12);
    const SeparationReport r = NearestCentroid(train, test);
    std::vector<double> abs_err;
    for (double e : test.ioi_error_s) abs_err.push_back(std::fabs(e));
    const double median_ioi_ms = 1e3 * engine::Median(abs_err);
    std::cout << sim::TimbreName(timbre) << ": " << bof.size() << " BoF components, accuracy " << r.accuracy
              << ", median |IOI error| " << median_ioi_ms << " ms\nconfusion (rows true, cols predicted; "
              << "labels in order):\n" << r.confusion << "\n";
    RecordProperty(sim::TimbreName(timbre) + "_components", bof.size());
    RecordProperty(sim::TimbreName(timbre) + "_accuracy", std::to_string(r.accuracy));
    EXPECT_GE(r.accuracy, 0.90) << sim::TimbreName(timbre);
    EXPECT_LT(median_ioi_ms, 15.0);
  }
}

TEST(SoundSeparation, BothTimbresMixed) {
  // One BoF model over both timbres; the label is the sound only. Reported; must stay well above
  // chance (1/21).
  const sim::Layout layout = sim::Unimodal();
  std::vector<Eigen::MatrixXd> frames;
  for (sim::Timbre timbre : {sim::Timbre::kGuitar, sim::Timbre::kBanjo}) {
    std::mt19937_64 rng(timbre == sim::Timbre::kGuitar ? 1 : 2);
    const sim::Rendering audio = sim::RenderSequence(RandomSequence(layout, 150, rng), timbre, rng);
    for (const sim::PerceivedEvent& e : sim::Perceive(audio.samples, audio.sample_rate_hz)) frames.push_back(e.mfcc);
  }
  const BagOfFeatures bof = BagOfFeatures::Learn(frames);
  LabelledSounds train = HearRandomEvents(bof, layout, sim::Timbre::kGuitar, 150, 21);
  LabelledSounds test = HearRandomEvents(bof, layout, sim::Timbre::kGuitar, 150, 22);
  const LabelledSounds train_b = HearRandomEvents(bof, layout, sim::Timbre::kBanjo, 150, 23);
  const LabelledSounds test_b = HearRandomEvents(bof, layout, sim::Timbre::kBanjo, 150, 24);
  train.vectors.insert(train.vectors.end(), train_b.vectors.begin(), train_b.vectors.end());
  train.labels.insert(train.labels.end(), train_b.labels.begin(), train_b.labels.end());
  test.vectors.insert(test.vectors.end(), test_b.vectors.begin(), test_b.vectors.end());
  test.labels.insert(test.labels.end(), test_b.labels.begin(), test_b.labels.end());
  const SeparationReport r = NearestCentroid(train, test);
  std::cout << "both timbres: " << bof.size() << " components, accuracy " << r.accuracy << "\n";
  RecordProperty("mixed_accuracy", std::to_string(r.accuracy));
  EXPECT_GT(r.accuracy, 0.5);
}

TEST(SoundSeparation, MultimodalHalvesAreIndistinguishable) {
  // Events played through the event clock from keys in either half; classes include the half.
  const sim::Layout layout = sim::Multimodal();
  const BagOfFeatures bof = LearnBagOfFeatures(layout, sim::Timbre::kGuitar, 150, 3);
  auto play = [&](std::uint64_t seed, std::vector<Eigen::VectorXd>* s, std::vector<int>* key) {
    std::mt19937_64 rng(seed);
    sim::EventClock clock(sim::Oracle(layout), sim::ClockMode::kSimulated);
    std::uniform_int_distribution<int> pick(0, static_cast<int>(layout.keys.size()) - 1);
    std::vector<sim::Sound> sounds;
    for (int i = 0; i < 301; ++i) {
      const int k = pick(rng);
      const sim::Event& e = clock.Begin(layout.keys[static_cast<std::size_t>(k)].center_K());
      sounds.push_back(e.sound);
      key->push_back(*e.key);
      clock.WaitUntilEnd();
    }
    const sim::Rendering audio = sim::RenderSequence(sounds, sim::Timbre::kGuitar, rng);
    const auto heard = sim::Perceive(audio.samples, audio.sample_rate_hz);
    ASSERT_EQ(heard.size(), 300u);
    for (const auto& h : heard) s->push_back(bof.SoundVector(h));
    key->pop_back();
  };
  std::vector<Eigen::VectorXd> train, test;
  std::vector<int> train_key, test_key;
  play(31, &train, &train_key);
  play(32, &test, &test_key);
  const int keys = static_cast<int>(layout.keys.size());
  std::vector<Eigen::VectorXd> centroid(static_cast<std::size_t>(keys), Eigen::VectorXd::Zero(bof.sound_dim()));
  std::vector<int> count(static_cast<std::size_t>(keys), 0);
  for (std::size_t i = 0; i < train.size(); ++i) {
    centroid[static_cast<std::size_t>(train_key[i])] += train[i];
    count[static_cast<std::size_t>(train_key[i])]++;
  }
  int sound_right = 0, half_right = 0;
  for (std::size_t i = 0; i < test.size(); ++i) {
    int best = -1;
    double best_d = 1e300;
    for (int k = 0; k < keys; ++k) {
      if (!count[static_cast<std::size_t>(k)]) continue;
      const double d = (centroid[static_cast<std::size_t>(k)] / count[static_cast<std::size_t>(k)] - test[i]).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = k;
      }
    }
    const sim::Key& truth = layout.keys[static_cast<std::size_t>(test_key[i])];
    const sim::Key& guess = layout.keys[static_cast<std::size_t>(best)];
    if (guess.sound == truth.sound) {
      ++sound_right;
      half_right += (guess.column < 7) == (truth.column < 7);
    }
  }
  const double half_accuracy = static_cast<double>(half_right) / sound_right;
  std::cout << "multimodal: sound accuracy " << double(sound_right) / double(test.size()) << ", half accuracy given the sound "
            << half_accuracy << " (chance 0.5)\n";
  EXPECT_GE(double(sound_right) / double(test.size()), 0.85);
  // Chance is ½; allow 4 standard deviations of a binomial proportion.
  EXPECT_NEAR(half_accuracy, 0.5, 4 * std::sqrt(0.25 / sound_right));
}

}  // namespace
}  // namespace notereach::lab
