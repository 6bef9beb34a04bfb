#include "notereach/sim/keyboard.h"

#include <gtest/gtest.h>

namespace notereach::sim {
namespace {

TEST(Keyboard, PaperLayouts) {
  const Oracle uni(Unimodal());
  EXPECT_EQ(uni.layout().keys.size(), 21u);
  EXPECT_NEAR(uni.layout().width_m, 0.28, 1e-12);
  EXPECT_NEAR(uni.layout().height_m, 0.12, 1e-12);
  // Column C (index 2) of the bottom row is 0.5 s; top row 2 s.
  EXPECT_EQ(uni.layout().keys[*uni.KeyAt({0.09, 0.01})].sound, (Sound{"C", 0.5}));
  EXPECT_EQ(uni.layout().keys[*uni.KeyAt({0.09, 0.11})].sound, (Sound{"C", 2.0}));
  const Oracle multi(Multimodal());
  EXPECT_EQ(multi.KeysFor({"E", 1.0}).size(), 2u);
  EXPECT_EQ(multi.DistinctSounds().size(), 21u);
  EXPECT_TRUE(multi.Produces({0.09, 0.05}, {"E", 1.0}));   // column 4 of 14 at 2 cm
  EXPECT_TRUE(multi.Produces({0.23, 0.05}, {"E", 1.0}));   // column 11
}

TEST(Keyboard, ClampKeepsTheObjectOnTheKeyboard) {
  const Oracle uni(Unimodal());
  EXPECT_EQ(uni.KeyAt({-1, -1}), uni.KeyAt({0, 0}));
  EXPECT_EQ(uni.KeyAt({5, 5}), uni.KeyAt({0.279, 0.119}));
  EXPECT_FALSE(uni.OnKeyboard({0.3, 0.05}));
  EXPECT_FALSE(uni.KeyAt({std::nan(""), 0}).has_value());
}

TEST(Keyboard, UserLayoutsAreValidated) {
  EXPECT_NO_THROW(MakeGrid("sharps", {"C", "C#", "D"}, {0.25, 0.5}, 0.03, 0.03));
  EXPECT_THROW(MakeGrid("bad", {"H"}, {0.5}, 0.03, 0.03), std::invalid_argument);
  EXPECT_THROW(MakeGrid("bad", {"C"}, {-0.5}, 0.03, 0.03), std::invalid_argument);
  EXPECT_THROW(MakeGrid("bad", {"C"}, {0.5}, 0.0, 0.03), std::invalid_argument);
  Layout overlap = Unimodal();
  overlap.keys[1].x0_m = 0.02;
  EXPECT_THROW(ValidateLayout(overlap), std::invalid_argument);
  EXPECT_THROW(BuiltinLayout("pentatonic"), std::invalid_argument);
}

TEST(Sequence, ParsesThePaperSequenceAndRoundTrips) {
  const auto s = ParseSequence("C:0.5 F:0.5 D:0.5 E:1");
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s[3], (Sound{"E", 1.0}));
  EXPECT_EQ(ParseSequence(FormatSequence(s)), s);
  EXPECT_EQ(ParseSequence("C#:0.25,Bb:2").size(), 2u);
}

TEST(Sequence, RejectsBadTokens) {
  for (const char* bad : {"", "   ", "C", "H:0.5", "C:", "C:x", "C:-1", "C:0", "C:nan", "C:inf", "C:11",
                          "C:0.5 D:0.5s", ":0.5"}) {
    EXPECT_THROW(ParseSequence(bad), std::invalid_argument) << bad;
  }
}

}  // namespace
}  // namespace notereach::sim
