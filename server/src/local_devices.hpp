// rams-server --device PATH (repeatable): a laptop plugged straight into sensors runs the whole dashboard on its
// embedded SQLite. The gateway loop of host/ (rams::host::Gateway, the code rams-gateway runs, over
// rams::host::DeviceLink: decoding, UTC mapping, durable outbox, command routing and timeouts) runs in this
// process on a thread of its own, logging through the server's logger in its format, and streams
// into this server's /ws/gateway over loopback, so a local device behaves exactly like a remote one: same acks,
// exactly-once storage, commands, live data.
#pragma once
#include <cstdint>
#include <memory>

#include "rams/server/config.hpp"

namespace rams::server {

class LocalDevices {
 public:
  // Issues this run's gateway token (revoking the previous run's); call before the Server opens the database.
  explicit LocalDevices(const ServerConfig& config);
  ~LocalDevices();
  LocalDevices(const LocalDevices&) = delete;
  LocalDevices& operator=(const LocalDevices&) = delete;

  void start(uint16_t server_port);  // opens the devices and connects to the server on this port
  void stop();                       // flushes what the devices sent into the server, closes them; idempotent

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rams::server
