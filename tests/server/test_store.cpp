// Storage without the network: schema, exactly-once batch writes, downsampling that keeps extrema exactly.
#include <algorithm>
#include <random>
#include <set>

#include "rams/server/writer.hpp"
#include "rest_json.hpp"
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

class StoreTest : public ::testing::Test {
 protected:
  StoreTest() : db_((dir_.path() / "t.db").string(), Database::Mode::read_write) {
    configureConnection(db_, true);
    migrate(db_);
  }
  TempDir dir_;
  Database db_;
};

TEST_F(StoreTest, MigrationSetsUserVersionAndIsIdempotent) {
  migrate(db_);
  auto& query = db_.cached("PRAGMA user_version");
  ASSERT_TRUE(query.step());
  EXPECT_EQ(query.columnInt(0), kSchemaVersion);
  query.reset();
  auto& mode = db_.cached("PRAGMA journal_mode");
  ASSERT_TRUE(mode.step());
  EXPECT_EQ(mode.columnText(0), "wal");
}

TEST_F(StoreTest, NewerSchemaIsRefused) {
  db_.exec("PRAGMA user_version=99");
  EXPECT_THROW(migrate(db_), SqliteError);
}

TEST_F(StoreTest, BatchWritesAreExactlyOnce) {
  MeasurementColumns columns;
  for (int i = 0; i < 10; ++i) columns.push(1000 + i, 0.1 * i, 0.01, true, 0.0, 0);
  auto first = store::writeBatch(db_, "dev-1", 1, columns, 5);
  EXPECT_EQ(first.inserted, 10);
  EXPECT_FALSE(first.duplicate_batch);
  auto again = store::writeBatch(db_, "dev-1", 1, columns, 6);
  EXPECT_TRUE(again.duplicate_batch);
  EXPECT_EQ(again.inserted, 0);
  EXPECT_EQ(again.committed_seq, 1);
  // A new sequence number whose rows overlap (same device and t_ns) stores only the new rows.
  columns.push(2000, 1.0, 0.01, false, 0.0, 0);
  auto overlap = store::writeBatch(db_, "dev-1", 2, columns, 7);
  EXPECT_EQ(overlap.inserted, 1);
  EXPECT_EQ(overlap.duplicates, 10);
  auto& count = db_.cached("SELECT count(*) FROM measurements");
  ASSERT_TRUE(count.step());
  EXPECT_EQ(count.columnInt(0), 11);
}

