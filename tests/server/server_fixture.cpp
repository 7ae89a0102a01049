// The Beast side of server_fixture.hpp, compiled once.
#include "server_fixture.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <random>
#include <thread>

#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "clients.hpp"

namespace rams::server::testing {

using namespace clients;

namespace clients {

http::request<http::string_body> makeRequest(const std::string& method, const std::string& target,
                                             const std::string& body, const std::string& token) {
  http::request<http::string_body> request;
  request.method_string(method);
  request.target(target);
  request.version(11);
  request.set(http::field::host, "127.0.0.1");
  if (!token.empty()) request.set(http::field::authorization, "Bearer " + token);
  if (!body.empty()) {
    request.set(http::field::content_type, "application/json");
    request.body() = body;
  }
  request.prepare_payload();
  return request;
}

void runUntil(net::io_context& io, const bool& done, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  io.restart();
  while (!done && std::chrono::steady_clock::now() < deadline) {
    io.run_one_for(std::chrono::milliseconds(20));
    if (io.stopped()) io.restart();
  }
}

}  // namespace clients

HttpResult httpRequest(uint16_t port, const std::string& method, const std::string& target, const std::string& body,
                       const std::string& token, std::chrono::seconds timeout) {
  net::io_context io;
  beast::tcp_stream stream(io);
  return clients::exchange(io, stream, port, clients::makeRequest(method, target, body, token), timeout, nullptr);
}

RawResult rawExchange(uint16_t port, const std::string& bytes, std::chrono::milliseconds timeout) {
  net::io_context io;
  beast::tcp_stream stream(io);
  RawResult result;
  const auto start = std::chrono::steady_clock::now();
  stream.expires_after(timeout);
  std::array<char, 4096> chunk;
  std::function<void()> readMore = [&] {
    stream.async_read_some(net::buffer(chunk), [&](beast::error_code error, size_t n) {
      result.received.append(chunk.data(), n);
      if (error) {
        result.closed_by_server = error != beast::error::timeout;
        return;
      }
      readMore();
    });
  };
  stream.async_connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port), [&](beast::error_code error) {
    if (error) return;
    result.connected = true;
    net::async_write(stream, net::buffer(bytes), [&](beast::error_code e, size_t) {
      if (!e) readMore();
    });
  });
  io.run();
  result.elapsed = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - start);
  return result;
}

RawSocket::RawSocket(uint16_t port, From from) {
  if (from == kAttacker) {
    fd_ = ::socket(AF_INET6, SOCK_STREAM, 0);
    sockaddr_in6 address{};
    address.sin6_family = AF_INET6;
    address.sin6_port = htons(port);
    address.sin6_addr = in6addr_loopback;
    connected_ = fd_ >= 0 && ::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  } else {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(port);
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = fd_ >= 0 && ::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  }
}

RawSocket::~RawSocket() {
  if (fd_ >= 0) ::close(fd_);
}

bool RawSocket::send(const std::string& bytes) {
  return ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(bytes.size());
}

bool RawSocket::closedByServer() {
  char chunk[4096];
  for (;;) {
    const ssize_t n = ::recv(fd_, chunk, sizeof chunk, MSG_DONTWAIT);
    if (n > 0) continue;
    if (n == 0) return true;
    return errno != EAGAIN && errno != EWOULDBLOCK;
  }
}

std::optional<std::chrono::milliseconds> RawSocket::waitClosed(std::chrono::milliseconds timeout) {
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < timeout) {
    if (closedByServer()) {
      return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - start);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return std::nullopt;
}

bool makeTestCertificates(const std::filesystem::path& dir) {
  const std::string script =
      "cd '" + dir.string() + "' && "
      "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout ca.key -out ca.pem"
      " -days 2 -subj /CN=rams-test-ca && "
      "openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout server.key -out server.csr"
      " -subj /CN=127.0.0.1 && "
      "printf 'subjectAltName=IP:127.0.0.1,DNS:localhost\\n' > ext.cnf && "
      "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem -days 2"
      " -extfile ext.cnf && "
      // A renewal from another CA: ca2.pem issued server2.pem (key server2.key).
      "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout ca2.key -out ca2.pem"
      " -days 2 -subj /CN=rams-test-ca-2 && "
      "openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout server2.key -out server2.csr"
      " -subj /CN=127.0.0.1 && "
      "openssl x509 -req -in server2.csr -CA ca2.pem -CAkey ca2.key -CAcreateserial -out server2.pem -days 2"
      " -extfile ext.cnf && "
      "openssl genpkey -algorithm ec -pkeyopt ec_paramgen_curve:prime256v1 -out other.key && "
      // openssl x509 takes no past dates; openssl ca does, with a minimal CA configuration.
      "touch index.txt && echo 01 > serial && "
      "printf '[ca]\\ndefault_ca=d\\n[d]\\ndatabase=index.txt\\nnew_certs_dir=.\\nserial=serial\\n"
      "default_md=sha256\\npolicy=p\\n[p]\\ncommonName=supplied\\n' > ca.cnf && "
      "openssl ca -batch -config ca.cnf -cert ca.pem -keyfile ca.key -in server.csr -out expired.pem"
      " -startdate 20200101000000Z -enddate 20200102000000Z -notext";
  return std::system((script + " > openssl.log 2>&1").c_str()) == 0;
}

HttpResult get(uint16_t port, const std::string& target, const std::string& token) {
  return httpRequest(port, "GET", target, "", token);
}

double metricValue(const std::string& text, const std::string& name) {
  const std::string key = "\n" + name + " ";
  const auto at = text.find(key);
  if (at == std::string::npos) return -1;
  return std::stod(text.substr(at + key.size()));
}

