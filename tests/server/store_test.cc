#include "store/store.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "store/sqlite.h"

namespace notereach::server::store {
namespace {

namespace fs = std::filesystem;

// A fresh directory per test, removed afterwards.
class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static std::atomic<int> counter{0};
    dir_ = fs::temp_directory_path() /
           ("notereach-store-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    store_ = Store::Open(dir_ / "lab.db");
  }
  void TearDown() override {
    store_.reset();
    fs::remove_all(dir_);
  }

  static SessionRow Session(const std::string& id, std::int64_t created_at_ms) {
    SessionRow row;
    row.id = id;
    row.config_json = R"({"layout":"unimodal","timbre":"guitar","seed":1,"realtime":true})";
    row.token_hash = std::string(64, 'a');
    row.observer_hash = std::string(64, 'b');
    row.phase = "created";
    row.created_at_ms = created_at_ms;
    row.updated_at_ms = created_at_ms + 1;
    return row;
  }
  static SampleRow Sample(const std::string& session, const std::string& kind, std::int64_t seq) {
    SampleRow row;
    row.session_id = session;
    row.kind = kind;
    row.seq = seq;
    row.payload_json =
        R"({"x":0.1,"y":0.2,"heard":"C","note":"é€😀","seq":)" + std::to_string(seq) + "}";
    row.created_at_ms = 5000 + seq;
    return row;
  }

  // A session with something in every table, all timestamps explicit (so digests are reproducible).
  void Populate(Store& store, const std::string& id, std::int64_t created_at_ms) {
    store.CreateSession(Session(id, created_at_ms));
    store.PutDemonstration(
        {id, "C:0.5 F:0.5", R"([{"index":0}])", std::string("RIFF\0\0WAVE", 10)});
    for (const char* kind : {"instrument", "body", "trial"}) {
      for (int seq = 1; seq <= 3; ++seq) store.AppendSample(Sample(id, kind, seq));
    }
    store.PutSnapshot({id, "instrument", 2, R"({"components":[]})", "0123456789abcdef"});
    store.PutEvaluation({id, 3, R"({"samples":3})", 7000});
  }

  void ExpectConstraintError(const std::function<void()>& write) {
    const std::string before = store_->ContentDigest();
    try {
      write();
      ADD_FAILURE() << "expected a StoreError";
    } catch (const StoreError& e) {
      EXPECT_TRUE(e.is_constraint()) << e.what() << " code " << e.code();
    }
    EXPECT_EQ(store_->ContentDigest(), before) << "a rejected write changed the database";
  }

  fs::path dir_;
  std::unique_ptr<Store> store_;
};

TEST_F(StoreTest, PragmasAreSetOnTheConnection) {
  EXPECT_EQ(store_->Pragma("journal_mode"), "wal");
  EXPECT_EQ(store_->Pragma("synchronous"), "2");  // FULL
  EXPECT_EQ(store_->Pragma("foreign_keys"), "1");
  EXPECT_EQ(store_->Pragma("busy_timeout"), std::to_string(kBusyTimeoutMs));
  EXPECT_THROW(store_->Pragma("user_version = 7"), StoreError);
  EXPECT_EQ(store_->schema_version(), kSchemaVersion);
  // WAL is persistent: a plain connection sees it too.
  auto raw = sqlite::Database::Open(dir_ / "lab.db", SQLITE_OPEN_READONLY);
  EXPECT_EQ(raw.QueryText("PRAGMA journal_mode"), "wal");
}

TEST_F(StoreTest, SessionRoundTrip) {
  const SessionRow row = Session("00112233aabbccdd", 1700000000123);
  store_->CreateSession(row);
  const auto got = store_->GetSession(row.id);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->id, row.id);
  EXPECT_EQ(got->config_json, row.config_json);
  EXPECT_EQ(got->token_hash, row.token_hash);
  EXPECT_EQ(got->observer_hash, row.observer_hash);
  EXPECT_EQ(got->phase, row.phase);
  EXPECT_EQ(got->created_at_ms, row.created_at_ms);
  EXPECT_EQ(got->updated_at_ms, row.updated_at_ms);
  EXPECT_FALSE(store_->GetSession("nope").has_value());
}

