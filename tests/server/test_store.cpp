// Storage without the network, on both backends (store_backends.hpp): schema, exactly-once batch writes (also
// from two connections at once, as two instances), downsampling that keeps extrema exactly.
#include <algorithm>
#include <barrier>
#include <bit>
#include <random>
#include <set>
#include <thread>

#include "pg_store.hpp"
#include "rams/server/writer.hpp"
#include "rest_json.hpp"
#include "store_backends.hpp"

namespace rams::server::testing {
namespace {

using nlohmann::json;

using StoreTest = BackendTest;

TEST_P(StoreTest, MigrationSetsTheSchemaVersionAndIsIdempotent) {
  migrateStore(location_);
  if (postgres()) {
    EXPECT_EQ(postgresSchemaVersion(location_), kPgSchemaVersion);
    EXPECT_EQ(scalar("SELECT count(*) FROM pg_partitioned_table WHERE partrelid = 'measurements'::regclass"), 1);
    return;
  }
  EXPECT_EQ(scalar("PRAGMA user_version"), kSchemaVersion);
  Database db(location_, Database::Mode::read_only);
  auto& mode = db.cached("PRAGMA journal_mode");
  ASSERT_TRUE(mode.step());
  EXPECT_EQ(mode.columnText(0), "wal");
}

TEST_P(StoreTest, NewerSchemaIsRefused) {
  db_.reset();
  if (postgres()) {
    PgDatabase(location_).exec("UPDATE schema_version SET version = 99");
  } else {
    Database(location_, Database::Mode::read_write).exec("PRAGMA user_version=99");
  }
  try {
    migrateStore(location_);
    ADD_FAILURE() << "a newer schema was accepted";
  } catch (const std::exception& error) {
    EXPECT_NE(std::string(error.what()).find("newer than this server understands"), std::string::npos) << error.what();
  }
}

TEST_P(StoreTest, GivenADatabaseFromBeforeStreamsWhenMigratedThenEachDevicesCommittedSeqIsItsGatewaysStream) {
  MeasurementColumns columns;
  for (int i = 0; i < 10; ++i) columns.push(1000 + i, 0.1 * i, 0.01, true, 0.0, 0);
  for (int64_t seq = 1; seq <= 3; ++seq) {
    db_->writeBatch("dev-1", seq, columns, 5, "gw-1");
    for (auto& t : columns.t_ns) t += 100;
  }
  db_.reset();
  // GIVEN the schema as it was before batch_streams: the committed seq in the device's row only
  const std::string before = "DROP TABLE batch_streams";
  if (postgres()) {
    PgDatabase(location_).exec(before + "; UPDATE schema_version SET version = " + std::to_string(kPgSchemaVersion - 1));
  } else {
    Database(location_, Database::Mode::read_write).exec(before + "; PRAGMA user_version=" + std::to_string(kSchemaVersion - 1));
  }
  migrateStore(location_);
  EXPECT_EQ(scalar("SELECT s.last_batch_seq FROM batch_streams s JOIN devices d ON d.id = s.device_id "
                   "WHERE d.serial='dev-1' AND s.gateway_id='gw-1'"), 3);
  EXPECT_EQ(scalar("SELECT count(*) FROM batch_streams"), 1);
}

TEST_P(StoreTest, BatchWritesAreExactlyOnce) {
  MeasurementColumns columns;
  for (int i = 0; i < 10; ++i) columns.push(1000 + i, 0.1 * i, 0.01, true, 0.0, 0);
  auto first = db_->writeBatch("dev-1", 1, columns, 5);
  EXPECT_EQ(first.inserted, 10);
  EXPECT_FALSE(first.duplicate_batch);
  auto again = db_->writeBatch("dev-1", 1, columns, 6);
  EXPECT_TRUE(again.duplicate_batch);
  EXPECT_EQ(again.inserted, 0);
  EXPECT_EQ(again.committed_seq, 1);
  // A new sequence number whose rows overlap (same device and t_ns) stores only the new rows.
  columns.push(2000, 1.0, 0.01, false, 0.0, 0);
  auto overlap = db_->writeBatch("dev-1", 2, columns, 7);
  EXPECT_EQ(overlap.inserted, 1);
  EXPECT_EQ(overlap.duplicates, 10);
  EXPECT_EQ(scalar("SELECT count(*) FROM measurements"), 11);
}

// A stored batch records the gateway it came from in the device update it makes anyway (what deviceSeen did in
// two more statements); "" leaves the stored gateway, and a duplicate or a gap changes nothing.
TEST_P(StoreTest, AStoredBatchRecordsItsGatewayInItsOwnDeviceUpdate) {
  MeasurementColumns columns;
  for (int i = 0; i < 10; ++i) columns.push(1000 + i, 0.1 * i, 0.01, true, 0.0, 0);
  const auto gateway = [&] { return text("SELECT gateway_id FROM devices WHERE serial = 'dev-g'"); };
  const auto seen = [&] { return scalar("SELECT last_seen_ns FROM devices WHERE serial = 'dev-g'"); };
  ASSERT_EQ(db_->writeBatch("dev-g", 1, columns, 5, "gw-1").inserted, 10);
  EXPECT_EQ(gateway(), "gw-1");
  EXPECT_EQ(seen(), 5);
  columns.push(2000, 1.0, 0.01, false, 0.0, 0);
  ASSERT_FALSE(db_->writeBatch("dev-g", 1, columns, 7, "gw-2").duplicate_batch);  // gw-2's stream starts
  EXPECT_EQ(gateway(), "gw-2");
  EXPECT_EQ(seen(), 7);
  ASSERT_TRUE(db_->writeBatch("dev-g", 1, columns, 9, "gw-2").duplicate_batch);
  ASSERT_TRUE(db_->writeBatch("dev-g", 9, columns, 9, "gw-2").gap);
  EXPECT_EQ(gateway(), "gw-2");
  EXPECT_EQ(seen(), 7);
  columns.push(3000, 1.0, 0.01, false, 0.0, 0);
  ASSERT_EQ(db_->writeBatch("dev-g", 1, columns, 8).inserted, 1);  // no gateway named: the device's stays
  EXPECT_EQ(gateway(), "gw-2");
  EXPECT_EQ(seen(), 8);
}

// The values come back bit for bit, through the PostgreSQL backend's COPY text too: the shortest decimal that
// reads back as the same double, for the extremes of the range and values with no short decimal form. (-0.0 is
// left out: SQLite stores a REAL with an integer value as an integer, so it reads back as 0.0.)
TEST_P(StoreTest, StoredValuesReadBackExactly) {
  const std::vector<double> values = {0.1, 1.0 / 3.0, 5e-324, 2.2250738585072014e-308, -1.7976931348623157e308,
                                      6.283185307179586, -1e-300, 123456.789, 0.30000000000000004, -2.5e-5};
  MeasurementColumns columns;
  for (size_t i = 0; i < values.size(); ++i) {
    columns.push(1000 + static_cast<int64_t>(i), values[i], values[values.size() - 1 - i], i % 2 == 0,
                 -values[i], static_cast<uint16_t>(i * 7000));
  }
  ASSERT_EQ(db_->writeBatch("dev-exact", 1, columns, 5).inserted, static_cast<int64_t>(values.size()));
  std::vector<MeasurementRow> rows;
  db_->forEachMeasurement(*db_->deviceId("dev-exact"), 0, 1'000'000, [&](const MeasurementRow& row) {
    rows.push_back(row);
    return true;
  });
  ASSERT_EQ(rows.size(), values.size());
  const auto bits = [](double value) { return std::bit_cast<uint64_t>(value); };
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i].t_ns, columns.t_ns[i]);
    EXPECT_EQ(bits(rows[i].angle_rad), bits(columns.angle_rad[i])) << "angle " << i;
    EXPECT_EQ(bits(rows[i].sigma_rad), bits(columns.sigma_rad[i])) << "sigma " << i;
    EXPECT_EQ(rows[i].stationary, static_cast<int64_t>(columns.stationary[i])) << i;
    EXPECT_EQ(bits(rows[i].bias_radps), bits(columns.bias_radps[i])) << "bias " << i;
    EXPECT_EQ(rows[i].status, static_cast<int64_t>(columns.status[i])) << i;
  }
}