WsClient::WsClient(uint16_t port, const std::string& target) {
  auto impl = std::make_unique<WsImpl<beast::tcp_stream>>();
  impl->connect(port, "127.0.0.1", target, nullptr);
  impl_ = std::move(impl);
}

WsClient::~WsClient() = default;

bool WsClient::connected() const { return !impl_->error; }

bool WsClient::write(const std::string& text, bool binary) {
  bool done = false;
  beast::error_code result;
  impl_->asyncWrite(text, [&](beast::error_code error) {
    result = error;
    done = true;
  }, binary);
  impl_->runUntil(done, std::chrono::seconds(10));
  return done && !result;
}

std::optional<std::string> WsClient::read(std::chrono::milliseconds timeout) {
  auto& impl = *impl_;
  if (!impl.pending_read) {
    impl.pending_read = true;
    impl.read_done = false;
    impl.buffer.clear();
    impl.asyncRead([&impl](beast::error_code error) {
      impl.read_error = error;
      impl.read_done = true;
    });
  }
  impl.runUntil(impl.read_done, timeout);
  if (!impl.read_done) return std::nullopt;
  impl.pending_read = false;
  if (impl.read_error) {
    impl.error = impl.read_error;
    return std::nullopt;
  }
  return beast::buffers_to_string(impl.buffer.data());
}

std::optional<pj::Message> WsClient::readMessage(std::chrono::milliseconds timeout) {
  auto text = read(timeout);
  if (!text) return std::nullopt;
  auto parsed = pj::parseMessage(*text);
  if (auto* message = std::get_if<pj::Message>(&parsed)) return *message;
  return std::nullopt;
}

unsigned WsClient::closeCode() const { return impl_->closeCode(); }
std::string WsClient::closeReason() const { return impl_->closeReason(); }

ServerConfig ServerFixture::makeConfig() {
  ServerConfig config;
  config.listen_address = "127.0.0.1";
  config.port = 0;
  config.data_dir = (dir_.path() / "data").string();
  config.web_root = (dir_.path() / "web").string();
  config.log_level = "warn";
  config.stale_alarm_s = 0;  // test data is often from long ago: no data_stale alarms unless a test asks for them
  // Most tests read without a token; the secure defaults themselves are tested from ServerConfig{}.
  config.anonymous_viewer = true;
  configure(config);
  return config;
}

void ServerFixture::startServer() {
  std::filesystem::create_directories(dir_.path() / "data");
  std::filesystem::create_directories(dir_.path() / "web");
  const ServerConfig config = makeConfig();
  database_path_ = config.databasePath();
  if (gateway_token_.empty()) {
    Database db(config.databasePath(), Database::Mode::read_write);
    configureConnection(db, true);
    migrate(db);
    auto add = [&](Role role, const std::string& name) {
      const std::string token = newToken();
      store::addToken(db, name, role, token, nowNs());
      return token;
    };
    gateway_token_ = add(Role::gateway, "gw-1");
    gateway_tokens_["gw-1"] = gateway_token_;
    operator_token_ = add(Role::operator_, "alice");
    admin_token_ = add(Role::admin, "root");
    viewer_token_ = add(Role::viewer, "bob");
  }
  server_ = std::make_unique<Server>(config);
  server_->start();
  port_ = server_->port();
}

void ServerFixture::restartServer() {
  server_.reset();
  startServer();
}

std::string ServerFixture::gatewayToken(const std::string& id) {
  if (const auto it = gateway_tokens_.find(id); it != gateway_tokens_.end()) return it->second;
  Database db(database_path_, Database::Mode::read_write);
  configureConnection(db, true);
  const std::string token = newToken();
  store::addToken(db, id, Role::gateway, token, nowNs());
  return gateway_tokens_[id] = token;
}

std::unique_ptr<WsClient> ServerFixture::connectGateway(const std::string& id) {
  auto client = std::make_unique<WsClient>(port_, "/ws/gateway");
  EXPECT_TRUE(client->connected());
  pj::GatewayHello hello;
  hello.gateway_id = id;
  hello.token = gatewayToken(id);
  hello.software_version = "test-gateway";
  EXPECT_TRUE(client->send(hello));
  auto welcome = client->readMessage();
  EXPECT_TRUE(welcome && std::holds_alternative<pj::Welcome>(*welcome));
  return client;
}

pj::MeasurementBatch ServerFixture::makeBatch(const std::string& device, uint64_t seq, int64_t t0_ns, size_t count,
                                              int64_t step_ns) {
  pj::MeasurementBatch batch;
  batch.device = device;
  batch.seq = seq;
  for (size_t i = 0; i < count; ++i) {
    const int64_t t = t0_ns + static_cast<int64_t>(i) * step_ns;
    batch.samples.push(t, std::sin(static_cast<double>(t) * 1e-9), 1e-4, i % 2 == 0, 1e-5, 0);
  }
  return batch;
}

bool ServerFixture::waitAck(WsClient& client, const std::string& device, uint64_t seq, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    auto message = client.readMessage(
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
    if (!message) return false;
    if (auto* ack = std::get_if<pj::Ack>(&*message); ack && ack->device == device && ack->seq >= seq) return true;
  }
  return false;
}

int64_t ServerFixture::storedRows(const std::string& device) {
  // From the database itself: a query through REST is capped at --max-points.
  Database db(database_path_, Database::Mode::read_only);
  configureConnection(db, false);
  auto& id = db.cached("SELECT id FROM devices WHERE serial=?");
  id.bind(1, device);
  if (!id.step()) return -1;
  const int64_t device_id = id.columnInt(0);
  id.reset();
  auto& count = db.cached("SELECT count(*) FROM measurements WHERE device_id=?");
  count.bind(1, device_id);
  count.step();
  return count.columnInt(0);
}

}  // namespace rams::server::testing