TEST_F(StoreTest, SessionTimestampsDefaultToNow) {
  const std::int64_t before = NowMs();
  SessionRow row = Session("s", 0);
  row.updated_at_ms = 0;
  store_->CreateSession(row);
  const std::int64_t after = NowMs();
  const auto got = store_->GetSession("s");
  ASSERT_TRUE(got.has_value());
  EXPECT_GE(got->created_at_ms, before);
  EXPECT_LE(got->created_at_ms, after);
  EXPECT_EQ(got->updated_at_ms, got->created_at_ms);
}

TEST_F(StoreTest, ListSessionsOldestFirst) {
  store_->CreateSession(Session("b", 2000));
  store_->CreateSession(Session("c", 3000));
  store_->CreateSession(Session("a", 1000));
  std::vector<std::string> ids;
  for (const auto& s : store_->ListSessions()) ids.push_back(s.id);
  EXPECT_EQ(ids, (std::vector<std::string>{"a", "b", "c"}));
}

TEST_F(StoreTest, DuplicateSessionRejectedAndNothingChanges) {
  store_->CreateSession(Session("s", 1000));
  SessionRow other = Session("s", 2000);
  other.phase = "idle";
  ExpectConstraintError([&] { store_->CreateSession(other); });
  EXPECT_EQ(store_->GetSession("s")->phase, "created");
}

TEST_F(StoreTest, SetPhaseUpdatesPhaseAndTime) {
  store_->CreateSession(Session("s", 1000));
  const std::string before = store_->ContentDigest();
  const std::int64_t t0 = NowMs();
  store_->SetPhase("s", "exploring");
  const auto got = store_->GetSession("s");
  EXPECT_EQ(got->phase, "exploring");
  EXPECT_GE(got->updated_at_ms, t0);
  EXPECT_EQ(got->created_at_ms, 1000);
  EXPECT_NE(store_->ContentDigest(), before);  // the digest sees a changed field
  ExpectConstraintError([&] { store_->SetPhase("missing", "idle"); });
}

TEST_F(StoreTest, DemonstrationRoundTripAndReplace) {
  store_->CreateSession(Session("s", 1000));
  EXPECT_FALSE(store_->GetDemonstration("s").has_value());
  std::string wav;
  for (int i = 0; i < 3 * 256; ++i) wav.push_back(static_cast<char>(i % 256));  // NULs included
  store_->PutDemonstration({"s", "C:0.5 F:0.5 D:0.5 E:1", R"([{"index":0,"ioi_s":0.5}])", wav});
  auto got = store_->GetDemonstration("s");
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->session_id, "s");
  EXPECT_EQ(got->sequence, "C:0.5 F:0.5 D:0.5 E:1");
  EXPECT_EQ(got->goals_json, R"([{"index":0,"ioi_s":0.5}])");
  EXPECT_EQ(got->wav, wav);

  store_->PutDemonstration({"s", "E:1", "[]", ""});
  got = store_->GetDemonstration("s");
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->sequence, "E:1");
  EXPECT_EQ(got->goals_json, "[]");
  EXPECT_EQ(got->wav, "");

  ExpectConstraintError([&] { store_->PutDemonstration({"missing", "C:1", "[]", "x"}); });
}

