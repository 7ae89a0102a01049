#include "metrics_text.hpp"

#include <cstdio>

#include "cluster_link.hpp"
#include "hub.hpp"

namespace rams::server {

std::string metricsText(Context& context) {
  auto& m = context.metrics;
  const auto& w = context.writer.stats();
  const double rate = context.row_rate.sample(m.rows.load());
  std::string out;
  auto metric = [&](const char* name, const char* type, const char* help, double value) {
    out += std::string("# HELP ") + name + " " + help + "\n# TYPE " + name + " " + type + "\n" + name + " ";
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "%.17g\n", value);
    out += buffer;
  };
  auto d = [](const std::atomic<uint64_t>& value) { return static_cast<double>(value.load()); };
  metric("rams_ingest_rows_total", "counter", "Measurement rows committed.", d(m.rows));
  metric("rams_ingest_batches_total", "counter", "Measurement batches committed.", d(m.batches));
  metric("rams_ingest_rows_per_second", "gauge", "Rows committed per second, over the last scrape interval (>= 1 s).", rate);
  metric("rams_ingest_duplicate_batches_total", "counter", "Batches ignored as already received.", d(m.duplicate_batches));
  metric("rams_ingest_duplicate_rows_total", "counter", "Rows ignored: (device, t_ns) already stored.", d(m.duplicate_rows));
  metric("rams_ingest_seq_refused_total", "counter", "Batches refused: a seq before them missing, or too far ahead.", d(m.seq_refused));
  metric("rams_ingest_reserve_refused_total", "counter", "Batches refused: free disk space below the reserve.", d(m.reserve_refused));
  metric("rams_storage_failures_total", "counter", "Batch writes that failed (disk full, I/O error); those batches were not acknowledged.", static_cast<double>(context.storage.failures()));
  metric("rams_storage_failing", "gauge", "1 from a failed batch write until the next committed one.", context.storage.failing() ? 1 : 0);
  metric("rams_disk_free_bytes", "gauge", "Free bytes on the data directory's file system.", static_cast<double>(context.storage.freeBytes()));
  metric("rams_disk_reserve_bytes", "gauge", "Free bytes below which new batches are refused.", static_cast<double>(context.config.disk_reserve_bytes));
  metric("rams_ingest_backpressure_waits_total", "counter", "Gateway reads paused: writer queue full.", d(m.backpressure_waits));
  metric("rams_writer_queue_depth", "gauge", "Jobs waiting for the database writer.", d(w.queue_depth));
  metric("rams_writer_queue_capacity", "gauge", "Capacity of the writer queue.", static_cast<double>(context.writer.capacity()));
  metric("rams_writer_transactions_total", "counter", "Write transactions committed.", d(w.transactions));
  metric("rams_writer_failed_jobs_total", "counter", "Write jobs that failed.", d(w.failed_jobs));
  metric("rams_db_commit_seconds_last", "gauge", "Duration of the last write transaction.", d(w.last_commit_ns) * 1e-9);
  metric("rams_db_commit_seconds_total", "counter", "Time spent in write transactions.", d(w.commit_ns_total) * 1e-9);
  metric("rams_connections", "gauge", "Open TCP connections.", d(m.connections));
  {
    const auto& admission = context.admission;
    metric("rams_connections_refused_total", "counter", "Connections refused by any budget (admission control).",
           static_cast<double>(admission.refusedTotal()));
    metric("rams_connections_refused_per_address_total", "counter",
           "Connections refused: --max-connections-per-address.", static_cast<double>(admission.refusedPerAddress()));
    metric("rams_connections_per_address_limit", "gauge", "--max-connections-per-address.",
           static_cast<double>(admission.perAddressLimit()));
    for (const auto kind : {ConnectionClass::pending, ConnectionClass::anonymous, ConnectionClass::operator_,
                            ConnectionClass::gateway}) {
      const std::string name = connectionClassName(kind);
      const std::string option = "--max-" + name + "-connections";
      metric(("rams_connections_" + name).c_str(), "gauge", ("Open connections in class " + name + ".").c_str(),
             static_cast<double>(admission.count(kind)));
      metric(("rams_connections_" + name + "_limit").c_str(), "gauge", (option + ".").c_str(),
             static_cast<double>(admission.limit(kind)));
      metric(("rams_connections_refused_" + name + "_total").c_str(), "counter",
             ("Connections refused: " + option + " full.").c_str(), static_cast<double>(admission.refused(kind)));
    }
  }
  metric("rams_tls_handshakes_total", "counter", "TLS handshakes completed.", d(m.tls_handshakes));
  metric("rams_tls_handshake_failures_total", "counter", "TLS handshakes that failed or timed out.", d(m.tls_handshake_failures));
  metric("rams_tls_reloads_total", "counter", "Times the certificate and key were loaded again (SIGHUP).", d(m.tls_reloads));
  metric("rams_tls_reload_failures_total", "counter", "Reloads refused by the certificate checks (the previous pair stays).", d(m.tls_reload_failures));
  metric("rams_plain_refused_total", "counter", "Plain connections refused: --tls-required, not loopback.", d(m.plain_refused));
  metric("rams_gateways_connected", "gauge", "Authenticated gateway connections.", d(m.gateways));
  metric("rams_browsers_connected", "gauge", "Live WebSocket connections.", d(m.browsers));
  metric("rams_live_messages_total", "counter", "Messages queued to browsers.", d(m.live_messages));
  metric("rams_live_dropped_total", "counter", "Live messages dropped for slow browsers.", d(m.live_dropped));
  metric("rams_live_queued_bytes", "gauge", "Bytes waiting in the browsers' send queues.", d(m.live_queued_bytes));
  metric("rams_live_queued_bytes_limit", "gauge", "--live-total-bytes.", static_cast<double>(context.config.live_total_bytes));
  metric("rams_live_queue_bytes_per_browser_limit", "gauge", "--live-queue-bytes.", static_cast<double>(context.config.live_queue_bytes));
  metric("rams_live_browsers_cut_total", "counter", "Browsers closed: too slow or over their byte budget.", d(m.live_cut));
  metric("rams_subscribed_names", "gauge", "Device names subscribed over all live connections.",
         static_cast<double>(context.hub->live.subscribedNames()));
  metric("rams_subscribed_names_limit", "gauge", "--max-subscribed-names.", static_cast<double>(context.config.max_subscribed_names));
  metric("rams_subscriptions_per_connection_limit", "gauge", "--max-subscriptions.", static_cast<double>(context.config.max_subscriptions));
  metric("rams_subscribe_refused_total", "counter", "Subscribes refused: --max-subscriptions or --max-subscribed-names.",
         d(m.subscribe_refused));
  metric("rams_protocol_errors_total", "counter", "Rejected WebSocket messages.", d(m.protocol_errors));
  metric("rams_auth_failures_total", "counter", "Rejected tokens.", d(m.auth_failures));
  metric("rams_auth_from_memory_total", "counter",
         "Tokens accepted from memory (confirmed recently by the database) while the database could not be reached.",
         d(context.tokens.fallbacks()));
  metric("rams_device_claims_refused_total", "counter", "Gateway messages for a device another gateway owns.",
         d(m.device_claims_refused));
  metric("rams_http_requests_total", "counter", "HTTP requests.", d(m.http_requests));
  metric("rams_http_client_errors_total", "counter", "HTTP 4xx responses.", d(m.http_errors_4xx));
  metric("rams_http_server_errors_total", "counter", "HTTP 5xx responses.", d(m.http_errors_5xx));
  metric("rams_commands_total", "counter", "Commands submitted.", d(m.commands));
  metric("rams_commands_timed_out_total", "counter", "Commands the server timed out.", d(m.commands_timed_out));
  metric("rams_commands_relayed_total", "counter", "Commands relayed to the instance holding their device.",
         d(m.commands_relayed));
  if (context.cluster) {  // --nats only: one row per counter of the bus (nats_bus.hpp BusStats)
    const auto& bus = context.cluster->bus().stats();
    const struct {
      const char *name, *type, *help;
      const std::atomic<uint64_t>& value;
    } rows[] = {
        {"rams_nats_connected", "gauge", "1 while connected to a node of the NATS cluster (--nats).", bus.connected},
        {"rams_nats_disconnects_total", "counter", "NATS connections lost.", bus.disconnects},
        {"rams_nats_reconnects_total", "counter", "NATS connections made again after a loss.", bus.reconnects},
        {"rams_nats_published_total", "counter", "Messages published to the other instances.", bus.published},
        {"rams_nats_publish_failed_total", "counter", "Publishes refused: not connected and the reconnect buffer full.",
         bus.publish_failed},
        {"rams_nats_received_total", "counter", "Messages received from other instances.", bus.received},
        {"rams_nats_refused_total", "counter", "Received messages refused as not understood.", bus.refused},
        {"rams_nats_dropped_total", "counter", "Received messages dropped: the queue to the network threads full.",
         bus.dropped},
        {"rams_nats_durable_ready", "gauge", "1 once the JetStream stream of commands and its subscriptions are set up.",
         bus.durable_ready},
        {"rams_nats_durable_published_total", "counter", "Messages handed to JetStream (commands between instances).",
         bus.durable_published},
        {"rams_nats_durable_failed_total", "counter", "JetStream publishes refused, or not stored by the stream in time.",
         bus.durable_failed},
    };
    for (const auto& row : rows) metric(row.name, row.type, row.help, d(row.value));
    const auto& link = context.cluster->stats();
    metric("rams_nats_live_whole_total", "counter",
           "Committed batches published whole: a browser of another instance watches the device.", d(link.live_whole));
    metric("rams_nats_live_summary_total", "counter",
           "Committed batches published as their summary alone: no other instance watches the device.",
           d(link.live_summary));
    metric("rams_nats_interested_instances", "gauge", "Other instances announcing that their browsers watch some device (rams.interest).",
           static_cast<double>(context.cluster->interestedInstances()));
  }
  return out;
}

}  // namespace rams::server
