#include "rams/gateway/status_server.hpp"

#include <boost/asio/as_tuple.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <stdexcept>

#include "rams/host/log.hpp"

namespace rams::gateway {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace {
constexpr auto kNoThrow = asio::as_tuple(asio::use_awaitable);
constexpr std::size_t kMaxConnections = 16;

asio::ip::tcp::endpoint parseListen(const std::string& listen) {
  const auto colon = listen.rfind(':');
  if (colon == std::string::npos) throw std::invalid_argument("status_listen: expected HOST:PORT, got '" + listen + "'");
  std::string host = listen.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  boost::system::error_code error;
  const auto address = asio::ip::make_address(host.empty() ? "127.0.0.1" : host, error);
  if (error) throw std::invalid_argument("status_listen: '" + host + "' is not an IP address");
  unsigned long port = 0;
  try {
    port = std::stoul(listen.substr(colon + 1));
  } catch (...) {
    port = 70000;
  }
  if (port > 65535) throw std::invalid_argument("status_listen: bad port in '" + listen + "'");
  return {address, static_cast<unsigned short>(port)};
}
}  // namespace

StatusServer::StatusServer(asio::io_context& io, const std::string& listen, Provider status, Provider metrics)
    : io_(io), acceptor_(io), status_(std::move(status)), metrics_(std::move(metrics)) {
  const auto endpoint = parseListen(listen);
  acceptor_.open(endpoint.protocol());
  acceptor_.set_option(asio::socket_base::reuse_address(true));
  boost::system::error_code error;
  acceptor_.bind(endpoint, error);
  if (error) throw std::runtime_error("status_listen: cannot bind " + listen + ": " + error.message());
  acceptor_.listen();
}

unsigned short StatusServer::port() const { return acceptor_.local_endpoint().port(); }

void StatusServer::stop() {
  boost::system::error_code ignored;
  acceptor_.close(ignored);
}

asio::awaitable<void> StatusServer::run() {
  host::logInfo("status", "serving /status and /metrics on port " + std::to_string(port()));
  while (acceptor_.is_open()) {
    auto [error, socket] = co_await acceptor_.async_accept(kNoThrow);
    if (error) {
      if (error == asio::error::operation_aborted || !acceptor_.is_open()) break;
      continue;
    }
    if (connections_ >= kMaxConnections) continue;  // socket closes when it goes out of scope
    asio::co_spawn(io_, serve(std::move(socket)), asio::detached);
  }
}

asio::awaitable<void> StatusServer::serve(asio::ip::tcp::socket socket) {
  ++connections_;
  beast::tcp_stream stream(std::move(socket));
  stream.expires_after(std::chrono::seconds(5));
  beast::flat_buffer buffer(8192);
  http::request_parser<http::empty_body> parser;
  parser.header_limit(8192);
  parser.body_limit(0);
  auto [read_error, n] = co_await http::async_read(stream, buffer, parser, kNoThrow);
  if (!read_error) {
    const auto& request = parser.get();
    http::response<http::string_body> response;
    response.version(request.version());
    response.keep_alive(false);
    const std::string target(request.target());
    if (request.method() != http::verb::get) {
      response.result(http::status::method_not_allowed);
      response.set(http::field::content_type, "application/json");
      response.body() = R"({"code":"not_allowed","message":"only GET is served"})";
    } else if (target == "/status") {
      response.result(http::status::ok);
      response.set(http::field::content_type, "application/json");
      response.body() = status_();
    } else if (target == "/metrics") {
      response.result(http::status::ok);
      response.set(http::field::content_type, "text/plain; version=0.0.4");
      response.body() = metrics_();
    } else {
      response.result(http::status::not_found);
      response.set(http::field::content_type, "application/json");
      response.body() = R"({"code":"not_found","message":"try /status or /metrics"})";
    }
    response.prepare_payload();
    co_await http::async_write(stream, response, kNoThrow);
  }
  boost::system::error_code ignored;
  stream.socket().shutdown(asio::ip::tcp::socket::shutdown_both, ignored);
  --connections_;
}

}  // namespace rams::gateway
