#pragma once
// Minimal HTTP endpoint for operators: GET /status (JSON) and GET /metrics (Prometheus text). Meant for a
// loopback address; one request per connection, small bounded requests, 5 s deadline per connection.
#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <functional>
#include <optional>
#include <string>

namespace rams::gateway {

class StatusServer {
 public:
  using Provider = std::function<std::string()>;
  /// Binds HOST:PORT (port 0 = ephemeral) or throws with a sentence naming the problem.
  StatusServer(boost::asio::io_context& io, const std::string& listen, Provider status, Provider metrics);
  boost::asio::awaitable<void> run();
  void stop();
  unsigned short port() const;

 private:
  boost::asio::awaitable<void> serve(boost::asio::ip::tcp::socket socket);

  boost::asio::io_context& io_;
  boost::asio::ip::tcp::acceptor acceptor_;
  Provider status_;
  Provider metrics_;
  std::size_t connections_ = 0;
};

}  // namespace rams::gateway
