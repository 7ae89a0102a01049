#include "local_devices.hpp"

#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <optional>
#include <thread>

#include "rams/host/gateway.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "storage.hpp"

namespace rams::server {

namespace {
// A gateway token is named after its gateway id.
constexpr const char* kTokenName = "local";
}

struct LocalDevices::Impl {
  ServerConfig config;
  std::string token;
  boost::asio::io_context io;
  std::optional<host::Gateway> gateway;
  std::thread thread;
  bool stopped = false;
};

LocalDevices::LocalDevices(const ServerConfig& config) : impl_(std::make_unique<Impl>()) {
  impl_->config = config;
  impl_->token = newToken();
  migrateStore(config.databasePath());
  const auto db = openStore(config.databasePath(), Store::Mode::writer);
  for (const auto& token : db->listTokens()) {
    // Also the token earlier versions issued under another name.
    const bool ours = token.name == kTokenName || token.name == "local devices (rams-server --device)";
    if (ours && !token.revoked) db->revokeToken(token.id);
  }
  db->addToken(kTokenName, Role::gateway, impl_->token, nowNs());
}

LocalDevices::~LocalDevices() { stop(); }

void LocalDevices::start(uint16_t server_port) {
  const auto& config = impl_->config;
  host::GatewayConfig local;
  local.uplink.gateway_id = kTokenName;
  local.uplink.token = impl_->token;
  // The server listens on listen_address; loopback of the same family reaches it.
  const bool v6 = config.listen_address.find(':') != std::string::npos;
  std::string url = "ws://";  // appended piecewise: GCC 12 -O3 reports "lit" + std::string&& as a false -Wrestrict
  url += v6 ? "[::1]" : "127.0.0.1";
  url += ':';
  url += std::to_string(server_port);
  url += "/ws/gateway";
  local.uplink.servers = {url};
  local.devices = config.devices;
  local.outbox_path = config.data_dir + "/local-devices-outbox.sqlite";
  local.uplink.reconnect_min = std::chrono::milliseconds(100);
  local.uplink.reconnect_max = std::chrono::milliseconds(2000);
  impl_->gateway.emplace(impl_->io, local);
  impl_->gateway->start();
  impl_->thread = std::thread([impl = impl_.get()] { impl->io.run(); });
  log(LogLevel::info, "local_devices", {{"devices", config.devices}, {"outbox", local.outbox_path}});
}

void LocalDevices::stop() {
  if (impl_->stopped || !impl_->gateway) return;
  impl_->stopped = true;
  auto* impl = impl_.get();
  boost::asio::steady_timer deadline(impl->io);
  boost::asio::post(impl->io, [impl, &deadline] {
    // The gateway flushes its pending measurements into the outbox and closes; if it cannot finish in time the
    // outbox still holds everything for the next start.
    deadline.expires_after(std::chrono::seconds(10));
    deadline.async_wait([impl](const boost::system::error_code& error) {
      if (!error) impl->io.stop();
    });
    impl->gateway->stop([impl] { impl->io.stop(); });
  });
  impl->thread.join();
}

}  // namespace rams::server