TEST_F(StoreTest, SamplesRoundTripPerKindAndPaginate) {
  store_->CreateSession(Session("s", 1000));
  for (int seq = 1; seq <= 10; ++seq) store_->AppendSample(Sample("s", "instrument", seq));
  for (int seq = 1; seq <= 4; ++seq) store_->AppendSample(Sample("s", "body", seq));
  EXPECT_EQ(store_->CountSamples("s", "instrument"), 10);
  EXPECT_EQ(store_->CountSamples("s", "body"), 4);
  EXPECT_EQ(store_->CountSamples("s", "trial"), 0);
  EXPECT_EQ(store_->CountSamples("other", "instrument"), 0);

  const auto page = store_->Samples("s", "instrument", 3, 4);
  ASSERT_EQ(page.size(), 4u);
  for (std::size_t i = 0; i < page.size(); ++i) {
    const SampleRow want = Sample("s", "instrument", 4 + static_cast<std::int64_t>(i));
    EXPECT_EQ(page[i].session_id, want.session_id);
    EXPECT_EQ(page[i].kind, want.kind);
    EXPECT_EQ(page[i].seq, want.seq);
    EXPECT_EQ(page[i].payload_json, want.payload_json);
    EXPECT_EQ(page[i].created_at_ms, want.created_at_ms);
  }
  EXPECT_EQ(store_->Samples("s", "instrument", 8, 100).size(), 2u);
  EXPECT_EQ(store_->Samples("s", "instrument", 10, 100).size(), 0u);
  EXPECT_EQ(store_->Samples("s", "instrument", 0, 0).size(), 0u);
  EXPECT_EQ(store_->Samples("s", "body", 0, 100).size(), 4u);

  // Walking the cursor visits every sample exactly once, in order.
  std::int64_t cursor = 0;
  std::vector<std::int64_t> seen;
  for (;;) {
    const auto rows = store_->Samples("s", "instrument", cursor, 3);
    if (rows.empty()) break;
    for (const auto& r : rows) seen.push_back(r.seq);
    cursor = rows.back().seq;
  }
  EXPECT_EQ(seen, (std::vector<std::int64_t>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10}));
}

TEST_F(StoreTest, SampleCreatedAtDefaultsToNow) {
  store_->CreateSession(Session("s", 1000));
  SampleRow row = Sample("s", "trial", 1);
  row.created_at_ms = 0;
  const std::int64_t before = NowMs();
  store_->AppendSample(row);
  const auto got = store_->Samples("s", "trial", 0, 1);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_GE(got[0].created_at_ms, before);
  EXPECT_LE(got[0].created_at_ms, NowMs());
}

TEST_F(StoreTest, SeqGapDuplicateAndBadRowsRejectedWithoutChange) {
  store_->CreateSession(Session("s", 1000));
  for (int seq = 1; seq <= 5; ++seq) store_->AppendSample(Sample("s", "instrument", seq));
  ExpectConstraintError([&] { store_->AppendSample(Sample("s", "instrument", 7)); });  // gap
  ExpectConstraintError([&] { store_->AppendSample(Sample("s", "instrument", 5)); });  // duplicate
  ExpectConstraintError([&] { store_->AppendSample(Sample("s", "instrument", 1)); });  // far back
  ExpectConstraintError([&] { store_->AppendSample(Sample("s", "instrument", 0)); });
  ExpectConstraintError([&] { store_->AppendSample(Sample("s", "instrument", -3)); });
  ExpectConstraintError(
      [&] { store_->AppendSample(Sample("s", "body", 2)); });  // kinds count apart
  ExpectConstraintError([&] { store_->AppendSample(Sample("s", "gesture", 1)); });  // unknown kind
  ExpectConstraintError([&] { store_->AppendSample(Sample("missing", "instrument", 1)); });
  EXPECT_EQ(store_->CountSamples("s", "instrument"), 5);
  store_->AppendSample(Sample("s", "instrument", 6));  // the right next seq still works
  EXPECT_EQ(store_->CountSamples("s", "instrument"), 6);
}

