// `notereach world ...`: look at the simulated world (render, perceive, reach).
#include <cmath>
#include <nlohmann/json.hpp>

#include "cli_common.h"
#include "notereach/engine/statistics.h"
#include "notereach/lab/bag_of_features.h"
#include "notereach/server/json_codec.h"
#include "notereach/sim/audio_features.h"
#include "notereach/sim/reach_world.h"
#include "notereach/sim/synth.h"
#include "notereach/sim/wav.h"

namespace notereach::server::cli {
namespace {

using nlohmann::json;

sim::Layout LayoutOption(Io& io, const Options& o) {
  const std::string v = o.get("layout", "unimodal");
  if (v == "unimodal" || v == "multimodal") return sim::BuiltinLayout(v);
  if (v.size() > 5 && v.substr(v.size() - 5) == ".json") return DecodeLayout(ParseJson(io.ReadAll(v)));
  throw UsageError("--layout must be unimodal, multimodal or a FILE.json");
}

Eigen::Vector2d PointOption(const Options& o, const std::string& key) {
  const std::vector<double> v = ParseNumberList(o.get(key), "--" + key);
  if (v.size() != 2) throw UsageError("--" + key + " takes x,y in metres (keyboard frame)");
  return {v[0], v[1]};
}

// Linear-interpolation resampling to the synthesizer's rate (perception is tuned for it).
std::vector<float> Resample(const std::vector<float>& in, double from_hz, double to_hz) {
  if (from_hz == to_hz) return in;
  const auto n = static_cast<std::size_t>(std::floor(static_cast<double>(in.size()) * to_hz / from_hz));
  std::vector<float> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * from_hz / to_hz;
    const auto j = static_cast<std::size_t>(t);
    const double f = t - static_cast<double>(j);
    const float a = in[std::min(j, in.size() - 1)], b = in[std::min(j + 1, in.size() - 1)];
    out[i] = static_cast<float>(a + f * (b - a));
  }
  return out;
}

int Render(const std::vector<std::string>& args, Io& io) {
  const Options o(args, 2, {"sequence", "timbre", "seed", "out"});
  const std::vector<sim::Sound> sounds = sim::ParseSequence(o.get("sequence"));
  const sim::Timbre timbre = sim::ParseTimbre(o.get("timbre", "guitar"));
  std::mt19937_64 rng(static_cast<std::uint64_t>(o.integer("seed", 1, 0, 1L << 62)));
  const sim::Rendering audio = sim::RenderSequence(sounds, timbre, rng);
  const std::string out = o.get("out");
  if (out == "-") throw UsageError("--out needs a file name for the WAV");
  sim::WriteWav16(out, audio.samples, static_cast<int>(audio.sample_rate_hz));
  json j = {{"wav", out},
            {"sequence", sim::FormatSequence(sounds)},
            {"timbre", sim::TimbreName(timbre)},
            {"sample_rate_hz", audio.sample_rate_hz},
            {"duration_s", static_cast<double>(audio.samples.size()) / audio.sample_rate_hz},
            {"onsets_s", audio.onset_s}};
  io.Write("-", j.dump(2) + "\n");
  return 0;
}

int Perceive(const std::vector<std::string>& args, Io& io) {
  if (args.size() < 3 || args[2].rfind("--", 0) == 0) throw UsageError("world perceive needs a WAV file");
  const Options o(args, 3, {"timbre", "layout", "bof-events", "bof-seed", "out"});
  sim::WavAudio wav = sim::ReadWav(args[2]);
  const std::vector<float> samples = Resample(wav.samples, wav.sample_rate_hz, sim::kSynthSampleRateHz);
  const sim::Timbre timbre = sim::ParseTimbre(o.get("timbre", "guitar"));
  const lab::BagOfFeatures bof =
      lab::LearnBagOfFeatures(LayoutOption(io, o), timbre, static_cast<int>(o.integer("bof-events", 200, 2, 5000)),
                              static_cast<std::uint64_t>(o.integer("bof-seed", 1, 0, 1L << 62)));
  sim::PerceptionStream stream(sim::kSynthSampleRateHz);
  std::vector<sim::PerceivedEvent> events = stream.Push(samples);
  for (sim::PerceivedEvent& e : stream.Finish()) events.push_back(std::move(e));
  json list = json::array();
  std::vector<double> onsets;
  for (const sim::PerceivedEvent& e : events) {
    onsets.push_back(e.onset_s);
    list.push_back({{"onset_s", e.onset_s},
                    {"ioi_s", e.ioi_s},
                    {"ended_by_onset", e.ended_by_onset},
                    {"frames", e.mfcc.cols()},
                    {"sound_vector", EncodeVector(bof.SoundVector(e))}});
  }
  json j = {{"wav", args[2]},
            {"sample_rate_hz", wav.sample_rate_hz},
            {"resampled_to_hz", sim::kSynthSampleRateHz},
            {"duration_s", static_cast<double>(wav.samples.size()) / wav.sample_rate_hz},
            {"onsets_s", onsets},
            {"iois_s", sim::InterOnsetIntervals(onsets)},
            {"bof", {{"components", bof.size()}, {"timbre", sim::TimbreName(timbre)}}},
            {"events", std::move(list)}};
  io.Write(o.get("out", "-"), j.dump(2) + "\n");
  return 0;
}

int Reach(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  const Options o(args, 2, {"from", "to", "time", "repeat", "seed", "layout", "out"});
  sim::ReachWorldOptions wo;
  wo.seed = static_cast<std::uint64_t>(o.integer("seed", 1, 0, 1L << 62));
  wo.layout = LayoutOption(io, o);
  const Eigen::Vector2d from = PointOption(o, "from"), to = PointOption(o, "to");
  const sim::Oracle oracle(wo.layout);
  for (const auto& [name, p] : {std::pair{"--from", from}, std::pair{"--to", to}}) {
    if (!oracle.OnKeyboard(p)) {
      std::ostringstream msg;
      msg << name << " " << p.x() << "," << p.y() << " is off the keyboard (0..." << wo.layout.width_m << " × 0..."
          << wo.layout.height_m << " m)";
      throw std::invalid_argument(msg.str());
    }
  }
  const double t = o.number("time", 1.0);
  const int repeat = static_cast<int>(o.integer("repeat", 1, 1, 1000));
  sim::ReachWorld world(wo);
  const double comfortable = world.controller().options().comfortable_movement_time_s;
  json reaches = json::array();
  std::vector<double> errors_mm;
  for (int i = 0; i < repeat; ++i) {
    world.Reach(from, comfortable);
    const sim::ReachResult r = world.Reach(to, t);
    const double error_mm = 1e3 * (r.p_KT - to).norm();
    errors_mm.push_back(error_mm);
    reaches.push_back({{"commanded_K", {to.x(), to.y()}},
                       {"commanded_R", {r.p_RG.x(), r.p_RG.y()}},
                       {"movement_time_s", r.movement_time_s},
                       {"touch_K", {r.p_KT.x(), r.p_KT.y()}},
                       {"fingertip_K", {r.p_KF.x(), r.p_KF.y()}},
                       {"error_mm", error_mm},
                       {"time_s", r.time_to_done_s},
                       {"time_error_s", r.time_error_s()},
                       {"timed_out", r.timed_out}});
    if (repeat > 1) err << "\rworld reach: " << (i + 1) << "/" << repeat << std::flush;
  }
  if (repeat > 1) err << "\n";
  const engine::Summary s = engine::Summarize(errors_mm);
  json j = {{"seed", wo.seed},
            {"layout", wo.layout.name},
            {"from_K", {from.x(), from.y()}},
            {"calibration_residual_rms_mm", 1e3 * world.calibration().map.residual_rms_m},
            {"error_mm", {{"median", s.median}, {"mean", s.mean}, {"max", s.max}}},
            {"reaches", std::move(reaches)}};
  io.Write(o.get("out", "-"), j.dump(2) + "\n");
  return 0;
}

}  // namespace

int RunWorld(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  const std::string sub = args.size() > 1 ? args[1] : "";
  if (sub == "render") return Render(args, io);
  if (sub == "perceive") return Perceive(args, io);
  if (sub == "reach") return Reach(args, io, err);
  throw UsageError("world needs a subcommand: render, perceive, reach");
}

}  // namespace notereach::server::cli
