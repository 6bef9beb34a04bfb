// Documents (report_document.cc): structure, tables, figures, the example report and the atomic
// write.
#include "notereach/server/report.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "server/report_test_util.h"

namespace notereach::server::report {
namespace {

using testing::Count;
using testing::kInf;
using testing::kNan;
using testing::Lower;
using testing::XmllintAccepts;
using testing::XmlProblems;

namespace fs = std::filesystem;

// ----------------------------------------------------------------------------------------------
// Documents.

Document ExampleDocument() {
  std::mt19937_64 rng(42);
  Document doc("notereach example report: instrument & body models");
  doc.Paragraph(
      "This example exercises every element of the report writer with synthetic data shaped like "
      "the paper's figures.\n\nAll numbers below are synthetic.");

  doc.Heading("Learning curves (Fig. 6 style)");
  {
    Chart c{.title = "Average precision over 4 goals",
            .x_label = "samples explored",
            .y_label = "precision"};
    for (const auto& [name, rate] : std::vector<std::pair<std::string, double>>{
             {"UNIFORM-SAMPLING", 0.03}, {"COND-SAMPLING", 0.02}, {"NO ACTIVE LEARNING", 0.012}}) {
      Series s{.name = name};
      for (int n = 0; n <= 200; n += 2) {
        const double m = 1 - std::exp(-rate * n);
        s.x.push_back(n);
        s.y.push_back(m);
        s.lo.push_back(std::max(0.0, m - 0.1 * (1 - m) - 0.02));
        s.hi.push_back(std::min(1.0, m + 0.1 * (1 - m) + 0.02));
      }
      c.series.push_back(s);
    }
    c.y_range = std::pair{0.0, 1.0};
    c.hlines = {{0.6, "60 % precision"}};
    c.vlines = {{150, "plateau"}};
    doc.Figure(c, "Mean precision ± one standard deviation over 30 runs, per strategy.");
  }
  {
    std::vector<Chart> histograms;
    for (const auto& [name, mean] : std::vector<std::pair<std::string, double>>{
             {"UNIFORM-SAMPLING", 40}, {"COND-SAMPLING", 60}, {"NO ACTIVE LEARNING", 95}}) {
      std::normal_distribution<double> d(mean, 12);
      std::vector<double> counts(10, 0);
      for (int k = 0; k < 60; ++k) {
        const int bin = std::clamp(static_cast<int>(d(rng) / 20), 0, 9);
        counts[static_cast<std::size_t>(bin)] += 1;
      }
      Series s{.name = "", .style = Series::Style::kBars};
      for (int b = 0; b < 10; ++b) {
        s.x.push_back(10 + 20 * b);
        s.y.push_back(counts[static_cast<std::size_t>(b)]);
      }
      histograms.push_back(
          {.title = name, .x_label = "samples to 60 %", .y_label = "runs", .series = {s}});
    }
    doc.FigureGrid(histograms, 3, "Samples needed to reach 60 % precision (histograms, 60 runs).");
  }

  doc.Heading("Exploration on the keyboard (Fig. 7 style)");
  {
    std::vector<Chart> stages;
    const std::vector<std::string> notes = {"C", "D", "E", "F"};
    const std::vector<std::string> durations = {"0.5", "1"};
    for (const int samples : {20, 80, 200}) {
      Chart c{.title = "after " + std::to_string(samples) + " samples",
              .x_label = "x_K (m)",
              .y_label = "y_K (m)"};
      for (std::size_t col = 0; col < notes.size(); ++col) {
        for (std::size_t row = 0; row < durations.size(); ++row) {
          const double x0 = 0.05 * static_cast<double>(col), y0 = 0.06 * static_cast<double>(row);
          c.rects.push_back({x0, y0, x0 + 0.05, y0 + 0.06, notes[col] + ":" + durations[row],
                             (col + row) % 2 == 0 ? "#f3f5f8" : "#e4e9f0", ""});
        }
      }
      std::normal_distribution<double> spread(0, 0.05 * 20 / samples + 0.004);
      for (int g = 0; g < 4; ++g) {
        Series s{.name = "goal " + std::to_string(g + 1),
                 .style = Series::Style::kPoints,
                 .point_radius = 2.2};
        const double cx = 0.025 + 0.05 * g, cy = g % 2 == 0 ? 0.03 : 0.09;
        for (int k = 0; k < 40; ++k) {
          s.x.push_back(cx + spread(rng));
          s.y.push_back(cy + spread(rng));
        }
        c.series.push_back(s);
      }
      c.x_range = std::pair{0.0, 0.2};
      c.y_range = std::pair{0.0, 0.12};
      c.equal_aspect = true;
      stages.push_back(c);
    }
    doc.FigureGrid(stages, 3,
                   "Positions sampled from the instrument model for each goal, over the keys.", 400,
                   300);
  }

  doc.Heading("Reaching (Figs. 9 and 15 style)");
  {
    Chart c{.title = "Reaching error", .x_label = "error (mm)", .y_label = "reaches"};
    Series without{.name = "no body model", .style = Series::Style::kBars};
    Series with{.name = "with body model", .style = Series::Style::kBars};
    for (int b = 0; b < 12; ++b) {
      const double x = 1 + 2 * b;
      without.x.push_back(x);
      without.y.push_back(std::round(30 * std::exp(-std::pow((x - 11) / 6, 2))));
      with.x.push_back(x);
      with.y.push_back(std::round(60 * std::exp(-std::pow((x - 3) / 2.5, 2))));
    }
    c.series = {without, with};
    c.vlines = {{5, "5 mm controller tolerance"}};
    doc.Figure(c, "Distribution of reaching errors with and without the body model.");

    Chart s{.title = "Success rate per pair", .x_label = "reach A-B", .y_label = "success rate"};
    Series plain{.name = "uncorrected", .style = Series::Style::kBars};
    Series corrected{.name = "corrected", .style = Series::Style::kBars};
    const std::vector<double> p = {0.8, 0.35, 0.4, 0.85}, q = {0.9, 0.85, 0.8, 0.9};
    for (int k = 0; k < 4; ++k) {
      plain.x.push_back(k);
      plain.y.push_back(p[static_cast<std::size_t>(k)]);
      plain.lo.push_back(p[static_cast<std::size_t>(k)] - 0.08);
      plain.hi.push_back(p[static_cast<std::size_t>(k)] + 0.08);
      corrected.x.push_back(k);
      corrected.y.push_back(q[static_cast<std::size_t>(k)]);
      corrected.lo.push_back(q[static_cast<std::size_t>(k)] - 0.05);
      corrected.hi.push_back(std::min(1.0, q[static_cast<std::size_t>(k)] + 0.05));
      s.x_tick_labels.push_back({k, std::to_string(k + 1) + "-" + std::to_string((k + 1) % 4 + 1)});
    }
    s.series = {plain, corrected};
    s.y_range = std::pair{0.0, 1.0};
    doc.Figure(s, "Success rate per pairwise reach with 95 % intervals.", 640, 320);

    Chart t{.title = "Time to choose the next action",
            .x_label = "time (s)",
            .y_label = "candidates scored"};
    Series steps{.name = "anytime loop", .style = Series::Style::kSteps};
    for (int k = 0; k <= 30; ++k) {
      steps.x.push_back(0.01 * k);
      steps.y.push_back(std::floor(40 * std::sqrt(k)));
    }
    t.series = {steps};
    t.vlines = {{0.3, "T_max − t_c"}};
    doc.Figure(t, "Candidates scored as the time to choose elapses (steps).", 640, 280);
  }

  doc.Heading("Summary");
  doc.Table({"strategy", "runs", "median samples to 60 %", "final precision"},
            {{"UNIFORM-SAMPLING", "30", "41", FormatNumber(0.9321)},
             {"COND-SAMPLING", "30", "63", FormatNumber(0.9012)},
             {"NO ACTIVE LEARNING", "30", "97", FormatNumber(0.8377)},
             {"(failed run)", "1", FormatNumber(kNan), FormatNumber(kInf)}});
  doc.Preformatted("{\n  \"experiment\": \"fig6\",\n  \"runs\": 30,\n  \"seed\": 1\n}");
  return doc;
}

TEST(ReportDocument, ExampleIsSelfContained) {
  const std::string html = ExampleDocument().Html();
  EXPECT_EQ(XmlProblems(html), "");
  EXPECT_TRUE(XmllintAccepts(html, "example.html"));
  const std::size_t svgs = Count(html, "<svg xmlns=\"http://www.w3.org/2000/svg\"");
  EXPECT_EQ(svgs, 10u);
  EXPECT_EQ(Count(html, "http://"), svgs);  // Only the SVG namespace.
  EXPECT_EQ(Count(html, "xmlns=\"http://www.w3.org/2000/svg\""), svgs);
  const std::string lower = Lower(html);
  for (const char* forbidden : {"https://", "<script", "@import", "url(", "<link", "<img", "src=",
                                "@font-face", "<iframe", "<object", "javascript:", "//fonts"}) {
    EXPECT_EQ(lower.find(forbidden), std::string::npos) << forbidden;
  }
  EXPECT_EQ(lower.find("nan"), std::string::npos);
  EXPECT_EQ(lower.find("inf"), std::string::npos);
  EXPECT_NE(html.find("<style>"), std::string::npos);
  EXPECT_NE(html.find("@media print"), std::string::npos);
  EXPECT_NE(html.find("<meta charset=\"utf-8\"/>"), std::string::npos);
}

TEST(ReportDocument, StructureNumbersAndTables) {
  Document doc("T");
  doc.Heading("One");
  doc.Heading("Sub", 9);
  doc.Heading("Two", 0);
  doc.Paragraph("first\n\nsecond\n\n\n");
  doc.Table({"name", "value"}, {{"a", "1.5"}, {"b", "-2e-3"}, {"c", "12 %"}, {"d", "x1"}});
  doc.Figure(Chart{}, "first");
  doc.FigureGrid({Chart{}, Chart{}, Chart{}}, 99, "second");
  EXPECT_EQ(doc.num_figures(), 2);
  const std::string html = doc.Html();
  EXPECT_EQ(XmlProblems(html), "");
  EXPECT_NE(html.find("<h6 id=\"s2\">Sub</h6>"), std::string::npos);
  EXPECT_NE(html.find("<h2 id=\"s3\">Two</h2>"), std::string::npos);
  EXPECT_NE(html.find("<nav class=\"toc\">"), std::string::npos);
  EXPECT_NE(html.find("href=\"#s1\""), std::string::npos);
  EXPECT_NE(html.find("<p>first</p>"), std::string::npos);
  EXPECT_NE(html.find("<p>second</p>"), std::string::npos);
  EXPECT_EQ(Count(html, "<p>"), 3u);  // Two paragraphs and the contents' title.
  EXPECT_EQ(Count(html, "<td class=\"num\">"), 3u);
  EXPECT_NE(html.find("<td>x1</td>"), std::string::npos);
  EXPECT_NE(html.find("<b>Figure 1.</b> first"), std::string::npos);
  EXPECT_NE(html.find("<b>Figure 2.</b> second"), std::string::npos);
  EXPECT_NE(html.find("repeat(" + std::to_string(kMaxGridColumns) + ","), std::string::npos);
  EXPECT_THROW(doc.Table({"a", "b"}, {{"1", "2"}, {"3"}}), std::invalid_argument);

  Document single("S");
  single.Heading("Only");
  EXPECT_EQ(single.Html().find("<nav"), std::string::npos);
}

// ----------------------------------------------------------------------------------------------
// Writing.

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("report_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> Listing(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST(ReportWrite, WritesReplacesAndLeavesNoTemporary) {
  const fs::path dir = FreshDir("write");
  const fs::path target = dir / "report.html";
  Document big("big");
  big.Preformatted(std::string(100'000, 'x'));
  big.Write(target.string());
  EXPECT_EQ(ReadAll(target), big.Html());
  Document small("small");
  small.Write(target.string());
  EXPECT_EQ(ReadAll(target), small.Html());  // Replaced whole, not overwritten in place.
  EXPECT_EQ(Listing(dir), std::vector<std::string>{"report.html"});
}

TEST(ReportWrite, ReportsFailuresWithThePath) {
  const fs::path dir = FreshDir("fail");
  Document doc("d");
  const std::string missing = (dir / "no" / "such" / "dir" / "r.html").string();
  try {
    doc.Write(missing);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  // The target is a directory: the rename fails, the directory is untouched, nothing is left.
  const fs::path occupied = dir / "occupied";
  fs::create_directories(occupied / "inside");
  try {
    doc.Write(occupied.string());
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(occupied.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(occupied / "inside"));
  EXPECT_EQ(Listing(dir), std::vector<std::string>{"occupied"});
  EXPECT_THROW(doc.Write(""), std::runtime_error);
  EXPECT_THROW(doc.Write((dir / "").string()), std::runtime_error);
}

TEST(ReportWrite, ReadersNeverSeeAPartialFile) {
  const fs::path dir = FreshDir("atomic");
  const fs::path target = dir / "live.html";
  Document a("a");
  a.Preformatted(std::string(2'000'000, 'a'));
  Document b("b");
  b.Preformatted(std::string(3, 'b'));
  const std::string html_a = a.Html(), html_b = b.Html();
  a.Write(target.string());
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (int k = 0; k < 40; ++k) (k % 2 == 0 ? b : a).Write(target.string());
    done = true;
  });
  int reads = 0, torn = 0;
  while (!done || reads < 20) {
    const std::string seen = ReadAll(target);
    ++reads;
    if (seen != html_a && seen != html_b) ++torn;
    if (done && reads >= 20) break;
  }
  writer.join();
  EXPECT_EQ(torn, 0) << "of " << reads << " reads";
  EXPECT_EQ(Listing(dir), std::vector<std::string>{"live.html"});
}

// Writes the example report for a person to open: to $NOTEREACH_REPORT_EXAMPLE if set (e.g.
// /tmp/report_example.html), else into the test's temporary directory.
TEST(ReportExample, WritesTheExampleDocument) {
  const char* env = std::getenv("NOTEREACH_REPORT_EXAMPLE");
  const fs::path path = env != nullptr && *env != '\0'
                            ? fs::path(env)
                            : fs::path(::testing::TempDir()) / "report_example.html";
  const Document doc = ExampleDocument();
  doc.Write(path.string());
  const std::string html = ReadAll(path);
  EXPECT_EQ(html, doc.Html());
  EXPECT_EQ(XmlProblems(html), "");
  EXPECT_EQ(doc.num_figures(), 6);
}

}  // namespace
}  // namespace notereach::server::report