TEST_F(StoreTest, SampleWithSnapshotIsAtomic) {
  store_->CreateSession(Session("s", 1000));
  store_->CreateSession(Session("t", 1001));
  store_->AppendSampleWithSnapshot(Sample("s", "instrument", 1), std::nullopt);
  store_->AppendSampleWithSnapshot(Sample("s", "instrument", 2),
                                   SnapshotRow{"s", "instrument", 2, "{\"n\":2}", "f2"});
  EXPECT_EQ(store_->CountSamples("s", "instrument"), 2);
  auto snap = store_->LatestSnapshot("s", "instrument");
  ASSERT_TRUE(snap.has_value());
  EXPECT_EQ(snap->at_seq, 2);
  EXPECT_EQ(snap->state_json, "{\"n\":2}");
  EXPECT_EQ(snap->fingerprint, "f2");

  // A bad snapshot takes the good sample down with it, and vice versa.
  ExpectConstraintError([&] {
    store_->AppendSampleWithSnapshot(Sample("s", "instrument", 3),
                                     SnapshotRow{"s", "instrument", 4, "{}", "f4"});
  });
  ExpectConstraintError([&] {
    store_->AppendSampleWithSnapshot(Sample("s", "instrument", 4),
                                     SnapshotRow{"s", "instrument", 2, "{}", "f2b"});
  });
  ExpectConstraintError([&] {
    store_->AppendSampleWithSnapshot(Sample("s", "instrument", 3),
                                     SnapshotRow{"t", "instrument", 0, "{}", "f"});
  });
  EXPECT_EQ(store_->CountSamples("s", "instrument"), 2);
  EXPECT_EQ(store_->LatestSnapshot("s", "instrument")->at_seq, 2);

  // A snapshot of another kind, within that kind's count, is fine.
  store_->AppendSample(Sample("s", "body", 1));
  store_->AppendSampleWithSnapshot(Sample("s", "instrument", 3),
                                   SnapshotRow{"s", "body", 1, "{\"b\":1}", "fb"});
  EXPECT_EQ(store_->LatestSnapshot("s", "body")->fingerprint, "fb");
  EXPECT_EQ(store_->LatestSnapshot("s", "instrument")->at_seq, 2);
}

TEST_F(StoreTest, SnapshotsLatestAndReplace) {
  store_->CreateSession(Session("s", 1000));
  EXPECT_FALSE(store_->LatestSnapshot("s", "instrument").has_value());
  for (int seq = 1; seq <= 5; ++seq) store_->AppendSample(Sample("s", "instrument", seq));
  store_->PutSnapshot({"s", "instrument", 0, "{\"prior\":true}", "f0"});
  store_->PutSnapshot({"s", "instrument", 5, "{\"n\":5}", "f5"});
  store_->PutSnapshot({"s", "instrument", 3, "{\"n\":3}", "f3"});
  EXPECT_EQ(store_->LatestSnapshot("s", "instrument")->at_seq, 5);
  store_->PutSnapshot({"s", "instrument", 5, "{\"n\":5,\"again\":1}", "f5b"});
  const auto snap = store_->LatestSnapshot("s", "instrument");
  EXPECT_EQ(snap->session_id, "s");
  EXPECT_EQ(snap->kind, "instrument");
  EXPECT_EQ(snap->state_json, "{\"n\":5,\"again\":1}");
  EXPECT_EQ(snap->fingerprint, "f5b");
  EXPECT_FALSE(store_->LatestSnapshot("s", "body").has_value());
  ExpectConstraintError([&] { store_->PutSnapshot({"s", "instrument", 6, "{}", "f6"}); });
  ExpectConstraintError([&] { store_->PutSnapshot({"s", "instrument", -1, "{}", "f"}); });
  ExpectConstraintError([&] { store_->PutSnapshot({"missing", "instrument", 0, "{}", "f"}); });
}

