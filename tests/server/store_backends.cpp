#include "store_backends.hpp"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <unistd.h>
#include <mutex>
#include <stdexcept>

#include "rams/server/pg_database.hpp"
#include "rams/server/sqlite.hpp"

namespace rams::server::testing {

namespace {
// Runs pg_cluster.sh and returns what it printed (its last line), throwing with its output when it fails.
std::string runCluster(const std::string& action, const std::string& dir) {
  const std::string command = std::string(RAMS_PG_CLUSTER_SCRIPT) + " " + action + " " + dir + " 2>&1";
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run " + command);
  std::string output;
  char buffer[512];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  if (::pclose(pipe) != 0) throw std::runtime_error("pg_cluster.sh " + action + " failed: " + output);
  while (!output.empty() && output.back() == '\n') output.pop_back();
  return output.substr(output.rfind('\n') + 1);
}

// A cluster this process started (no ctest fixture): stopped and removed at exit, failed tests or not.
struct OwnCluster {
  std::string dir, uri;
  OwnCluster() : dir(std::filesystem::temp_directory_path() / std::string("rams-pg-").append(std::to_string(::getpid()))) {
    uri = runCluster("start", dir);
  }
  ~OwnCluster() {
    try {
      runCluster("stop", dir);
    } catch (const std::exception&) {
      // Exit goes on; the directory names the process for whoever cleans up.
    }
  }
};

const std::string& clusterUri() {
  static const std::string uri = [] {
    if (const char* given = std::getenv("RAMS_TEST_PG_URI"); given && *given) return std::string(given);
    static OwnCluster own;
    return own.uri;
  }();
  return uri;
}

}  // namespace

static std::string withDatabase(const std::string& uri, const std::string& name) {
  // postgresql:///postgres?host=...: the database is the path between "//" + host and '?'.
  const size_t slash = uri.find('/', uri.find("//") + 2);
  const size_t query = uri.find('?', slash);
  return uri.substr(0, slash + 1) + name + (query == std::string::npos ? "" : uri.substr(query));
}

std::string clusterDatabase(const std::string& name) { return withDatabase(clusterUri(), name); }

std::string newStoreLocation(const std::string& backend, const TempDir& dir) {
  std::string location;
  if (backend == "sqlite") {
    location = (dir.path() / "t.db").string();
  } else if (backend == "postgres") {
    static std::atomic<int> counter{0};
    // Appended piece by piece: GCC 12 at -O3 reports a false -Wrestrict for "literal" + std::string&&.
    std::string name = "t";
    name.append(std::to_string(::getpid())).append("_").append(std::to_string(counter++));
    PgDatabase admin(clusterUri());
    admin.exec("CREATE DATABASE " + name);
    location = withDatabase(clusterUri(), name);
  } else {
    throw std::invalid_argument("unknown store backend '" + backend + "' (sqlite or postgres)");
  }
  migrateStore(location);
  return location;
}

namespace {
template <class Read>
auto firstValue(const std::string& location, const std::string& sql, Read read) {
  const auto on = [&](auto& db) {
    auto& query = db.cached(sql);
    if (!query.step()) throw std::runtime_error("no row from: " + sql);
    auto value = read(query);
    query.reset();
    return value;
  };
  if (isPostgresLocation(location)) {
    PgDatabase db(location);
    return on(db);
  }
  Database db(location, Database::Mode::read_only);
  return on(db);
}
}  // namespace

int64_t scalarAt(const std::string& location, const std::string& sql) {
  return firstValue(location, sql, [](auto& query) { return query.columnInt(0); });
}

std::string textAt(const std::string& location, const std::string& sql) {
  return firstValue(location, sql, [](auto& query) { return query.columnText(0); });
}

void execAt(const std::string& location, const std::string& sql, const std::string& parameter) {
  if (isPostgresLocation(location)) {
    PgDatabase db(location);
    db.cached(sql).bind(1, parameter).run();
    return;
  }
  Database db(location, Database::Mode::read_write);
  db.cached(sql).bind(1, parameter).run();
}

}  // namespace rams::server::testing
