#include "store/store.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "store/sqlite.h"

namespace notereach::server::store {
namespace {

namespace fs = std::filesystem;

// Schema version 1 as it was released (a frozen copy, on purpose: if migration 1 in store.cc is
// ever edited, databases made by the old one must still upgrade, and this test says so).
constexpr const char* kVersion1Ddl = R"sql(
CREATE TABLE sessions (
  id            TEXT PRIMARY KEY NOT NULL,
  config_json   TEXT NOT NULL,
  token_hash    TEXT NOT NULL,
  observer_hash TEXT NOT NULL,
  phase         TEXT NOT NULL,
  created_at_ms INTEGER NOT NULL,
  updated_at_ms INTEGER NOT NULL
) STRICT;
CREATE INDEX sessions_by_created ON sessions (created_at_ms);
CREATE TABLE demonstrations (
  session_id TEXT PRIMARY KEY NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
  sequence   TEXT NOT NULL,
  goals_json TEXT NOT NULL,
  wav        BLOB NOT NULL
) STRICT;
CREATE TABLE samples (
  session_id    TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
  kind          TEXT NOT NULL CHECK (kind IN ('instrument', 'body', 'trial')),
  seq           INTEGER NOT NULL CHECK (seq >= 1),
  payload_json  TEXT NOT NULL,
  created_at_ms INTEGER NOT NULL,
  PRIMARY KEY (session_id, kind, seq)
) STRICT, WITHOUT ROWID;
CREATE TABLE snapshots (
  session_id  TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
  kind        TEXT NOT NULL CHECK (kind IN ('instrument', 'body', 'trial')),
  at_seq      INTEGER NOT NULL CHECK (at_seq >= 0),
  state_json  TEXT NOT NULL,
  fingerprint TEXT NOT NULL,
  UNIQUE (session_id, kind, at_seq)
) STRICT;
CREATE TABLE evaluations (
  session_id    TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
  at_seq        INTEGER NOT NULL,
  json          TEXT NOT NULL,
  created_at_ms INTEGER NOT NULL,
  UNIQUE (session_id, at_seq)
) STRICT;
)sql";

class StoreMigrationTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static std::atomic<int> counter{0};
    dir_ = fs::temp_directory_path() / ("notereach-store-migration-" + std::to_string(::getpid()) +
                                        "-" + std::to_string(counter++));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static std::string ReadBytes(const fs::path& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  static void WriteBytes(const fs::path& path, const std::string& bytes) {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  // type, name, table and SQL of every schema object, in name order.
  static std::string SchemaOf(const fs::path& path) {
    auto db = sqlite::Database::Open(path, SQLITE_OPEN_READONLY);
    sqlite::Statement q(db.get(),
                        "SELECT type, name, tbl_name, sql FROM sqlite_schema ORDER BY name");
    std::string out;
    while (q.Step()) {
      for (int c = 0; c < 4; ++c) out += q.ColumnText(c) + "|";
      out += "\n";
    }
    return out;
  }

  fs::path dir_;
};

TEST_F(StoreMigrationTest, NewFileGetsTheCurrentVersion) {
  const fs::path path = dir_ / "new.db";
  ASSERT_FALSE(fs::exists(path));
  auto store = Store::Open(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  EXPECT_TRUE(store->IntegrityCheck());
  EXPECT_TRUE(fs::exists(path));
}

TEST_F(StoreMigrationTest, EmptyFileGetsTheCurrentVersion) {
  const fs::path path = dir_ / "empty.db";
  WriteBytes(path, "");
  auto store = Store::Open(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  store->CreateSession({"s", "{}", "h", "o", "created", 1, 1});
  store->AppendSample({"s", "instrument", 1, "{}", 1});
  EXPECT_EQ(store->CountSamples("s", "instrument"), 1);
}

TEST_F(StoreMigrationTest, ReopeningMigratesNothing) {
  const fs::path path = dir_ / "lab.db";
  {
    auto store = Store::Open(path);
    store->CreateSession({"s", "{}", "h", "o", "created", 1, 1});
  }
  const std::string schema = SchemaOf(path);
  auto store = Store::Open(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  EXPECT_TRUE(store->GetSession("s").has_value());
  store.reset();
  EXPECT_EQ(SchemaOf(path), schema);
}

TEST_F(StoreMigrationTest, Version1DatabaseUpgradesKeepingItsData) {
  const fs::path path = dir_ / "v1.db";
  {
    // As version 1 left it: rollback journal (WAL is set by Open, not by the schema),
    // user_version 1.
    auto db = sqlite::Database::Open(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
    db.Exec("BEGIN");
    db.Exec(kVersion1Ddl);
    db.Exec("INSERT INTO sessions VALUES ('old', '{\"seed\":3}', 'th', 'oh', 'idle', 100, 200)");
    db.Exec("INSERT INTO samples VALUES ('old', 'instrument', 1, '{\"x\":1}', 300)");
    db.Exec("INSERT INTO samples VALUES ('old', 'instrument', 2, '{\"x\":2}', 301)");
    db.Exec("INSERT INTO snapshots VALUES ('old', 'instrument', 2, '{\"m\":2}', 'fp')");
    db.Exec("PRAGMA user_version = 1");
    db.Exec("COMMIT");
  }
  {
    auto store = Store::Open(path);
    EXPECT_EQ(store->schema_version(), kSchemaVersion);
    EXPECT_TRUE(store->IntegrityCheck());
    const auto session = store->GetSession("old");
    ASSERT_TRUE(session.has_value());
    EXPECT_EQ(session->config_json, "{\"seed\":3}");
    EXPECT_EQ(session->phase, "idle");
    EXPECT_EQ(session->created_at_ms, 100);
    EXPECT_EQ(store->CountSamples("old", "instrument"), 2);
    // Version 3 drops instrument snapshots (models over sounds with the IOI in seconds).
    EXPECT_FALSE(store->LatestSnapshot("old", "instrument").has_value());
    store->AppendSample({"old", "instrument", 3, "{\"x\":3}", 302});  // the seq continues
    ExperimentRow e;
    e.id = "e";
    e.name = "strategies";
    e.options_json = "{}";
    e.status = "queued";
    store->CreateExperiment(e);  // the table version 2 added
    EXPECT_EQ(store->GetExperiment("e")->status, "queued");
    EXPECT_EQ(store->Pragma("journal_mode"), "wal");
  }
  // An upgraded database has exactly the schema of a new one.
  { auto fresh = Store::Open(dir_ / "fresh.db"); }
  EXPECT_EQ(SchemaOf(path), SchemaOf(dir_ / "fresh.db"));
}

// A database of schema 2 (IOI in seconds in the sound vectors) upgrades: its stored sounds are
// rescaled to S = [BoF, 3 · IOI] and its instrument snapshots dropped.
// A database of schema 3 gains the sessions' job column (empty: no job was recorded), keeps its
// rows, and a phase set with a job reads back with it.
TEST_F(StoreMigrationTest, Version3SessionsGainAnEmptyJob) {
  const fs::path path = dir_ / "v3.db";
  {
    auto store = Store::Open(path);
    store->CreateSession({"s", "{}", "h", "o", "exploring", 1, 1});
  }
  {
    auto raw = sqlite::Database::Open(path, SQLITE_OPEN_READWRITE);
    raw.Exec("ALTER TABLE sessions DROP COLUMN job_json");
    raw.Exec("PRAGMA user_version = 3");
  }
  auto store = Store::Open(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  ASSERT_TRUE(store->GetSession("s"));
  EXPECT_EQ(store->GetSession("s")->phase, "exploring");
  EXPECT_EQ(store->GetSession("s")->job_json, "");
  store->SetPhase("s", "exploring", R"({"kind":"explore","total":300})");
  EXPECT_EQ(store->GetSession("s")->job_json, R"({"kind":"explore","total":300})");
  EXPECT_EQ(store->ListSessions().front().job_json, R"({"kind":"explore","total":300})");
  store->SetPhase("s", "idle");
  EXPECT_EQ(store->GetSession("s")->job_json, "");
  { auto fresh = Store::Open(dir_ / "fresh.db"); }
  EXPECT_EQ(SchemaOf(path), SchemaOf(dir_ / "fresh.db"));
}

TEST_F(StoreMigrationTest, Version2SoundsAreRescaledAndInstrumentSnapshotsDropped) {
  const fs::path path = dir_ / "v2.db";
  auto store = Store::Open(path);
  store->CreateSession({"s", "{}", "h", "o", "created", 1, 1});
  store->PutDemonstration({"s", "C:0.5 E:1", R"({"goals":[[1,0,0.5],[0,1,1.005]],"onsets":[0.1,0.6]})", "RIFF"});
  const SampleRow heard{"s", "instrument", 1, R"({"x":0.1,"y":0.02,"sound":[0.25,0.75,2.0],"real_mean":0.5})", 2};
  store->AppendSampleWithSnapshot(heard, SnapshotRow{"s", "instrument", 1, R"({"model":1})", "f1"});
  store->AppendSample({"s", "instrument", 2, R"({"x":0.2})", 3});  // no sound: left as it is
  store->AppendSampleWithSnapshot({"s", "body", 1, R"({"x":0.3})", 4}, SnapshotRow{"s", "body", 1, R"({"model":2})", "f2"});
  store.reset();
  {
    auto raw = sqlite::Database::Open(path, SQLITE_OPEN_READWRITE);
    raw.Exec("PRAGMA user_version = 2");
    raw.Exec("ALTER TABLE sessions DROP COLUMN job_json");  // what version 4 added
  }
  store = Store::Open(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  const auto demo = store->GetDemonstration("s");
  ASSERT_TRUE(demo);
  const auto has = [](const std::string& json, const std::string& part) { return json.find(part) != std::string::npos; };
  EXPECT_TRUE(has(demo->goals_json, "[[1,0,1.5],[0,1,3.015")) << demo->goals_json;
  EXPECT_TRUE(has(demo->goals_json, R"("onsets":[0.1,0.6])")) << demo->goals_json;
  const auto samples = store->Samples("s", "instrument", 0, 10);
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_TRUE(has(samples[0].payload_json, R"("sound":[0.25,0.75,6.0])")) << samples[0].payload_json;
  EXPECT_TRUE(has(samples[0].payload_json, R"("real_mean":0.5)")) << samples[0].payload_json;
  EXPECT_EQ(samples[1].payload_json, R"({"x":0.2})");
  EXPECT_FALSE(store->LatestSnapshot("s", "instrument"));
  ASSERT_TRUE(store->LatestSnapshot("s", "body"));
  EXPECT_EQ(store->LatestSnapshot("s", "body")->state_json, R"({"model":2})");
  EXPECT_TRUE(store->IntegrityCheck());
}

TEST_F(StoreMigrationTest, NewerSchemaIsRefusedAndLeftUntouched) {
  const fs::path path = dir_ / "future.db";
  {
    auto db = sqlite::Database::Open(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
    db.Exec("CREATE TABLE future_things (x INTEGER); INSERT INTO future_things VALUES (42);");
    db.Exec(("PRAGMA user_version = " + std::to_string(kSchemaVersion + 1)).c_str());
  }
  const std::string before = ReadBytes(path);
  try {
    auto store = Store::Open(path);
    FAIL() << "opened a database from a newer schema";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("newer"), std::string::npos) << e.what();
  }
  EXPECT_EQ(ReadBytes(path), before);
  EXPECT_FALSE(fs::exists(dir_ / "future.db-wal"));
  auto db = sqlite::Database::Open(path, SQLITE_OPEN_READONLY);
  EXPECT_EQ(db.QueryText("PRAGMA journal_mode"), "delete");  // not switched to WAL
}

TEST_F(StoreMigrationTest, NegativeSchemaVersionIsRefused) {
  const fs::path path = dir_ / "odd.db";
  {
    auto db = sqlite::Database::Open(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
    db.Exec("PRAGMA user_version = -1");
  }
  const std::string before = ReadBytes(path);
  EXPECT_THROW(Store::Open(path), StoreError);
  EXPECT_EQ(ReadBytes(path), before);
}

TEST_F(StoreMigrationTest, NonDatabaseFileIsRefusedAndLeftUntouched) {
  const fs::path path = dir_ / "notes.txt";
  std::string text;
  for (int i = 0; i < 200; ++i)
    text += "This is a text file, line " + std::to_string(i) + ", not a database.\n";
  WriteBytes(path, text);
  try {
    auto store = Store::Open(path);
    FAIL() << "opened a text file as a database";
  } catch (const StoreError& e) {
    EXPECT_EQ(e.code() & 0xff, SQLITE_NOTADB) << e.what();
    EXPECT_FALSE(e.is_constraint());
    EXPECT_NE(std::string(e.what()).find("notes.txt"), std::string::npos) << "names the file";
  }
  EXPECT_EQ(ReadBytes(path), text);
  EXPECT_FALSE(fs::exists(dir_ / "notes.txt-wal"));
  EXPECT_FALSE(fs::exists(dir_ / "notes.txt-journal"));
}

TEST_F(StoreMigrationTest, UnopenablePathThrows) {
  EXPECT_THROW(Store::Open(dir_ / "no" / "such" / "dir" / "lab.db"), StoreError);
}

}  // namespace
}  // namespace notereach::server::store