TEST_F(StoreTest, EvaluationsLatestIsTheLastWritten) {
  store_->CreateSession(Session("s", 1000));
  EXPECT_FALSE(store_->LatestEvaluation("s").has_value());
  store_->PutEvaluation({"s", 10, "{\"e\":10}", 100});
  store_->PutEvaluation({"s", 20, "{\"e\":20}", 200});
  auto latest = store_->LatestEvaluation("s");
  ASSERT_TRUE(latest.has_value());
  EXPECT_EQ(latest->session_id, "s");
  EXPECT_EQ(latest->at_seq, 20);
  EXPECT_EQ(latest->json, "{\"e\":20}");
  EXPECT_EQ(latest->created_at_ms, 200);
  store_->PutEvaluation({"s", 10, "{\"e\":10,\"again\":1}", 300});  // replaces, becomes latest
  latest = store_->LatestEvaluation("s");
  EXPECT_EQ(latest->at_seq, 10);
  EXPECT_EQ(latest->json, "{\"e\":10,\"again\":1}");
  const auto all = store_->Evaluations("s");
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].at_seq, 10);
  EXPECT_EQ(all[1].at_seq, 20);
  ExpectConstraintError([&] { store_->PutEvaluation({"missing", 1, "{}", 1}); });
}

TEST_F(StoreTest, ExperimentsRoundTripUpdateAndList) {
  ExperimentRow row;
  row.id = "e1";
  row.name = "strategies";
  row.options_json = R"({"runs":30})";
  row.status = "queued";
  row.total = 30;
  row.created_at_ms = 1000;
  store_->CreateExperiment(row);
  auto got = store_->GetExperiment("e1");
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->name, "strategies");
  EXPECT_EQ(got->options_json, row.options_json);
  EXPECT_EQ(got->status, "queued");
  EXPECT_EQ(got->done, 0);
  EXPECT_EQ(got->total, 30);
  EXPECT_EQ(got->created_at_ms, 1000);
  EXPECT_EQ(got->finished_at_ms, 0);

  row.status = "done";
  row.done = 30;
  row.summary_json = R"({"mean":0.9})";
  row.results_csv = "run,precision\n1,0.9\n";
  row.report_html = "<html>report</html>";
  row.error = "";
  row.finished_at_ms = 5000;
  row.created_at_ms = 999999;  // ignored: created_at never changes
  store_->UpdateExperiment(row);
  got = store_->GetExperiment("e1");
  EXPECT_EQ(got->status, "done");
  EXPECT_EQ(got->done, 30);
  EXPECT_EQ(got->summary_json, row.summary_json);
  EXPECT_EQ(got->results_csv, row.results_csv);
  EXPECT_EQ(got->report_html, row.report_html);
  EXPECT_EQ(got->finished_at_ms, 5000);
  EXPECT_EQ(got->created_at_ms, 1000);

  ExperimentRow e2 = row;
  e2.id = "e2";
  e2.status = "failed";
  e2.error = "boom";
  e2.created_at_ms = 2000;
  store_->CreateExperiment(e2);
  ExperimentRow e3 = row;
  e3.id = "e3";
  e3.status = "running";
  e3.created_at_ms = 2000;  // same time as e2: insertion order breaks the tie
  store_->CreateExperiment(e3);

  const auto list = store_->ListExperiments(10);
  ASSERT_EQ(list.size(), 3u);
  EXPECT_EQ(list[0].id, "e3");
  EXPECT_EQ(list[1].id, "e2");
  EXPECT_EQ(list[2].id, "e1");
  EXPECT_EQ(list[1].error, "boom");
  for (const auto& e : list) {
    EXPECT_TRUE(e.summary_json.empty());
    EXPECT_TRUE(e.results_csv.empty());
    EXPECT_TRUE(e.report_html.empty());
  }
  EXPECT_EQ(store_->ListExperiments(2).size(), 2u);
  EXPECT_EQ(store_->ListExperiments(0).size(), 0u);

  EXPECT_EQ(store_->InterruptUnfinishedExperiments(7777), 1);
  EXPECT_EQ(store_->GetExperiment("e3")->status, "interrupted");
  EXPECT_EQ(store_->GetExperiment("e3")->finished_at_ms, 7777);
  EXPECT_EQ(store_->GetExperiment("e2")->status, "failed");

  ExperimentRow missing = row;
  missing.id = "missing";
  ExpectConstraintError([&] { store_->UpdateExperiment(missing); });
  ExpectConstraintError([&] { store_->CreateExperiment(row); });  // duplicate id
  ExperimentRow bad = row;
  bad.id = "e4";
  bad.status = "paused";
  ExpectConstraintError([&] { store_->CreateExperiment(bad); });
  bad.id = "e1";
  ExpectConstraintError([&] { store_->UpdateExperiment(bad); });
}