TEST_P(StoreTest, SummaryCountsMatchRows) {
  MeasurementColumns columns;
  for (int64_t i = 0; i < 5000; ++i) columns.push(int64_t{7'000'000'000} + i * 1'000'000, std::sin(i * 0.01), 0, 0, 0, 0);
  db_->writeBatch("dev-1", 1, columns, 1);
  for (const int64_t level : {kSummaryFineNs, kSummaryCoarseNs}) {
    EXPECT_EQ(scalar("SELECT sum(n) FROM measurement_summary WHERE level_ns=" + std::to_string(level)), 5000) << level;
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

TEST_P(StoreTest, DownsamplingKeepsMinimumAndMaximumOfEveryBucket) {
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
    db_->writeBatch("dev-1", static_cast<int64_t>(++seq), columns, t0);
  }
  const int64_t id = *db_->deviceId("dev-1");
  // Whole range (summary path), an unaligned sub-range (summary plus raw edges), a short range (raw bucketing).
  const std::vector<std::pair<int64_t, int64_t>> ranges = {{t0, t0 + 120'000'000'000},
                                                           {t0 + 1'234'567'891, t0 + 97'654'321'012},
                                                           {t0 + 5'000'000'000, t0 + 9'500'000'000}};
  for (const auto& [from, to] : ranges) {
    for (const int64_t max_points : {int64_t{200}, int64_t{2000}}) {
      SCOPED_TRACE(std::to_string(from - t0) + ".." + std::to_string(to - t0) + " max " + std::to_string(max_points));
      checkDownsampled(rest::toJson(db_->measurements(id, from, to, max_points)), samples, from, to, max_points);
    }
  }
  // Few rows: raw rows with every column.
  const Series raw = db_->measurements(id, t0, t0 + 100'000'000, 2000);
  EXPECT_FALSE(raw.downsampled);
  EXPECT_EQ(raw.columns.size(), 100u);
  EXPECT_EQ(raw.columns.sigma_rad.size(), 100u);
  EXPECT_EQ(rest::toJson(raw)["count"].get<int64_t>(), 100);
}

TEST_P(StoreTest, RetentionRemovesOldRowsAndTheirSummaries) {
  // 50 s at 10 Hz at the start of UTC day 0 and again of day 1; the cutoff 25 s into day 1.
  MeasurementColumns columns;
  for (const int64_t day : {int64_t{0}, kDayNs}) {
    for (int i = 0; i < 500; ++i) columns.push(day + int64_t{i} * 100'000'000, 0.0, 0, 0, 0, 0);
  }
  db_->writeBatch("dev-1", 1, columns, 1);
  const auto fine = [&] {
    return scalar("SELECT sum(n) FROM measurement_summary WHERE level_ns=" + std::to_string(kSummaryFineNs));
  };
  if (postgres()) {
    // Whole days: day 0 is dropped with its partition, day 1 stays whole.
    EXPECT_EQ(scalar("SELECT count(*) FROM pg_inherits WHERE inhparent = 'measurements'::regclass"), 2);
    EXPECT_EQ(db_->applyRetention(kDayNs + 25'000'000'000), 500);
    EXPECT_EQ(fine(), 500);
    EXPECT_EQ(scalar("SELECT count(*) FROM pg_inherits WHERE inhparent = 'measurements'::regclass"), 1);
    EXPECT_EQ(scalar("SELECT count(*) FROM measurements"), 500);
    // And a batch into the dropped day makes its partition again.
    MeasurementColumns late;
    late.push(10, 0.0, 0, 0, 0, 0);
    EXPECT_EQ(db_->writeBatch("dev-1", 2, late, 2).inserted, 1);
  } else {
    EXPECT_EQ(db_->applyRetention(kDayNs + 25'000'000'000), 750);
    EXPECT_EQ(fine(), 250);
  }
}

// Two connections stand for two instances that both received the same batch (a gateway failed over with it in
// flight): each stores it in a transaction of its own at the same moment; it is stored once, and the one that
// came second sees it as already committed.
TEST_P(StoreTest, TheSameBatchFromTwoInstancesAtOnceIsStoredOnce) {
  MeasurementColumns columns;
  for (int i = 0; i < 2000; ++i) columns.push(int64_t{5'000'000'000} + i * 1'000'000, 0.001 * i, 0.01, false, 0.0, 0);
  db_->writeBatch("dev-X", 1, columns, 1);
  for (auto& t : columns.t_ns) t += 10'000'000'000;
  for (int round = 0; round < 5; ++round) {
    const int64_t seq = 2 + round;
    for (auto& t : columns.t_ns) t += 10'000'000'000;
    std::barrier start(2);
    BatchOutcome outcomes[2];
    auto instance = [&](int which) {
      auto store = openStore(location_, Store::Mode::writer);
      start.arrive_and_wait();
      store->begin();
      outcomes[which] = store->writeBatch("dev-X", seq, columns, 2);
      store->commit();
    };
    std::thread a(instance, 0), b(instance, 1);
    a.join();
    b.join();
    EXPECT_NE(outcomes[0].duplicate_batch, outcomes[1].duplicate_batch) << "round " << round;
    EXPECT_EQ(outcomes[0].inserted + outcomes[1].inserted, 2000) << "round " << round;
    EXPECT_EQ(outcomes[0].committed_seq, seq);
    EXPECT_EQ(outcomes[1].committed_seq, seq);
  }
  EXPECT_EQ(scalar("SELECT count(*) FROM measurements"), 2000 * 6);
  EXPECT_EQ(scalar("SELECT last_batch_seq FROM devices WHERE serial='dev-X'"), 6);
  EXPECT_EQ(scalar("SELECT sum(n) FROM measurement_summary WHERE level_ns=" + std::to_string(kSummaryCoarseNs)), 2000 * 6);
}

// PostgreSQL COPYs a batch whose times increase and are new, and inserts anything else row by row, skipping
// what is stored: both ways must store the same rows and summaries as SQLite.
TEST_P(StoreTest, GivenRepeatedOrInterleavedTimesWhenStoredThenEveryNewRowIsStoredOnceWithItsSummary) {
  MeasurementColumns first;
  for (int i = 0; i < 10; ++i) first.push(1000 + 2 * i, 0.1 * i, 0.01, true, 0.0, 0);  // even times
  EXPECT_EQ(db_->writeBatch("dev-1", 1, first, 1).inserted, 10);
  // WHEN a batch interleaves the stored times (odd ones, inside the stored range, none equal)
  MeasurementColumns interleaved;
  for (int i = 0; i < 10; ++i) interleaved.push(1001 + 2 * i, -0.1 * i, 0.01, false, 0.0, 0);
  const auto second = db_->writeBatch("dev-1", 2, interleaved, 2);
  EXPECT_EQ(second.inserted, 10);
  EXPECT_EQ(second.duplicates, 0);
  // WHEN a batch repeats a time inside itself and runs backwards
  MeasurementColumns repeated;
  for (const int64_t t : {5003, 5001, 5002, 5002, 5001}) repeated.push(t, 0.5, 0.01, false, 0.0, 0);
  const auto third = db_->writeBatch("dev-1", 3, repeated, 3);
  EXPECT_EQ(third.inserted, 3);
  EXPECT_EQ(third.duplicates, 2);
  // THEN every distinct time is stored once, and the summaries count exactly those rows
  EXPECT_EQ(scalar("SELECT count(*) FROM measurements"), 23);
  EXPECT_EQ(scalar("SELECT count(DISTINCT t_ns) FROM measurements"), 23);
  EXPECT_EQ(scalar("SELECT sum(n) FROM measurement_summary WHERE level_ns=" + std::to_string(kSummaryFineNs)), 23);
  EXPECT_EQ(scalar("SELECT count(*) FROM measurements WHERE angle_rad < 0"), 9);
}

TEST_P(StoreTest, BatchAfterAGapIsNotWrittenSoTheCommittedSeqNeverSkipsOne) {
  MeasurementColumns columns;
  for (int i = 0; i < 10; ++i) columns.push(1000 + i, 0.1 * i, 0.01, true, 0.0, 0);
  EXPECT_EQ(db_->writeBatch("dev-1", 1, columns, 5).inserted, 10);
  for (auto& t : columns.t_ns) t += 100;
  const auto gap = db_->writeBatch("dev-1", 3, columns, 6);
  EXPECT_TRUE(gap.gap);
  EXPECT_EQ(gap.inserted, 0);
  EXPECT_EQ(gap.committed_seq, 1);
  EXPECT_EQ(scalar("SELECT count(*) FROM measurements"), 10);
  EXPECT_EQ(scalar("SELECT last_batch_seq FROM devices WHERE serial='dev-1'"), 1);
}

// Seqs are numbered per gateway: a device's batches from two gateways are two streams, each exactly once.
TEST_P(StoreTest, GivenADeviceWhoseGatewayChangedThenEachGatewaysStreamIsExactlyOnceOnItsOwn) {
  MeasurementColumns columns;
  for (int i = 0; i < 10; ++i) columns.push(1000 + i, 0.1 * i, 0.01, true, 0.0, 0);
  for (int64_t seq = 1; seq <= 3; ++seq) {
    EXPECT_EQ(db_->writeBatch("dev-1", seq, columns, 5, "gw-1").committed_seq, seq);
    for (auto& t : columns.t_ns) t += 100;
  }
  // WHEN the other gateway sends its seq 1 and 2
  const auto first = db_->writeBatch("dev-1", 1, columns, 6, "gw-2");
  // THEN it is written, not taken for gw-1's seq 1, and is no loss
  EXPECT_FALSE(first.duplicate_batch);
  EXPECT_EQ(first.inserted, 10);
  EXPECT_EQ(first.lost_before, 0);
  EXPECT_TRUE(db_->writeBatch("dev-1", 1, columns, 6, "gw-2").duplicate_batch);
  for (auto& t : columns.t_ns) t += 100;
  EXPECT_TRUE(db_->writeBatch("dev-1", 3, columns, 7, "gw-2").gap);
  EXPECT_EQ(db_->writeBatch("dev-1", 2, columns, 7, "gw-2").committed_seq, 2);
  // AND gw-1's stream is where it was
  EXPECT_TRUE(db_->writeBatch("dev-1", 3, columns, 8, "gw-1").duplicate_batch);
  EXPECT_TRUE(db_->writeBatch("dev-1", 5, columns, 8, "gw-1").gap);
  EXPECT_EQ(scalar("SELECT count(*) FROM measurements"), 50);
  EXPECT_EQ(scalar("SELECT s.last_batch_seq FROM batch_streams s JOIN devices d ON d.id = s.device_id "
                   "WHERE d.serial='dev-1' AND s.gateway_id='gw-1'"), 3);
  EXPECT_EQ(scalar("SELECT last_batch_seq FROM devices WHERE serial='dev-1'"), 2);
  EXPECT_EQ(scalar("SELECT count(*) FROM events WHERE kind='batches_lost'"), 0);
}

// A database that holds nothing of a stream (new, or restored from before it) cannot have the batches before the
// gateway's oldest: the first one it sees starts the stream, and the loss is an event of the same transaction.
TEST_P(StoreTest, GivenAStreamTheDatabaseNeverHeldThenItsFirstBatchStartsItAndTheBatchesBeforeAreRecordedLost) {
  MeasurementColumns columns;
  for (int i = 0; i < 10; ++i) columns.push(1000 + i, 0.1 * i, 0.01, true, 0.0, 0);
  const auto first = db_->writeBatch("dev-2", 7, columns, 7, "gw-1");
  EXPECT_FALSE(first.gap);
  EXPECT_EQ(first.inserted, 10);
  EXPECT_EQ(first.lost_before, 6);
  EXPECT_EQ(first.committed_seq, 7);
  EXPECT_EQ(scalar("SELECT count(*) FROM events WHERE kind='batches_lost' AND device_serial='dev-2'"), 1);
  for (auto& t : columns.t_ns) t += 100;
  const auto next = db_->writeBatch("dev-2", 8, columns, 8, "gw-1");
  EXPECT_EQ(next.lost_before, 0);
  EXPECT_EQ(next.committed_seq, 8);
  EXPECT_TRUE(db_->writeBatch("dev-2", 10, columns, 9, "gw-1").gap);
  EXPECT_EQ(scalar("SELECT count(*) FROM events WHERE kind='batches_lost'"), 1);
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
    ASSERT_TRUE(writer.push({[columns, seq](Store& db) { db.writeBatch("dev-W", seq, *columns, 1); }, nullptr},
                            std::chrono::seconds(20)));
    std::error_code error;
    largest_wal = std::max(largest_wal, std::filesystem::file_size(path + "-wal", error) * !error);
  }
  writer.stop();
  EXPECT_EQ(scalarAt(path, "SELECT count(*) FROM measurements"), 400'000);
  // THEN the WAL never held more than a few MB (wal_autocheckpoint, journal_size_limit)
  EXPECT_GT(largest_wal, 0u);
  EXPECT_LT(largest_wal, std::uintmax_t{6} << 20);
}

TEST(PgSqlTest, SqlitePlaceholdersAndInsertOrIgnoreBecomePostgres) {
  EXPECT_EQ(toPostgresSql("SELECT a FROM t WHERE b=? AND c=?"), "SELECT a FROM t WHERE b=$1 AND c=$2");
  // Numbered ones keep their number; a bare one after them takes the next after the highest (SQLite's rule).
  EXPECT_EQ(toPostgresSql("UPDATE t SET a=?2, b=?1 WHERE c=?"), "UPDATE t SET a=$2, b=$1 WHERE c=$3");
  // Inside quotes a '?' is text (JSON paths, literals).
  EXPECT_EQ(toPostgresSql("SELECT '?x' FROM t WHERE a=?"), "SELECT '?x' FROM t WHERE a=$1");
  EXPECT_EQ(toPostgresSql("INSERT OR IGNORE INTO t(a) VALUES(?)"), "INSERT INTO t(a) VALUES($1) ON CONFLICT DO NOTHING");
}

TEST(StorageLocationTest, TheBackendFollowsTheLocationAndLogsHideThePassword) {
  EXPECT_TRUE(isPostgresLocation("postgresql://rams@db/rams"));
  EXPECT_TRUE(isPostgresLocation("postgres://rams@db/rams"));
  EXPECT_FALSE(isPostgresLocation("/var/lib/rams/rams.db"));
  EXPECT_FALSE(isPostgresLocation("postgresql.db"));
  EXPECT_EQ(locationForLog("postgresql://rams:s3cret@db:5432/rams?sslmode=require"),
            "postgresql://rams:***@db:5432/rams?sslmode=require");
  EXPECT_EQ(locationForLog("postgresql://rams@db/rams"), "postgresql://rams@db/rams");
  EXPECT_EQ(locationForLog("/var/lib/rams/rams.db"), "/var/lib/rams/rams.db");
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

TEST_P(StoreTest, ACommandsPhasesOnlyMoveOnAndItsFirstFinalStateStands) {
  // GIVEN a command that went pending -> sent -> acknowledged (its holder's phases)
  const int64_t id = db_->insertCommand("dev-1", "zero", json::object(), "alice", 1000, 1);
  db_->updateCommand(id, "sent", "", "", 2);
  db_->updateCommand(id, "acknowledged", "ok", "", 3);
  // WHEN its requester's pending is written only now THEN it does not move the command back
  db_->updateCommand(id, "pending", "", "", 3);
  EXPECT_EQ(db_->command(id)->state, "acknowledged");
  db_->updateCommand(id, "done", "ok", "", 3);
  // WHEN another instance, which waited for it in vain, times it out afterwards
  db_->updateCommand(id, "timed_out", "no_response", "the holder reported no final result in time", 4);
  // THEN the first final state stands, with its time
  const auto row = db_->command(id);
  ASSERT_TRUE(row);
  EXPECT_EQ(row->state, "done");
  EXPECT_EQ(row->code, "ok");
  EXPECT_EQ(row->updated_ns, 3);
  // and a phase that moves on is written, also one skipping a step
  const int64_t other = db_->insertCommand("dev-1", "zero", json::object(), "alice", 1000, 5);
  db_->updateCommand(other, "acknowledged", "", "", 6);
  EXPECT_EQ(db_->command(other)->state, "acknowledged");
  EXPECT_THROW(db_->updateCommand(other, "finished", "", "", 7), std::exception);  // not a phase
}

TEST_P(StoreTest, TokensAreStoredSaltedAndFoundOnlyByThemselves) {
  // GIVEN the same token added twice (two rows) and a second token
  const std::string token = newToken();
  const std::string other = newToken();
  const int64_t first = db_->addToken("ops", Role::operator_, token, 1);
  db_->addToken("ops-again", Role::operator_, token, 2);
  const int64_t second = db_->addToken("gw-1", Role::gateway, other, 3);
  // THEN no row holds the token, its plain SHA-256, or a hash another row has: every salt is 128 random bits
  std::set<std::string> hashes;
  std::set<std::string> salts;
  for (int64_t id = first; id <= second; ++id) {
    const std::string hash = text("SELECT sha256 FROM tokens WHERE id=" + std::to_string(id));
    const std::string salt = text("SELECT salt FROM tokens WHERE id=" + std::to_string(id));
    EXPECT_EQ(hash.find(token.substr(5)), std::string::npos);
    EXPECT_NE(hash, hashToken("", token));
    EXPECT_NE(hash, hashToken("", other));
    EXPECT_EQ(salt.size(), 32u);
    hashes.insert(hash);
    salts.insert(salt);
  }
  EXPECT_EQ(hashes.size(), 3u);
  EXPECT_EQ(salts.size(), 3u);
  // AND each token finds its own row, with its role; a changed or truncated token finds nothing
  auto found = db_->findToken(token);
  ASSERT_TRUE(found);
  EXPECT_EQ(found->id, first);
  EXPECT_EQ(found->role, Role::operator_);
  ASSERT_TRUE(db_->findToken(other));
  EXPECT_EQ(db_->findToken(other)->id, second);
  EXPECT_FALSE(db_->findToken(token + "0"));
  EXPECT_FALSE(db_->findToken(token.substr(0, token.size() - 1)));
  EXPECT_FALSE(db_->findToken(""));
  // AND a revoked token is not found
  ASSERT_TRUE(db_->revokeToken(second));
  EXPECT_FALSE(db_->findToken(other));
}

TEST_P(StoreTest, TokensFromBeforeSaltsStillWorkAndAreListedUnsalted) {
  // GIVEN a row as schema v3 stored it: the plain SHA-256, no salt
  const std::string token = newToken();
  execAt(location_, "INSERT INTO tokens(name, role, sha256, created_ns) VALUES('old', 'viewer', ?, 1)", hashToken("", token));
  db_->addToken("new", Role::viewer, newToken(), 2);
  // THEN the old token still authenticates, and the list says which rows should be reissued
  auto found = db_->findToken(token);
  ASSERT_TRUE(found);
  EXPECT_EQ(found->name, "old");
  const auto list = db_->listTokens();
  ASSERT_EQ(list.size(), 2u);
  EXPECT_FALSE(list[0].salted);
  EXPECT_TRUE(list[1].salted);
}

RAMS_STORE_BACKENDS(StoreTest);

}  // namespace
}  // namespace rams::server::testing
