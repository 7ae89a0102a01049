// rams-gateway: relays RAMS devices to the server through a durable outbox. See --help and gateway/README.md.
#include <csignal>
#include <cstdio>
#include <exception>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <optional>

#include "rams/gateway/options.hpp"
#include "rams/gateway/status_server.hpp"
#include "rams/host/gateway.hpp"
#include "rams/host/log.hpp"

int main(int argc, char** argv) {
  using namespace rams::gateway;
  using namespace rams::host;
  const auto options = parseOptions(argc, argv);
  if (!options) {
    std::fprintf(stderr, "rams-gateway: %s\n", options.error().c_str());
    return 2;
  }
  if (options->help) {
    std::fputs(optionHelp().c_str(), stdout);
    return 0;
  }
  const GatewayConfig& config = options->config;
  std::signal(SIGPIPE, SIG_IGN);
  // A file size limit (ulimit -f) must show up as a failed outbox write, counted as a drop, not kill the gateway.
  std::signal(SIGXFSZ, SIG_IGN);
  try {
    boost::asio::io_context io(1);
    Gateway gateway(io, config);
    std::optional<StatusServer> status;
    if (!config.status_listen.empty()) {
      status.emplace(io, config.status_listen, [&] { return gateway.statusJson(); },
                     [&] { return gateway.metricsText(); });
      boost::asio::co_spawn(io, status->run(), boost::asio::detached);
    }
    boost::asio::signal_set signals(io, SIGINT, SIGTERM);
    boost::asio::steady_timer shutdown_deadline(io);
    signals.async_wait([&](const boost::system::error_code& error, int signal) {
      if (error) return;
      logInfo("main", std::string("signal ") + (signal == SIGINT ? "SIGINT" : "SIGTERM") + ": shutting down");
      gateway.stop([&] {
        shutdown_deadline.cancel();
        if (status) status->stop();
      });
      // Whatever has not finished closing by then (a stuck server close handshake) is abandoned.
      shutdown_deadline.expires_after(std::chrono::seconds(5));
      shutdown_deadline.async_wait([&](const boost::system::error_code& timer_error) {
        if (timer_error) return;
        logWarning("main", "shutdown took longer than 5 s; abandoning what is still open");
        io.stop();
      });
    });
    logInfo("main", "rams-gateway " + config.uplink.gateway_id + " starting with " + std::to_string(config.devices.size()) +
                        " device(s)");
    gateway.start();
    io.run();
    gateway.outbox().checkpoint();
    logInfo("main", "outbox checkpointed with " + std::to_string(gateway.outbox().storedMeasurements()) +
                        " measurements awaiting acknowledgement; bye");
    return 0;
  } catch (const std::exception& error) {
    logError("main", error.what());
    return 1;
  }
}
