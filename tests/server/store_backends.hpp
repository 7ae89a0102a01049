// The store tests run on both backends of Store (storage.hpp): TEST_P over a BackendTest, instantiated with
// RAMS_STORE_BACKENDS. PostgreSQL runs in a cluster of the tests' own (pg_cluster.sh): the one ctest started
// for the whole run (RAMS_TEST_PG_URI), else one this process starts on first use and stops at exit; each test
// gets a new database in it. Missing PostgreSQL binaries fail those cases; they are never skipped.
#pragma once
#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "temp_dir.hpp"
#include "storage.hpp"

namespace rams::server::testing {

// A new, migrated store of the backend ("sqlite" or "postgres"); SQLite's file lies in dir.
std::string newStoreLocation(const std::string& backend, const TempDir& dir);
// The PostgreSQL URI of the tests' cluster with its database set to name ("postgres": the maintenance one).
std::string clusterDatabase(const std::string& name);
// The first column of the first row of sql (valid on both backends), read on a connection of its own.
int64_t scalarAt(const std::string& location, const std::string& sql);
std::string textAt(const std::string& location, const std::string& sql);
// Runs sql with one text parameter (SQLite "?", PostgreSQL "$1" are both written "?") on a connection of its own.
void execAt(const std::string& location, const std::string& sql, const std::string& parameter);

class BackendTest : public ::testing::TestWithParam<std::string> {
 protected:
  BackendTest()
      : location_(newStoreLocation(GetParam(), dir_)), db_(openStore(location_, Store::Mode::writer)) {}
  bool postgres() const { return GetParam() == "postgres"; }
  int64_t scalar(const std::string& sql) const { return scalarAt(location_, sql); }
  std::string text(const std::string& sql) const { return textAt(location_, sql); }

  TempDir dir_;
  std::string location_;
  std::unique_ptr<Store> db_;
};

#define RAMS_STORE_BACKENDS(suite)                                                              \
  INSTANTIATE_TEST_SUITE_P(Backends, suite, ::testing::Values("sqlite", "postgres"),             \
                           [](const ::testing::TestParamInfo<std::string>& backend) { return backend.param; })

}  // namespace rams::server::testing