TEST_F(StoreTest, SummaryCountsMatchRows) {
  MeasurementColumns columns;
  for (int64_t i = 0; i < 5000; ++i) columns.push(int64_t{7'000'000'000} + i * 1'000'000, std::sin(i * 0.01), 0, 0, 0, 0);
  store::writeBatch(db_, "dev-1", 1, columns, 1);
  for (const int64_t level : {kSummaryFineNs, kSummaryCoarseNs}) {
    auto& query = db_.cached("SELECT sum(n) FROM measurement_summary WHERE level_ns=?");
    query.bind(1, level);
    ASSERT_TRUE(query.step());
    EXPECT_EQ(query.columnInt(0), 5000) << level;
    query.reset();
  }
}

// Brute force over the raw samples: every returned point is a real sample, each bucket holds exactly the minimum
// and maximum of its samples, and the global extrema are present.
void checkDownsampled(const json& out, const std::vector<std::pair<int64_t, double>>& samples, int64_t from, int64_t to,
                      int64_t max_points) {
  ASSERT_TRUE(out["downsampled"].get<bool>());
  const auto& t = out["t_ns"];
  const auto& a = out["angle_rad"];
  ASSERT_EQ(t.size(), a.size());
  EXPECT_LE(static_cast<int64_t>(t.size()), max_points);
  EXPECT_GE(static_cast<int64_t>(t.size()), max_points / 4);
  const int64_t width = out["bucket_ns"].get<int64_t>();
  const int64_t origin = out["origin_ns"].get<int64_t>();
  std::map<int64_t, std::pair<double, double>> expected;  // bucket -> (min, max)
  double global_min = 1e9, global_max = -1e9;
  std::map<int64_t, double> by_time;
  for (const auto& [time, angle] : samples) {
    if (time < from || time > to) continue;
    by_time[time] = angle;
    const int64_t bucket = (time - origin) / width;
    auto [it, inserted] = expected.try_emplace(bucket, angle, angle);
    it->second.first = std::min(it->second.first, angle);
    it->second.second = std::max(it->second.second, angle);
    global_min = std::min(global_min, angle);
    global_max = std::max(global_max, angle);
  }
  std::map<int64_t, std::pair<double, double>> got;
  for (size_t i = 0; i < t.size(); ++i) {
    const int64_t time = t[i].get<int64_t>();
    ASSERT_TRUE(by_time.count(time)) << "point at " << time << " is not a stored sample";
    EXPECT_EQ(by_time[time], a[i].get<double>());
    if (i > 0) {
      EXPECT_LT(t[i - 1].get<int64_t>(), time);
    }
    const int64_t bucket = (time - origin) / width;
    auto [it, inserted] = got.try_emplace(bucket, a[i].get<double>(), a[i].get<double>());
    it->second.first = std::min(it->second.first, a[i].get<double>());
    it->second.second = std::max(it->second.second, a[i].get<double>());
  }
  EXPECT_EQ(got, expected);
  EXPECT_TRUE(std::find(a.begin(), a.end(), json(global_min)) != a.end());
  EXPECT_TRUE(std::find(a.begin(), a.end(), json(global_max)) != a.end());
}

TEST_F(StoreTest, DownsamplingKeepsMinimumAndMaximumOfEveryBucket) {
  std::mt19937_64 random(42);
  std::normal_distribution<double> step(0.0, 0.001);
  std::vector<std::pair<int64_t, double>> samples;
  double angle = 0;
  const int64_t t0 = 1'700'000'000'000'000'000;
  // 120 s at 1 kHz in batches of 500, with a few spikes that a naive decimation would miss.
  uint64_t seq = 0;
  for (int64_t batch = 0; batch < 240; ++batch) {
    MeasurementColumns columns;
    for (int64_t i = 0; i < 500; ++i) {
      const int64_t t = t0 + (batch * 500 + i) * 1'000'000 + 37;
      angle += step(random);
      double value = angle;
      if ((batch * 500 + i) % 9973 == 0) value += 0.5;
      columns.push(t, value, 0, 0, 0, 0);
      samples.emplace_back(t, value);
    }
    store::writeBatch(db_, "dev-1", static_cast<int64_t>(++seq), columns, t0);
  }
  const int64_t id = *store::deviceId(db_, "dev-1");
  // Whole range (summary path), an unaligned sub-range (summary plus raw edges), a short range (raw bucketing).
  const std::vector<std::pair<int64_t, int64_t>> ranges = {{t0, t0 + 120'000'000'000},
                                                           {t0 + 1'234'567'891, t0 + 97'654'321'012},
                                                           {t0 + 5'000'000'000, t0 + 9'500'000'000}};
  for (const auto& [from, to] : ranges) {
    for (const int64_t max_points : {int64_t{200}, int64_t{2000}}) {
      SCOPED_TRACE(std::to_string(from - t0) + ".." + std::to_string(to - t0) + " max " + std::to_string(max_points));
      checkDownsampled(rest::toJson(store::measurements(db_, id, from, to, max_points)), samples, from, to, max_points);
    }
  }
  // Few rows: raw rows with every column.
  const Series raw = store::measurements(db_, id, t0, t0 + 100'000'000, 2000);
  EXPECT_FALSE(raw.downsampled);
  EXPECT_EQ(raw.columns.size(), 100u);
  EXPECT_EQ(raw.columns.sigma_rad.size(), 100u);
  EXPECT_EQ(rest::toJson(raw)["count"].get<int64_t>(), 100);
}

TEST_F(StoreTest, RetentionRemovesOldRowsAndTheirSummaries) {
  MeasurementColumns columns;
  for (int i = 0; i < 1000; ++i) columns.push(int64_t{i} * 100'000'000, 0.0, 0, 0, 0, 0);  // 100 s at 10 Hz
  store::writeBatch(db_, "dev-1", 1, columns, 1);
  EXPECT_EQ(store::applyRetention(db_, 50'000'000'000), 500);
  auto& query = db_.cached("SELECT sum(n) FROM measurement_summary WHERE level_ns=?");
  query.bind(1, kSummaryFineNs);
  ASSERT_TRUE(query.step());
  EXPECT_EQ(query.columnInt(0), 500);
}

TEST_F(StoreTest, BatchAfterAGapIsNotWrittenSoTheCommittedSeqNeverSkipsOne) {
  MeasurementColumns columns;
  for (int i = 0; i < 10; ++i) columns.push(1000 + i, 0.1 * i, 0.01, true, 0.0, 0);
  EXPECT_EQ(store::writeBatch(db_, "dev-1", 1, columns, 5).inserted, 10);
  for (auto& t : columns.t_ns) t += 100;
  const auto gap = store::writeBatch(db_, "dev-1", 3, columns, 6);
  EXPECT_TRUE(gap.gap);
  EXPECT_EQ(gap.inserted, 0);
  EXPECT_EQ(gap.committed_seq, 1);
  auto& count = db_.cached("SELECT count(*), (SELECT last_batch_seq FROM devices WHERE serial='dev-1') FROM measurements");
  ASSERT_TRUE(count.step());
  EXPECT_EQ(count.columnInt(0), 10);
  EXPECT_EQ(count.columnInt(1), 1);
  count.reset();
  // A device's first batch is seq 1 like every other: nothing is taken on trust.
  EXPECT_TRUE(store::writeBatch(db_, "dev-2", 7, columns, 7).gap);
}

TEST(WriterTest, WalStaysWithinAFewMegabytes) {
  TempDir dir;
  const std::string path = (dir.path() / "w.db").string();
  {
    Database db(path, Database::Mode::read_write);
    configureConnection(db, true);
    migrate(db);
  }
  // GIVEN a writer fed like a busy ingest: ~24 MB of rows in jobs of 2000 (a short queue, so short transactions)
  Writer writer(path, 4);
  std::uintmax_t largest_wal = 0;
  int64_t t = 0;
  for (int64_t seq = 1; seq <= 200; ++seq) {
    auto columns = std::make_shared<MeasurementColumns>();
    for (int i = 0; i < 2000; ++i) columns->push(t += 1'000'000, 0.001 * i, 0.01, false, 0.0, 0);
    ASSERT_TRUE(writer.push({[columns, seq](Database& db) { store::writeBatch(db, "dev-W", seq, *columns, 1); }, nullptr},
                            std::chrono::seconds(20)));
    std::error_code error;
    largest_wal = std::max(largest_wal, std::filesystem::file_size(path + "-wal", error) * !error);
  }
  EXPECT_EQ(writer.call<int64_t>([](Database& db) {
    auto& count = db.cached("SELECT count(*) FROM measurements");
    count.step();
    const int64_t n = count.columnInt(0);
    count.reset();
    return n;
  }), 400'000);
  // THEN the WAL never held more than a few MB (wal_autocheckpoint, journal_size_limit)
  EXPECT_GT(largest_wal, 0u);
  EXPECT_LT(largest_wal, std::uintmax_t{6} << 20);
}

TEST(TokenTest, HashIsSaltedSha256AndRolesRank) {
  EXPECT_EQ(hashToken("", "abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(hashToken("ab", "c"), hashToken("", "abc"));  // the salt is a prefix of what is hashed
  EXPECT_NE(hashToken("00", "abc"), hashToken("", "abc"));
  EXPECT_NE(newToken(), newToken());
  EXPECT_TRUE(roleAllows(Role::admin, Role::operator_));
  EXPECT_TRUE(roleAllows(Role::operator_, Role::viewer));
  EXPECT_FALSE(roleAllows(Role::viewer, Role::operator_));
  EXPECT_FALSE(roleAllows(Role::gateway, Role::viewer));
}

TEST_F(StoreTest, TokensAreStoredSaltedAndFoundOnlyByThemselves) {
  // GIVEN the same token added twice (two rows) and a second token
  const std::string token = newToken();
  const std::string other = newToken();
  const int64_t first = store::addToken(db_, "ops", Role::operator_, token, 1);
  store::addToken(db_, "ops-again", Role::operator_, token, 2);
  const int64_t second = store::addToken(db_, "gw-1", Role::gateway, other, 3);
  // THEN no row holds the token, its plain SHA-256, or a hash another row has: every salt is 128 random bits
  auto& rows = db_.cached("SELECT sha256, salt FROM tokens");
  std::set<std::string> hashes;
  std::set<std::string> salts;
  while (rows.step()) {
    const std::string hash = rows.columnText(0);
    EXPECT_EQ(hash.find(token.substr(5)), std::string::npos);
    EXPECT_NE(hash, hashToken("", token));
    EXPECT_NE(hash, hashToken("", other));
    EXPECT_EQ(rows.columnText(1).size(), 32u);
    hashes.insert(hash);
    salts.insert(rows.columnText(1));
  }
  rows.reset();
  EXPECT_EQ(hashes.size(), 3u);
  EXPECT_EQ(salts.size(), 3u);
  // AND each token finds its own row, with its role; a changed or truncated token finds nothing
  auto found = store::findToken(db_, token);
  ASSERT_TRUE(found);
  EXPECT_EQ(found->id, first);
  EXPECT_EQ(found->role, Role::operator_);
  ASSERT_TRUE(store::findToken(db_, other));
  EXPECT_EQ(store::findToken(db_, other)->id, second);
  EXPECT_FALSE(store::findToken(db_, token + "0"));
  EXPECT_FALSE(store::findToken(db_, token.substr(0, token.size() - 1)));
  EXPECT_FALSE(store::findToken(db_, ""));
  // AND a revoked token is not found
  ASSERT_TRUE(store::revokeToken(db_, second));
  EXPECT_FALSE(store::findToken(db_, other));
}

TEST_F(StoreTest, TokensFromBeforeSaltsStillWorkAndAreListedUnsalted) {
  // GIVEN a row as schema v3 stored it: the plain SHA-256, no salt
  const std::string token = newToken();
  db_.cached("INSERT INTO tokens(name, role, sha256, created_ns) VALUES('old', 'viewer', ?, 1)")
      .bind(1, hashToken("", token))
      .run();
  store::addToken(db_, "new", Role::viewer, newToken(), 2);
  // THEN the old token still authenticates, and the list says which rows should be reissued
  auto found = store::findToken(db_, token);
  ASSERT_TRUE(found);
  EXPECT_EQ(found->name, "old");
  const auto list = store::listTokens(db_);
  ASSERT_EQ(list.size(), 2u);
  EXPECT_FALSE(list[0].salted);
  EXPECT_TRUE(list[1].salted);
}

}  // namespace
}  // namespace rams::server::testing
