// A PostgreSQL store whose connection the server ends (a restart, a failover, an administrator): the statement
// that finds it fails, the next one outside a transaction connects again, and nothing half-written survives.
#include <thread>

#include "pg_store.hpp"
#include "store_backends.hpp"
#include "token_cache.hpp"

// A lost connection makes libpqxx 6.4 leak a PGresult: suppressed for LeakSanitizer in
// server/src/sanitizer_suppressions.cpp, linked into this binary.

namespace rams::server::testing {
namespace {

// Ends every other connection to the store's database, as a restarted server would.
void endOtherConnections(const std::string& location) {
  PgDatabase admin(location);
  admin.exec("SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
             "WHERE datname = current_database() AND pid <> pg_backend_pid()");
}

MeasurementColumns rowsFrom(int64_t t0, int n) {
  MeasurementColumns columns;
  for (int i = 0; i < n; ++i) columns.push(t0 + i * 1'000'000, 0.001 * i, 0.01, false, 0.0, 0);
  return columns;
}

TEST(PgConnection, GivenTheServerEndedTheConnectionWhenTheNextStatementsRunThenOneFailsAndTheNextReconnects) {
  TempDir dir;
  const std::string location = newStoreLocation("postgres", dir);
  auto reader = openStore(location, Store::Mode::reader);
  auto writer = openStore(location, Store::Mode::writer);
  writer->ensureDevice("dev-1", 1);  // prepares its statements on the first connection
  ASSERT_EQ(reader->listDevices().size(), 1u);
  // GIVEN both connections ended by the server
  endOtherConnections(location);
  // WHEN the next statements run: the first of each connection fails, naming the lost connection
  EXPECT_ANY_THROW(reader->listDevices());
  EXPECT_ANY_THROW(writer->ensureDevice("dev-2", 2));
  // THEN the following ones reconnect at once, with statements prepared again and the reader still read-only
  EXPECT_NO_THROW(writer->ensureDevice("dev-2", 2));
  EXPECT_EQ(reader->listDevices().size(), 2u);
  EXPECT_ANY_THROW(reader->renameDevice("dev-1", "not allowed on a reader"));
}

TEST(PgConnection, GivenTheConnectionLostInsideATransactionWhenTheBatchIsWrittenAgainThenItIsStoredOnce) {
  TempDir dir;
  const std::string location = newStoreLocation("postgres", dir);
  auto writer = openStore(location, Store::Mode::writer);
  writer->begin();
  EXPECT_EQ(writer->writeBatch("dev-1", 1, rowsFrom(1'000'000'000, 500), 1).inserted, 500);
  // GIVEN the connection lost before the commit
  endOtherConnections(location);
  EXPECT_ANY_THROW(writer->commit());
  writer->rollback();  // what the writer does after a failed transaction; nothing left to send
  EXPECT_EQ(scalarAt(location, "SELECT count(*) FROM measurements"), 0);
  // WHEN the gateway's resend of the same batch arrives
  writer->begin();
  const auto again = writer->writeBatch("dev-1", 1, rowsFrom(1'000'000'000, 500), 2);
  writer->commit();
  // THEN it is a new batch (the lost one never committed), stored once, and the next one follows it
  EXPECT_FALSE(again.duplicate_batch);
  EXPECT_EQ(again.inserted, 500);
  writer->begin();
  EXPECT_EQ(writer->writeBatch("dev-1", 2, rowsFrom(2'000'000'000, 500), 3).inserted, 500);
  writer->commit();
  EXPECT_EQ(scalarAt(location, "SELECT count(*) FROM measurements"), 1000);
  EXPECT_EQ(scalarAt(location, "SELECT last_batch_seq FROM devices WHERE serial='dev-1'"), 2);
}

TEST(PgConnection, GivenNoServerWhenReconnectingThenAttemptsAreAtLeastTheIntervalApart) {
  TempDir dir;
  const std::string location = newStoreLocation("postgres", dir);
  auto writer = openStore(location, Store::Mode::writer);
  writer->ensureDevice("dev-1", 1);
  endOtherConnections(location);
  EXPECT_ANY_THROW(writer->ensureDevice("dev-1", 2));  // finds the connection lost
  // The database is gone too, so the reconnect fails; the attempt right after it is refused without trying.
  {
    const std::string name = textAt(location, "SELECT current_database()");
    PgDatabase(clusterDatabase("postgres")).exec("DROP DATABASE " + name + " WITH (FORCE)");
  }
  const auto start = std::chrono::steady_clock::now();
  try {
    writer->ensureDevice("dev-1", 3);
    ADD_FAILURE() << "a dropped database accepted a statement";
  } catch (const std::exception& error) {
    EXPECT_NE(std::string(error.what()).find("cannot reconnect to PostgreSQL"), std::string::npos) << error.what();
  }
  try {
    writer->ensureDevice("dev-1", 4);
    ADD_FAILURE() << "a second attempt ran within the reconnect interval";
  } catch (const std::exception& error) {
    EXPECT_NE(std::string(error.what()).find("next attempt is at most 1 s away"), std::string::npos) << error.what();
  }
  EXPECT_LT(std::chrono::steady_clock::now() - start, PgDatabase::kReconnectInterval);
}

TEST(PgConnection, GivenTheDatabaseAwayWhenATokenIsCheckedThenOnlyOneItConfirmedBeforeIsAccepted) {
  TempDir dir;
  const std::string location = newStoreLocation("postgres", dir);
  auto writer = openStore(location, Store::Mode::writer);
  const std::string known = newToken(), revoked = newToken(), unknown = newToken();
  writer->addToken("op", Role::operator_, known, 1);
  const int64_t revoked_id = writer->addToken("old", Role::viewer, revoked, 1);
  auto reader = openStore(location, Store::Mode::reader);
  TokenCache tokens;
  // GIVEN a token the database confirmed, and one it confirmed and then saw revoked
  ASSERT_TRUE(tokens.find(*reader, known));
  ASSERT_TRUE(tokens.find(*reader, revoked));
  writer->revokeToken(revoked_id);
  EXPECT_FALSE(tokens.find(*reader, revoked));
  // WHEN the database cannot be reached
  endOtherConnections(location);
  const std::string name = textAt(location, "SELECT current_database()");
  PgDatabase(clusterDatabase("postgres")).exec("DROP DATABASE " + name + " WITH (FORCE)");
  // THEN the confirmed token is still accepted, from memory; the revoked and the unknown get the store's error
  const auto remembered = tokens.find(*reader, known);
  ASSERT_TRUE(remembered);
  EXPECT_EQ(remembered->name, "op");
  EXPECT_EQ(remembered->role, Role::operator_);
  EXPECT_EQ(tokens.fallbacks(), 1u);
  std::this_thread::sleep_for(PgDatabase::kReconnectInterval);
  EXPECT_THROW(tokens.find(*reader, revoked), std::exception);
  std::this_thread::sleep_for(PgDatabase::kReconnectInterval);
  EXPECT_THROW(tokens.find(*reader, unknown), std::exception);
  EXPECT_EQ(tokens.fallbacks(), 1u);
}

}  // namespace
}  // namespace rams::server::testing
