// Store figures: ingest through the PostgreSQL backend (Store::writeBatch, the writer's transactions) against raw
// COPY into the same partitioned table in the same run and cluster, and the bytes each measurement row takes on
// PostgreSQL and on SQLite (tables, indexes and min/max summaries together). See bench/README.md, "store".
#include <pqxx/pqxx>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <random>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "pg_store.hpp"
#include "rams/host/options.hpp"
#include "storage.hpp"

using namespace rams::server;

namespace {

struct Plan {
  int64_t rows = 2'000'000;
  int64_t batch_rows = 1000;         // one gateway batch
  int64_t batches_per_transaction = 16;  // jobs the writer groups into one transaction
  int64_t devices = 8;
};

std::string run(const std::string& command) {
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run " + command);
  std::string output;
  char buffer[512];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  if (::pclose(pipe) != 0) throw std::runtime_error(command + " failed: " + output);
  while (!output.empty() && output.back() == '\n') output.pop_back();
  return output.substr(output.rfind('\n') + 1);
}

// Batch k of device d: rows at 1 kHz from 2026-01-01, a random walk of the angle (as a slowly moving surface).
MeasurementColumns batchOf(int64_t d, int64_t k, const Plan& plan) {
  static std::mt19937_64 random(7);
  std::normal_distribution<double> step(0.0, 1e-4);
  MeasurementColumns columns;
  double angle = 0.1 * static_cast<double>(d);
  const int64_t t0 = 1'767'225'600'000'000'000 + k * plan.batch_rows * 1'000'000;
  for (int64_t i = 0; i < plan.batch_rows; ++i) {
    angle += step(random);
    columns.push(t0 + i * 1'000'000, angle, 1e-4, false, 1e-5, 3);
  }
  return columns;
}

// Batches [k0, k1) of every device, as the gateways would send them.
std::vector<std::vector<MeasurementColumns>> batches(const Plan& plan, int64_t k0, int64_t k1) {
  std::vector<std::vector<MeasurementColumns>> data(static_cast<size_t>(plan.devices));
  for (int64_t d = 0; d < plan.devices; ++d) {
    for (int64_t k = k0; k < k1; ++k) data[static_cast<size_t>(d)].push_back(batchOf(d, k, plan));
  }
  return data;
}

// Seconds to store batches [k0, k1) through a Store: every device's batch in turn, batches_per_transaction to a
// transaction, as the writer groups jobs.
double ingest(Store& store, const Plan& plan, const std::string& prefix, int64_t k0, int64_t k1) {
  const auto data = batches(plan, k0, k1);
  const auto start = std::chrono::steady_clock::now();
  int64_t in_transaction = 0, stored = 0;
  store.begin();
  for (int64_t k = k0; k < k1; ++k) {
    for (int64_t d = 0; d < plan.devices; ++d) {
      const auto& columns = data[static_cast<size_t>(d)][static_cast<size_t>(k - k0)];
      stored += store.writeBatch(prefix + std::to_string(d), k + 1, columns, 1).inserted;
      if (++in_transaction == plan.batches_per_transaction) {
        store.commit();
        store.begin();
        in_transaction = 0;
      }
    }
  }
  store.commit();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (stored != (k1 - k0) * plan.devices * plan.batch_rows) throw std::runtime_error("rows lost in ingest");
  return seconds;
}

// Seconds to COPY the same batches into the same table (other device ids), one COPY per batch, the same
// transactions, each field's text made as the backend makes it (pgNumber).
double rawCopy(pqxx::connection& connection, const Plan& plan, int64_t k0, int64_t k1) {
  const auto data = batches(plan, k0, k1);
  const std::vector<std::string> names = {"device_id", "t_ns", "angle_rad", "sigma_rad", "stationary", "bias_radps", "status"};
  const auto start = std::chrono::steady_clock::now();
  int64_t in_transaction = 0;
  auto work = std::make_unique<pqxx::work>(connection);
  for (int64_t k = k0; k < k1; ++k) {
    for (int64_t d = 0; d < plan.devices; ++d) {
      const auto& columns = data[static_cast<size_t>(d)][static_cast<size_t>(k - k0)];
      pqxx::stream_to copy(*work, "measurements", names);
      for (size_t i = 0; i < columns.size(); ++i) {
        copy << std::make_tuple(pgNumber(int64_t{1000 + d}), pgNumber(columns.t_ns[i]),
                                pgNumber(columns.angle_rad[i]), pgNumber(columns.sigma_rad[i]),
                                pgNumber(int64_t{columns.stationary[i]}), pgNumber(columns.bias_radps[i]),
                                pgNumber(int64_t{columns.status[i]}));
      }
      copy.complete();
      if (++in_transaction == plan.batches_per_transaction) {
        work->commit();
        work = std::make_unique<pqxx::work>(connection);
        in_transaction = 0;
      }
    }
  }
  work->commit();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// What a round trip costs on this machine now (a batch takes four statements and a COPY, raw COPY one COPY):
// median and 90th percentile of SELECT 1, in microseconds.
std::pair<double, double> roundTripUs(const std::string& uri) {
  PgDatabase db(uri);
  std::vector<double> us;
  for (int i = 0; i < 400; ++i) {
    const auto start = std::chrono::steady_clock::now();
    db.exec("SELECT 1");
    us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(us.begin(), us.end());
  return {us[us.size() / 2], us[us.size() * 9 / 10]};
}

// Bytes per measurement row the backend stored: the measurement partitions hold the backend's rows and the raw
// COPY's alike (as many of each), the summaries only the backend's.
double pgBytesPerRow(const std::string& uri, int64_t rows_each) {
  pqxx::connection connection(uri);
  pqxx::nontransaction session(connection);
  session.exec("CHECKPOINT");
  const auto sizes = session.exec(
      "SELECT (SELECT coalesce(sum(pg_total_relation_size(inhrelid)), 0) FROM pg_inherits "
      "WHERE inhparent = 'measurements'::regclass), pg_total_relation_size('measurement_summary')")[0];
  return (sizes[0].as<double>() / 2 + sizes[1].as<double>()) / static_cast<double>(rows_each);
}

}  // namespace

int main(int argc, char** argv) {
  Plan plan;
  std::string cluster_script = RAMS_PG_CLUSTER_SCRIPT;
  rams::host::OptionTable table("usage: rams-store-bench [options]\n\n", "");
  table.number<int64_t>("rows", "N", &plan.rows, 10'000, 1'000'000'000, "rows per method (default 2000000)")
      .number<int64_t>("batch", "N", &plan.batch_rows, 1, 100'000, "rows per batch (default 1000)")
      .number<int64_t>("batches-per-transaction", "N", &plan.batches_per_transaction, 1, 100'000,
                       "batches per transaction, as the writer groups them (default 16)")
      .number<int64_t>("devices", "N", &plan.devices, 1, 10'000, "devices (default 8)");
  const auto parsed = table.parse(std::vector<std::string>(argv + 1, argv + argc));
  if (!parsed) {
    std::cerr << parsed.error() << "\n";
    return 2;
  }
  if (*parsed) {
    std::cout << table.help();
    return 0;
  }
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("rams-store-bench-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string cluster = (dir / "pg").string();
  int status = 0;
  try {
    // A durable cluster (fsync on, synchronous commit), unlike the tests' own.
    const std::string base = run("PG_CLUSTER_DURABLE=1 " + cluster_script + " start " + cluster);
    {
      PgDatabase admin(base);
      admin.exec("CREATE DATABASE bench");
    }
    const std::string uri = base.substr(0, base.find("/postgres?") + 1) + "bench" + base.substr(base.find('?'));
    migrateStore(uri);
    const int64_t batches_per_device = plan.rows / plan.batch_rows / plan.devices;
    const int64_t rows = batches_per_device * plan.devices * plan.batch_rows;
    constexpr int64_t kRounds = 8;
    double pg_rate = 0, copy_rate = 0;
    double pg_bytes_per_row = 0;
    std::pair<double, double> round_trip;
    {
      // The two methods take turns in rounds, so the machine's other load and the table's growth weigh on both
      // alike: every round stores the next slice of batches each way.
      auto store = openStore(uri, Store::Mode::writer);
      pqxx::connection copier(uri);
      round_trip = roundTripUs(uri);
      double pg_seconds = 0, copy_seconds = 0;
      for (int64_t round = 0; round < kRounds; ++round) {
        const int64_t k0 = batches_per_device * round / kRounds, k1 = batches_per_device * (round + 1) / kRounds;
        pg_seconds += ingest(*store, plan, "pg-", k0, k1);
        copy_seconds += rawCopy(copier, plan, k0, k1);
      }
      pg_rate = static_cast<double>(rows) / pg_seconds;
      copy_rate = static_cast<double>(rows) / copy_seconds;
      pg_bytes_per_row = pgBytesPerRow(uri, rows);
    }
    const std::string sqlite_path = (dir / "bench.db").string();
    migrateStore(sqlite_path);
    double sqlite_rate = 0;
    {
      auto store = openStore(sqlite_path, Store::Mode::writer);
      sqlite_rate = static_cast<double>(rows) / ingest(*store, plan, "sq-", 0, batches_per_device);
    }
    {
      Database db(sqlite_path, Database::Mode::read_write);
      db.exec("PRAGMA wal_checkpoint(TRUNCATE)");
    }
    const auto sqlite_bytes = static_cast<int64_t>(std::filesystem::file_size(sqlite_path));
    std::printf("| store figure (%lld rows, %lld devices, batches of %lld, %lld per transaction) | value |\n|---|---|\n",
                static_cast<long long>(rows), static_cast<long long>(plan.devices),
                static_cast<long long>(plan.batch_rows), static_cast<long long>(plan.batches_per_transaction));
    std::printf("| ingest through the PostgreSQL backend | %.0f rows/s |\n", pg_rate);
    std::printf("| raw COPY into the same table, same run | %.0f rows/s |\n", copy_rate);
    std::printf("| backend / raw COPY | %.2f |\n", pg_rate / copy_rate);
    std::printf("| PostgreSQL round trip (SELECT 1) median / p90, before the ingest | %.0f / %.0f us |\n",
                round_trip.first, round_trip.second);
    std::printf("| ingest through the SQLite backend | %.0f rows/s |\n", sqlite_rate);
    std::printf("| PostgreSQL bytes per measurement row (partitions + summary) | %.1f B |\n",
                pg_bytes_per_row);
    std::printf("| SQLite bytes per measurement row (file) | %.1f B |\n",
                static_cast<double>(sqlite_bytes) / static_cast<double>(rows));
  } catch (const std::exception& error) {
    std::cerr << "rams-store-bench: " << error.what() << "\n";
    status = 1;
  }
  try {
    run(cluster_script + " stop " + cluster);
  } catch (const std::exception& error) {
    std::cerr << "rams-store-bench: " << error.what() << "\n";
  }
  std::filesystem::remove_all(dir);
  return status;
}
