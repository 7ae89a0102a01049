// A real rams-server in-process on 127.0.0.1:<free port> with a temporary data directory, plus small clients
// (HTTP, WebSocket) whose every wait has a deadline. Only declarations here: the Beast client code is compiled
// once, in server_fixture.cpp (the rams_server_test_support library), so test files stay cheap to compile.
#pragma once
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "rams/proto/json/codec.hpp"
#include "rams/server/config.hpp"
#include "rams/server/log.hpp"
#include "rams/server/server.hpp"
#include "rams/server/store.hpp"
#include "temp_dir.hpp"

namespace rams::server::testing {

namespace pj = rams::proto::json;
using nlohmann::json;

struct HttpResult {
  unsigned status = 0;  // 0 = no complete response before the deadline
  std::string body;
  std::string content_type;
  std::string cache_control;
  bool chunked = false;
  json parsed() const { return json::parse(body, nullptr, false); }
};

// One request on a fresh connection; method as in HTTP ("GET", "POST", "PATCH", "DELETE", "PUT", ...).
HttpResult httpRequest(uint16_t port, const std::string& method, const std::string& target, const std::string& body = "",
                       const std::string& token = "", std::chrono::seconds timeout = std::chrono::seconds(20));
HttpResult get(uint16_t port, const std::string& target, const std::string& token = "");
// Value of an unlabelled Prometheus metric in a /metrics answer, or -1 when absent.
double metricValue(const std::string& text, const std::string& name);

// TLS as a client: trusts only ca_file (PEM) and verifies that the server's certificate names host.
struct TlsClient {
  std::string ca_file;
  std::string host = "127.0.0.1";
};
HttpResult httpsRequest(const TlsClient& tls, uint16_t port, const std::string& method, const std::string& target,
                        const std::string& body = "", const std::string& token = "",
                        std::chrono::seconds timeout = std::chrono::seconds(20));

// Sends bytes on a fresh TCP connection (no TLS, no HTTP framing), then collects what comes back until the
// server closes the connection or the deadline passes.
struct RawResult {
  bool connected = false;
  std::string received;
  bool closed_by_server = false;  // false: still open at the deadline
  std::chrono::milliseconds elapsed{0};
};
RawResult rawExchange(uint16_t port, const std::string& bytes, std::chrono::milliseconds timeout);

// A plain TCP socket held open (idle sockets, slowloris, clients that never read), POSIX calls only.
class RawSocket {
 public:
  // The address the test clients use (127.0.0.1), or ::1 for an attacker the per-address cap must tell apart
  // (the server then has to listen on ::).
  enum From { kHonest, kAttacker };
  RawSocket(uint16_t port, From from = kHonest);
  ~RawSocket();
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;

  bool connected() const { return connected_; }
  bool send(const std::string& bytes);
  // True once the server has closed (or reset) the connection; does not wait. Data the server sent is skipped.
  bool closedByServer();
  // Waits up to timeout for the server to close the connection; returns how long it took, or nullopt.
  std::optional<std::chrono::milliseconds> waitClosed(std::chrono::milliseconds timeout);

 private:
  int fd_ = -1;
  bool connected_ = false;
};

// With the openssl command-line tool in dir: ca.pem (+ ca.key); server.pem/server.key for IP 127.0.0.1 and DNS
// localhost signed by it; expired.pem (same key, valid only on 2020-01-01); other.key (matches nothing).
// Returns false (see dir/openssl.log) when openssl fails.
bool makeTestCertificates(const std::filesystem::path& dir);

// Synchronous-looking WebSocket client; read() gives up after a deadline.
class WsClient {
 public:
  WsClient(uint16_t port, const std::string& target);
  WsClient(uint16_t port, const std::string& target, const TlsClient& tls);  // wss://
  ~WsClient();
  WsClient(const WsClient&) = delete;
  WsClient& operator=(const WsClient&) = delete;
  bool connected() const;

  bool write(const std::string& text, bool binary = false);  // binary: as a binary frame
  template <class T>
  bool send(const T& message) {
    return write(pj::serialize(message));
  }
  // Next text message, or nullopt on close/error/deadline (after a deadline the client is unusable).
  std::optional<std::string> read(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000));
  // Next message parsed by the protocol library (nullopt when nothing valid arrived).
  std::optional<pj::Message> readMessage(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000));
  // Numeric WebSocket close code the peer sent (0 when none).
  unsigned closeCode() const;
  std::string closeReason() const;  // the reason text of the peer's close frame

  struct Impl;  // clients.hpp

 private:
  std::unique_ptr<Impl> impl_;
};

// Server with a gateway token, an operator token, an admin token and a viewer token.
class ServerFixture : public ::testing::Test {
 protected:
  void SetUp() override { startServer(); }
  void TearDown() override { server_.reset(); }

  ServerConfig makeConfig();
  virtual void configure(ServerConfig&) {}
  void startServer();
  void restartServer();

  // A connected, welcomed gateway.
  std::unique_ptr<WsClient> connectGateway(const std::string& id = "gw-1");
  // The token of gateway id (a gateway token speaks for the id it is named after), created on first use.
  std::string gatewayToken(const std::string& id);
  static pj::MeasurementBatch makeBatch(const std::string& device, uint64_t seq, int64_t t0_ns, size_t count,
                                        int64_t step_ns = 1'000'000);
  // Reads until an ack for the device with at least seq arrives.
  static bool waitAck(WsClient& client, const std::string& device, uint64_t seq,
                      std::chrono::milliseconds timeout = std::chrono::milliseconds(10000));
  int64_t storedRows(const std::string& device);  // rows in the database, -1 when the device is unknown

  TempDir dir_;
  std::string database_path_;
  std::unique_ptr<Server> server_;
  uint16_t port_ = 0;
  std::string gateway_token_, operator_token_, admin_token_, viewer_token_;  // gateway_token_: of "gw-1"
  std::map<std::string, std::string> gateway_tokens_;
};

}  // namespace rams::server::testing
