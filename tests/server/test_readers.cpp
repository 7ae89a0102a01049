// Database readers are leased per request (and per CSV chunk) with a deadline: downloads whose clients stall
// hold no reader, so REST and gateway authentication keep working.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

using namespace std::chrono_literals;
constexpr int64_t kT0 = 1'765'000'000'000'000'000;

class ReaderTest : public ServerFixture {};

TEST_F(ReaderTest, StalledCsvDownloadsHoldNoReader) {
  // 300,000 rows: about 30 MB of CSV, far more than the socket buffers of a client that never reads.
  auto gateway = connectGateway();
  for (uint64_t seq = 1; seq <= 150; ++seq) {
    ASSERT_TRUE(gateway->send(makeBatch("dev-1", seq, kT0 + static_cast<int64_t>(seq) * 10'000'000'000, 2000)));
  }
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 150, 60000ms));
  // More stalled downloads than there are readers (2 query threads, 2 network threads + 1 before).
  std::vector<std::unique_ptr<RawSocket>> stalled;
  for (int i = 0; i < 6; ++i) {
    stalled.push_back(std::make_unique<RawSocket>(port_));
    ASSERT_TRUE(stalled.back()->send("GET /api/v1/devices/dev-1/export.csv?from_ns=0&to_ns=4000000000000000000 HTTP/1.1\r\n"
                                     "Host: 127.0.0.1\r\nAuthorization: Bearer " + viewer_token_ + "\r\n\r\n"));
  }
  std::this_thread::sleep_for(1500ms);  // every download has filled its socket buffers and waits on its client
  const auto start = std::chrono::steady_clock::now();
  const auto devices = httpRequest(port_, "GET", "/api/v1/devices", "", viewer_token_, 10s);
  EXPECT_EQ(devices.status, 200u) << devices.body;
  EXPECT_LT(std::chrono::steady_clock::now() - start, 2s);
  auto second = connectGateway("gw-2");  // its token check and welcome read the database too
  ASSERT_TRUE(second->send(makeBatch("dev-2", 1, kT0, 10)));
  EXPECT_TRUE(waitAck(*second, "dev-2", 1, 5000ms));
  EXPECT_LT(std::chrono::steady_clock::now() - start, 4s);
}

TEST_F(ReaderTest, APagedExportHasEveryRowOnceInOrder) {
  auto gateway = connectGateway();
  for (uint64_t seq = 1; seq <= 10; ++seq) {
    ASSERT_TRUE(gateway->send(makeBatch("dev-1", seq, kT0 + static_cast<int64_t>(seq) * 10'000'000'000, 2000)));
  }
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 10));
  // 20,000 rows: about 30 chunks of 64 KiB, each from a reader leased for it alone.
  const auto csv = get(port_, "/api/v1/devices/dev-1/export.csv?from_ns=0&to_ns=4000000000000000000", viewer_token_);
  ASSERT_EQ(csv.status, 200u);
  int64_t rows = 0, last_t = 0;
  bool ordered = true;
  size_t at = csv.body.find('\n') + 1;  // after the header
  while (at < csv.body.size()) {
    const size_t end = csv.body.find('\n', at);
    const size_t comma = csv.body.find(',', at);
    const int64_t t = std::strtoll(csv.body.c_str() + comma + 1, nullptr, 10);
    ordered = ordered && t > last_t;
    last_t = t;
    ++rows;
    at = end + 1;
  }
  EXPECT_EQ(rows, 20'000);
  EXPECT_TRUE(ordered);
}

// The nice value of each of this process's threads (field 19 of /proc/self/task/TID/stat).
std::vector<int> threadNiceValues() {
  std::vector<int> out;
  for (const auto& task : std::filesystem::directory_iterator("/proc/self/task")) {
    std::ifstream file(task.path() / "stat");
    std::string stat((std::istreambuf_iterator<char>(file)), {});
    const size_t after_name = stat.rfind(')');  // the thread's name may hold spaces
    if (after_name == std::string::npos) continue;
    std::istringstream fields(stat.substr(after_name + 2));
    std::string field;
    for (int i = 3; i <= 19 && fields >> field; ++i) {
      if (i == 19) out.push_back(std::stoi(field));
    }
  }
  return out;
}

TEST_F(ReaderTest, QueryThreadsYieldTheCpuToIngestAndLiveData) {
  // GIVEN a running server with its query threads (the fixture's --reader-threads)
  // THEN exactly that many threads run at the lower priority; the writer and the network threads keep 0, so a
  // viewer that keeps every query thread busy cannot take the CPU from ingest
  const auto nice = threadNiceValues();
  EXPECT_EQ(std::count(nice.begin(), nice.end(), kQueryThreadNice), static_cast<long>(makeConfig().reader_threads));
  EXPECT_GT(std::count(nice.begin(), nice.end(), 0), 2);
}

}  // namespace
}  // namespace rams::server::testing