TEST_F(StoreTest, DeleteSessionCascadesToEverythingOfIt) {
  Populate(*store_, "gone", 1000);
  Populate(*store_, "kept", 2000);
  EXPECT_TRUE(store_->DeleteSession("gone"));
  EXPECT_FALSE(store_->DeleteSession("gone"));
  EXPECT_FALSE(store_->GetSession("gone").has_value());
  EXPECT_FALSE(store_->GetDemonstration("gone").has_value());
  EXPECT_EQ(store_->CountSamples("gone", "instrument"), 0);
  EXPECT_FALSE(store_->LatestSnapshot("gone", "instrument").has_value());
  EXPECT_FALSE(store_->LatestEvaluation("gone").has_value());
  EXPECT_EQ(store_->CountSamples("kept", "body"), 3);

  // No row of "gone" is left in any table: the database equals one where it never existed.
  auto fresh = Store::Open(dir_ / "fresh.db");
  Populate(*fresh, "kept", 2000);
  EXPECT_EQ(store_->ContentDigest(), fresh->ContentDigest());

  // And the seq of a re-created session starts from 1 again.
  store_->CreateSession(Session("gone", 3000));
  store_->AppendSample(Sample("gone", "instrument", 1));
  EXPECT_EQ(store_->CountSamples("gone", "instrument"), 1);
}

TEST_F(StoreTest, ContentDigestDependsOnContentOnly) {
  auto other = Store::Open(dir_ / "other.db");
  EXPECT_EQ(store_->ContentDigest(), other->ContentDigest());
  Populate(*store_, "s", 1000);
  EXPECT_NE(store_->ContentDigest(), other->ContentDigest());
  Populate(*other, "s", 1000);
  EXPECT_EQ(store_->ContentDigest(), other->ContentDigest());
  other->AppendSample(Sample("s", "trial", 4));
  EXPECT_NE(store_->ContentDigest(), other->ContentDigest());
}

TEST_F(StoreTest, DataSurvivesReopen) {
  Populate(*store_, "s", 1000);
  const std::string digest = store_->ContentDigest();
  store_.reset();
  store_ = Store::Open(dir_ / "lab.db");
  EXPECT_EQ(store_->ContentDigest(), digest);
  EXPECT_TRUE(store_->IntegrityCheck());
  EXPECT_EQ(store_->schema_version(), kSchemaVersion);
  store_->Checkpoint();
  EXPECT_EQ(store_->ContentDigest(), digest);
  // After a checkpoint every commit is in the main file.
  EXPECT_EQ(fs::file_size(dir_ / "lab.db-wal"), 0u);
}

TEST_F(StoreTest, IntegrityCheckDetectsADamagedFile) {
  EXPECT_TRUE(store_->IntegrityCheck());
  store_->CreateSession(Session("s", 1000));
  for (int seq = 1; seq <= 400; ++seq) store_->AppendSample(Sample("s", "instrument", seq));
  store_->Checkpoint();
  store_.reset();
  const fs::path db = dir_ / "lab.db";
  const auto size = fs::file_size(db);
  ASSERT_GT(size, 8u * 4096u);
  {
    // Overwrite the middle pages (b-tree pages of samples), leaving the header and schema intact.
    std::fstream f(db, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(3 * 4096));
    const std::string junk(static_cast<std::size_t>(size) - 5 * 4096, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  std::unique_ptr<Store> damaged;
  try {
    damaged = Store::Open(db);
  } catch (const StoreError& e) {
    std::printf("refused to open the damaged file: %s\n", e.what());  // also a way to notice
    return;
  }
  EXPECT_FALSE(damaged->IntegrityCheck());
}

}  // namespace
}  // namespace notereach::server::store
