// The rams-server process in one object: opens and migrates the database, binds the port, runs the event loop,
// the writer and the query threads; stop() closes every WebSocket with going_away and drains the writer.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "rams/server/config.hpp"

namespace rams::server {

// The nice value of the query threads (REST handlers, CSV export): above the writer's and the network threads'
// 0, so queries yield the CPU to ingest and live data.
inline constexpr int kQueryThreadNice = 10;

class Server {
 public:
  explicit Server(ServerConfig config);  // throws on a database or bind failure, naming what failed
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  uint16_t port() const;  // the bound port (useful with port 0)
  void start();           // starts the threads and returns
  void stop();            // graceful: close frames, drain the writer; idempotent
  void wait();            // blocks until stop() has finished
  // Loads the TLS certificate and key again from the configured files, after a renewal (rams-server: SIGHUP). New
  // connections get the new pair; open ones keep theirs. A pair that fails the start checks is not taken: the
  // server goes on with the one it had. Returns what was wrong, empty when the new pair is in use.
  std::string reloadTls();

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// Every HTTP route the server answers, as (method, path pattern) e.g. ("GET", "/api/v1/devices/{serial}");
// server/openapi.json documents exactly these (checked by a test).
std::vector<std::pair<std::string, std::string>> httpRoutes();

}  // namespace rams::server
