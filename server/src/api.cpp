// The REST API: the route table, its handlers and the authentication in front of them. Longer than the usual
// 400 lines because every handler shares this unit's private Call/ApiError/ok() helpers and the one route table;
// moving the limits, alarms and audit routes out would need those helpers in a header of their own first.
#include "api.hpp"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <numbers>

#include "export_meta.hpp"
#include "hub.hpp"
#include "limits.hpp"
#include "rams/proto/json/names.hpp"
#include "rams/proto/json/codec.hpp"
#include "rams/server/server.hpp"
#include "rams/server/log.hpp"

namespace rams::server {

using nlohmann::json;

namespace {

// The one route that needs a token even when anonymous viewing is on.
constexpr std::string_view kTokenOnlyRoute = "/metrics";

// Signed export links: valid this long, signed with a key that lives as long as the process (a restart only
// ends the links still open).
constexpr int64_t kExportLinkSeconds = 300;

// The query keys a signed link carries; the span and the device filter are signed too, so a link cannot be
// widened to other rows. Nothing else may appear in a signed link's query.
constexpr std::array<std::string_view, 4> kSignedSpanKeys = {"from_ns", "to_ns", "device", "by"};

// Compares a signature taken from a request with the expected one in constant time, so that the time an answer
// takes says nothing about how much of a forged signature was right.
bool signatureMatches(std::string_view given, const std::string& expected) {
  return given.size() == expected.size() && CRYPTO_memcmp(given.data(), expected.data(), expected.size()) == 0;
}

// span: the values of from_ns, to_ns, device ('' when absent). Each field is length-prefixed, so no two
// different sets of values sign the same text.
std::string exportSignature(const std::string& path, int64_t expires_s, const std::string& by,
                            const std::array<std::string, 3>& span = {}) {
  static const std::string key = newToken();
  std::string text;
  for (const std::string& field : {path, std::to_string(expires_s), by, span[0], span[1], span[2]}) {
    text += std::to_string(field.size()) + ":" + field + "\n";
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()), reinterpret_cast<const unsigned char*>(text.data()),
       text.size(), digest, &length);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < length; ++i) {
    out += kHex[digest[i] >> 4];
    out += kHex[digest[i] & 15];
  }
  return out;
}

std::string percentEncode(const std::string& text) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (const unsigned char c : text) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

struct ApiError {
  http::status status;
  std::string code;
  std::string message;
};

struct Call {
  Context& context;
  const http::request<http::string_body>& request;
  Principal who;
  std::map<std::string, std::string> path;
  std::map<std::string, std::string> query;
  Database& db;  // this request's reader, leased for the handler's run
};

using Handler = std::function<ApiResult(Call&)>;

struct Route {
  http::verb method;
  std::string pattern;
  Role role;        // minimum role; viewer routes also accept anonymous when configured
  bool public_;     // no token needed at all (health, metrics)
  Handler handler;
};

Response jsonResponse(http::status status, const json& body, const Call& call) {
  Response response{status, call.request.version()};
  response.set(http::field::content_type, "application/json");
  response.set(http::field::cache_control, "no-store");
  response.keep_alive(call.request.keep_alive());
  response.body() = body.dump(-1, ' ', false, json::error_handler_t::replace);
  if (const size_t limit = call.context.config.max_response_bytes; response.body().size() > limit) {
    throw ApiError{http::status::bad_request, "too_large",
                   "the answer would be " + std::to_string(response.body().size()) + " bytes, over --max-response-bytes " +
                       std::to_string(limit) + ": ask for a shorter time range or fewer max_points"};
  }
  response.prepare_payload();
  return response;
}

ApiResult ok(const json& body, const Call& call, http::status status = http::status::ok) {
  return {jsonResponse(status, body, call), nullptr};
}

int64_t parseInteger(const std::string& name, const std::string& text, int64_t minimum, int64_t maximum) {
  int64_t value = 0;
  const auto* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (text.empty() || ec != std::errc() || ptr != end || value < minimum || value > maximum) {
    throw ApiError{http::status::bad_request, "bad_parameter",
                   name + ": '" + text + "' is not an integer in [" + std::to_string(minimum) + ", " +
                       std::to_string(maximum) + "]"};
  }
  return value;
}

std::optional<int64_t> queryInteger(const Call& call, const std::string& name, int64_t minimum, int64_t maximum) {
  const auto it = call.query.find(name);
  if (it == call.query.end()) return std::nullopt;
  return parseInteger(name, it->second, minimum, maximum);
}

std::optional<std::string> queryText(const Call& call, const std::string& name) {
  const auto it = call.query.find(name);
  if (it == call.query.end()) return std::nullopt;
  if (it->second.size() > 256) throw ApiError{http::status::bad_request, "bad_parameter", name + " is too long"};
  return it->second;
}

json parseBody(const Call& call) {
  const json body = json::parse(call.request.body(), nullptr, false);
  if (body.is_discarded() || !body.is_object()) {
    throw ApiError{http::status::bad_request, "bad_body", "request body must be a JSON object"};
  }
  return body;
}

std::string textField(const json& body, const std::string& name, bool required, size_t max_length = 256) {
  if (!body.contains(name)) {
    if (required) throw ApiError{http::status::bad_request, "bad_body", "field '" + name + "' is required"};
    return {};
  }
  if (!body[name].is_string()) throw ApiError{http::status::bad_request, "bad_body", "field '" + name + "' must be a string"};
  auto text = body[name].get<std::string>();
  if (text.size() > max_length) {
    throw ApiError{http::status::bad_request, "bad_body",
                   "field '" + name + "' is longer than " + std::to_string(max_length) + " bytes"};
  }
  return text;
}

// What a positive angle means on this surface, in the operator's words ("trailing edge down"): shown next to
// every reading, so it must be plain printable text.
std::string positiveDirection(const json& body) {
  std::string label = textField(body, "positive_direction", true, 64);
  for (const unsigned char c : label) {
    if (c < 0x20 || c == 0x7F) {
      throw ApiError{http::status::bad_request, "bad_body", "field 'positive_direction' must not contain control characters"};
    }
  }
  const auto first = label.find_first_not_of(' ');
  label = first == std::string::npos ? std::string() : label.substr(first, label.find_last_not_of(' ') - first + 1);
  return label;
}

int64_t testIdFrom(const Call& call) {
  return parseInteger("test id", call.path.at("id"), 1, std::numeric_limits<int64_t>::max());
}

json requireTest(Call& call) {
  auto test = store::test(call.db, testIdFrom(call));
  if (!test) throw ApiError{http::status::not_found, "not_found", "no test with id " + call.path.at("id")};
  return *test;
}

int64_t requireDevice(Call& call, const std::string& serial) {
  auto id = store::deviceId(call.db, serial);
  if (!id) throw ApiError{http::status::not_found, "not_found", "no device with serial '" + serial + "'"};
  return *id;
}

template <class T>
T write(Call& call, std::function<T(Database&)> fn) {
  try {
    return call.context.writer.call<T>(std::move(fn));
  } catch (const WriterError& error) {
    throw ApiError{http::status::service_unavailable, "unavailable", error.what()};
  }
}

struct Window {
  int64_t from_ns, to_ns;
};

// Latest time a query or a test may name (year 2146): room to add spans without overflow.
constexpr int64_t kMaxTimeNs = std::numeric_limits<int64_t>::max() / 2;

Window timeWindow(const Call& call, int64_t default_from, int64_t default_to) {
  const int64_t from = queryInteger(call, "from_ns", 0, kMaxTimeNs).value_or(default_from);
  const int64_t to = queryInteger(call, "to_ns", 0, kMaxTimeNs).value_or(default_to);
  if (to < from) throw ApiError{http::status::bad_request, "bad_parameter", "to_ns is before from_ns"};
  return {from, to};
}

int64_t maxPoints(const Call& call) {
  return queryInteger(call, "max_points", 4, call.context.config.max_points).value_or(std::min<int64_t>(2000, call.context.config.max_points));
}

// ---- CSV export ----
struct Segment {
  std::string serial;
  int64_t device_id;
  int64_t from_ns, to_ns;
  std::string surface = {};  // the test's name for it, else the device's name (empty: the serial)
};

// A name as one CSV field (RFC 4180): quoted when it holds a comma, a quote or a line break.
std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (const char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + '"';
}

// Pages through the rows by (device, t_ns): each chunk leases a reader, reads on from the last time it wrote
// and returns the reader, so a client that stalls holds no database connection (rows committed meanwhile at
// later times are included).
class StoreCsvCursor : public CsvCursor {
 public:
  StoreCsvCursor(ReaderPool& pool, std::vector<Segment> segments) : pool_(pool), segments_(std::move(segments)) {
    if (!segments_.empty()) resume_ns_ = segments_[0].from_ns;
  }

  bool next(std::string& out, size_t max_bytes) override {
    if (!header_done_) {
      // New columns go last: readers that take the first columns by position keep working.
      out += "device,t_ns,angle_rad,angle_deg,sigma_rad,stationary,bias_radps,status,time_utc,surface\n";
      header_done_ = true;
    }
    if (index_ >= segments_.size()) return false;
    auto lease = pool_.acquire();
    char line[256];
    while (out.size() < max_bytes && index_ < segments_.size()) {
      const auto& segment = segments_[index_];
      auto& query = lease.db().cached(
          "SELECT t_ns, angle_rad, sigma_rad, stationary, bias_radps, status FROM measurements "
          "WHERE device_id=? AND t_ns>=? AND t_ns<=? ORDER BY t_ns");
      query.bind(1, segment.device_id).bind(2, resume_ns_).bind(3, segment.to_ns);
      bool segment_done = true;
      while (query.step()) {
        if (out.size() >= max_bytes) {
          segment_done = false;
          break;
        }
        const int64_t t = query.columnInt(0);
        const double angle = query.columnDouble(1);
        const int n = std::snprintf(line, sizeof line, ",%lld,%.17g,%.15g,%.17g,%lld,%.17g,%lld,",
                                    static_cast<long long>(t), angle, angle * 180.0 / std::numbers::pi,
                                    query.columnDouble(2), static_cast<long long>(query.columnInt(3)),
                                    query.columnDouble(4), static_cast<long long>(query.columnInt(5)));
        out += segment.serial;  // serials are checked at ingest to be printable, without commas
        out.append(line, static_cast<size_t>(std::max(n, 0)));
        out += isoUtc(t);
        out += ',';
        out += csvField(segment.surface.empty() ? segment.serial : segment.surface);
        out += '\n';
        resume_ns_ = t + 1;  // t_ns is unique per device (the primary key)
      }
      query.reset();  // ends the read transaction before the lease goes back
      if (segment_done) {
        ++index_;
        if (index_ < segments_.size()) resume_ns_ = segments_[index_].from_ns;
      }
    }
    return index_ < segments_.size();
  }

 private:
  ReaderPool& pool_;
  std::vector<Segment> segments_;
  size_t index_ = 0;
  int64_t resume_ns_ = 0;  // the next row of segments_[index_] has t_ns >= this
  bool header_done_ = false;
};

ApiResult csvResult(Call& call, std::vector<Segment> segments, const std::string& filename) {
  Response response{http::status::ok, call.request.version()};
  response.set(http::field::content_type, "text/csv; charset=utf-8");
  response.set(http::field::content_disposition, "attachment; filename=\"" + filename + "\"");
  response.keep_alive(call.request.keep_alive());
  return {std::move(response), std::make_shared<StoreCsvCursor>(call.context.readers, std::move(segments))};
}

// The span asked of a test: from_ns/to_ns, by default its start and its stop (running: now).
Window testWindow(const Call& call, const json& test) {
  const int64_t to_default = test["stop_ns"].is_null() ? nowNs() : test["stop_ns"].get<int64_t>();
  return timeWindow(call, test["start_ns"].get<int64_t>(), to_default);
}

// The span asked of a device: from_ns/to_ns, by default the last hour.
Window deviceWindow(const Call& call) {
  const int64_t now = nowNs();
  return timeWindow(call, now - 3'600'000'000'000, now);
}

std::vector<Segment> testSegments(Call& call, const json& test) {
  const Window window = testWindow(call, test);
  const auto only = queryText(call, "device");
  std::vector<Segment> segments;
  for (const auto& surface : test["surfaces"]) {
    const auto serial = surface["device"].get<std::string>();
    if (only && *only != serial) continue;
    const std::string name = surface.value("surface", "");
    if (auto id = store::deviceId(call.db, serial)) segments.push_back({serial, *id, window.from_ns, window.to_ns, name});
  }
  if (only && segments.empty()) {
    throw ApiError{http::status::not_found, "not_found", "device '" + *only + "' is not a surface of this test"};
  }
  return segments;
}

json seriesJson(Call& call, const std::vector<Segment>& segments, int64_t max_points) {
  json series = json::array();
  for (const auto& segment : segments) {
    json one = store::measurements(call.db, segment.device_id, segment.from_ns, segment.to_ns, max_points);
    one["device"] = segment.serial;
    series.push_back(std::move(one));
  }
  return series;
}

// ---- commands ----
// A weak proposal is applied only on an explicit "accept anyway": the operator must have seen why it is weak.
void checkAcceptable(Call& call, const std::string& serial, bool accept_weak) {
  const auto device = store::device(call.db, serial);
  if (!device) return;
  const json& proposal = (*device)["proposal"];
  if (proposal.is_null()) {
    // The device is the judge when the server's view may be stale (its hello says a proposal waits).
    if ((*device)["info"].value("proposal_pending", false)) return;
    throw ApiError{http::status::conflict, "no_proposal",
                   "no calibration result of " + serial + " waits to be accepted: calibrate first"};
  }
  if (!proposal.value("weak", false) || accept_weak) return;
  std::string reasons;
  for (const auto& reason : proposal.value("weak_reasons", json::array())) {
    if (reason.is_string()) reasons += (reasons.empty() ? "" : ", ") + reason.get<std::string>();
  }
  std::string advice;
  for (const auto& line : proposal.value("advice", json::array())) {
    if (line.is_string()) advice += (advice.empty() ? "" : "; ") + line.get<std::string>();
  }
  throw ApiError{http::status::conflict, "needs_confirmation",
                 "the calibration result of " + serial + " is weak (" + (reasons.empty() ? "unspecified" : reasons) +
                     ")" + (advice.empty() ? "" : ": " + advice) +
                     ". Send args.accept_weak = true to accept it anyway, or discard it and calibrate again"};
}

ApiResult postCommand(Call& call) {
  const std::string serial = call.path.at("serial");
  requireDevice(call, serial);
  pj::CommandKind kind;
  if (!pj::fromName(call.path.at("kind"), kind)) {
    throw ApiError{http::status::not_found, "not_found",
                   "unknown command '" + call.path.at("kind") + "' (" + pj::commandKindNames() + ")"};
  }
  json body = call.request.body().empty() ? json::object() : parseBody(call);
  json args = json::object();
  if (body.contains("args")) {
    if (!body["args"].is_object()) throw ApiError{http::status::bad_request, "bad_body", "field 'args' must be an object"};
    args = body["args"];
  }
  if (args.dump().size() > 4096) throw ApiError{http::status::bad_request, "bad_body", "field 'args' is too large"};
  {
    // The command as the gateway will get it must be within the protocol's bounds (nesting depth): refused here,
    // with the protocol's words, rather than forwarded and dropped by the gateway.
    pj::Command probe;
    probe.id = "0";
    probe.device = serial;
    probe.kind = kind;
    probe.args = args;
    probe.timeout_ms = 100;
    const auto parsed = pj::parseMessage(pj::serialize(probe));
    if (const auto* error = std::get_if<pj::ParseError>(&parsed); error && error->code == pj::ErrorCode::too_large) {
      throw ApiError{http::status::bad_request, "bad_body", "field 'args': " + error->message};
    }
  }
  int64_t timeout_ms = call.context.config.command_timeout_ms;
  if (body.contains("timeout_ms")) {
    if (!body["timeout_ms"].is_number_integer() || body["timeout_ms"].get<int64_t>() < 100 ||
        body["timeout_ms"].get<int64_t>() > 3'600'000) {
      throw ApiError{http::status::bad_request, "bad_body", "field 'timeout_ms' must be an integer in [100, 3600000]"};
    }
    timeout_ms = body["timeout_ms"].get<int64_t>();
  }
  // The arguments are read once, with the ranges the device checks too (rams/proto/command_limits.hpp): a bad
  // one is answered 400 naming the field and its limit, instead of a failed command later.
  const auto arguments = pj::parseCommandArgs(kind, args);
  if (const auto* error = std::get_if<pj::ParseError>(&arguments)) {
    throw ApiError{http::status::bad_request, "bad_body", error->message};
  }
  if (const auto* accept = std::get_if<pj::AcceptCalibrationArgs>(&std::get<pj::CommandArgs>(arguments)))
    checkAcceptable(call, serial, accept->accept_weak);
  const std::string who = call.who.name;
  const std::string kind_name = pj::name(kind);
  const int64_t now = nowNs();
  const int64_t id = write<int64_t>(call, [=](Database& db) {
    return store::insertCommand(db, serial, kind_name, args, who, timeout_ms, now);
  });
  ++call.context.metrics.commands;
  log(LogLevel::info, "command_submitted", {{"id", id}, {"device", serial}, {"kind", kind_name}, {"by", who}});
  net::post(call.context.io, [hub = call.context.hub.get(), id, serial, kind, args, timeout_ms, who] {
    hub->dispatch(id, serial, kind, args, static_cast<uint32_t>(timeout_ms), who);
  });
  json out{{"id", id}, {"device", serial}, {"kind", kind_name}, {"args", args}, {"timeout_ms", timeout_ms},
           {"state", "pending"}, {"requested_by", who}, {"created_ns", now}};
  return ok(out, call, http::status::accepted);
}

std::string metricsText(Context& context) {
  auto& m = context.metrics;
  const auto& w = context.writer.stats();
  static std::mutex rate_mutex;
  static uint64_t last_rows = 0;
  static auto last_time = std::chrono::steady_clock::now();
  static double rate = 0;
  {
    std::lock_guard lock(rate_mutex);
    const auto now = std::chrono::steady_clock::now();
    const double seconds = std::chrono::duration<double>(now - last_time).count();
    if (seconds >= 1.0) {
      rate = static_cast<double>(m.rows.load() - last_rows) / seconds;
      last_rows = m.rows.load();
      last_time = now;
    }
  }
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
         static_cast<double>(context.hub->subscribedNames()));
  metric("rams_subscribed_names_limit", "gauge", "--max-subscribed-names.", static_cast<double>(context.config.max_subscribed_names));
  metric("rams_subscriptions_per_connection_limit", "gauge", "--max-subscriptions.", static_cast<double>(context.config.max_subscriptions));
  metric("rams_subscribe_refused_total", "counter", "Subscribes refused: --max-subscriptions or --max-subscribed-names.",
         d(m.subscribe_refused));
  metric("rams_protocol_errors_total", "counter", "Rejected WebSocket messages.", d(m.protocol_errors));
  metric("rams_auth_failures_total", "counter", "Rejected tokens.", d(m.auth_failures));
  metric("rams_device_claims_refused_total", "counter", "Gateway messages for a device another gateway owns.",
         d(m.device_claims_refused));
  metric("rams_http_requests_total", "counter", "HTTP requests.", d(m.http_requests));
  metric("rams_http_client_errors_total", "counter", "HTTP 4xx responses.", d(m.http_errors_4xx));
  metric("rams_http_server_errors_total", "counter", "HTTP 5xx responses.", d(m.http_errors_5xx));
  metric("rams_commands_total", "counter", "Commands submitted.", d(m.commands));
  metric("rams_commands_timed_out_total", "counter", "Commands the server timed out.", d(m.commands_timed_out));
  return out;
}

// ---- limits, alarms, audit, export metadata ----
Segment deviceSegment(Call& call, const std::string& serial, int64_t id, const Window& window) {
  const auto device = store::device(call.db, serial);
  return {serial, id, window.from_ns, window.to_ns, device ? device->value("name", "") : ""};
}

// A device's own limits (no {id} in the path), or a test's override for one of its surfaces.
std::optional<int64_t> limitsScope(Call& call, const std::string& serial) {
  if (!call.path.contains("id")) {
    requireDevice(call, serial);
    return std::nullopt;
  }
  const json test = requireTest(call);
  for (const auto& surface : test["surfaces"]) {
    if (surface["device"] == serial) return test["id"].get<int64_t>();
  }
  throw ApiError{http::status::not_found, "not_found", "device '" + serial + "' is not a surface of test " + call.path.at("id")};
}

ApiResult getLimits(Call& call) {
  const std::string serial = call.path.at("serial");
  return ok(limits::effective(call.db, serial, limitsScope(call, serial)), call);
}

ApiResult putLimits(Call& call) {
  const std::string serial = call.path.at("serial");
  const auto scope = limitsScope(call, serial);
  limits::Limits values;
  try {
    values = limits::parse(parseBody(call));
  } catch (const limits::Invalid& error) {
    throw ApiError{http::status::bad_request, "bad_body", error.what()};
  }
  const std::string who = call.who.name;
  const int64_t now = nowNs();
  const json stored = write<json>(call, [=](Database& db) { return limits::set(db, serial, scope, values, who, now); });
  log(LogLevel::info, "limits_set", {{"device", serial}, {"test", scope ? json(*scope) : json()}, {"by", who}});
  return ok({{"limits", stored}, {"scope", scope ? "test" : "device"}}, call);
}

ApiResult deleteLimits(Call& call) {
  const std::string serial = call.path.at("serial");
  const auto scope = limitsScope(call, serial);
  const std::string who = call.who.name;
  const int64_t now = nowNs();
  if (!write<bool>(call, [=](Database& db) { return limits::remove(db, serial, scope, who, now); })) {
    throw ApiError{http::status::not_found, "not_found", "no limits are set there"};
  }
  return ok({{"deleted", true}}, call);
}

ApiResult acknowledgeEvent(Call& call) {
  const int64_t id = parseInteger("event id", call.path.at("id"), 1, std::numeric_limits<int64_t>::max());
  const std::string who = call.who.name;
  const int64_t now = nowNs();
  const auto done = write<std::optional<bool>>(call, [=](Database& db) { return limits::acknowledge(db, id, who, now); });
  if (!done) throw ApiError{http::status::not_found, "not_found", "no event with id " + call.path.at("id")};
  if (!*done) throw ApiError{http::status::conflict, "conflict", "event " + call.path.at("id") + " is already acknowledged"};
  return ok({{"id", id}, {"acked_by", who}, {"acked_ns", now}}, call);
}

ApiResult exportJson(Call& call, const std::optional<json>& test, const std::vector<Segment>& segments,
                     const Window& window) {
  std::vector<ExportSurface> surfaces;
  for (const auto& segment : segments) surfaces.push_back({segment.serial, segment.surface.empty() ? segment.serial : segment.surface});
  return ok(exportMetadata(call.db, test, surfaces, window.from_ns, window.to_ns), call);
}

const std::vector<Route>& routeTable() {
  using V = http::verb;
  static const std::vector<Route> table = {
      {V::get, "/healthz", Role::viewer, true,
       [](Call& call) {
         call.db.cached("SELECT 1").step();
         auto& storage = call.context.storage;
         const bool failing = storage.failing() || storage.belowReserve();
         json health{{"status", failing ? "degraded" : "ok"}, {"schema_version", kSchemaVersion}, {"time_ns", nowNs()},
                     {"storage", failing ? "failing" : "ok"}, {"disk_free_bytes", storage.freeBytes()},
                     {"disk_reserve_bytes", call.context.config.disk_reserve_bytes}};
         if (storage.failing()) health["storage_error"] = storage.reason();
         else if (storage.belowReserve()) health["storage_error"] = "free disk space below the reserve: new batches refused";
         return ok(health, call);
       }},
      {V::get, "/metrics", Role::viewer, false,
       [](Call& call) {
         Response response{http::status::ok, call.request.version()};
         response.set(http::field::content_type, "text/plain; version=0.0.4");
         response.keep_alive(call.request.keep_alive());
         response.body() = metricsText(call.context);
         response.prepare_payload();
         return ApiResult{std::move(response), nullptr};
       }},
      {V::get, "/api/v1/devices", Role::viewer, false,
       [](Call& call) {
         json devices = store::listDevices(call.db);
         for (auto& device : devices) device["live"] = call.context.hub->liveStatus(device["serial"].get<std::string>());
         return ok({{"devices", devices}}, call);
       }},
      {V::get, "/api/v1/devices/{serial}", Role::viewer, false,
       [](Call& call) {
         auto device = store::device(call.db, call.path.at("serial"));
         if (!device) throw ApiError{http::status::not_found, "not_found", "no device with serial '" + call.path.at("serial") + "'"};
         (*device)["live"] = call.context.hub->liveStatus(call.path.at("serial"));
         return ok(*device, call);
       }},
      {V::patch, "/api/v1/devices/{serial}", Role::operator_, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         requireDevice(call, serial);
         const json body = parseBody(call);
         if (!body.contains("name") && !body.contains("positive_direction")) {
           throw ApiError{http::status::bad_request, "bad_body", "give 'name' and/or 'positive_direction'"};
         }
         if (body.contains("positive_direction")) {
           const std::string label = positiveDirection(body);
           write<bool>(call, [=](Database& db) { return store::setPositiveDirection(db, serial, label); });
         }
         if (body.contains("name")) {
           const std::string name = textField(body, "name", true, 128);
           write<bool>(call, [=](Database& db) { return store::renameDevice(db, serial, name); });
           call.context.hub->deviceRenamed(serial, name);
         }
         auto device = store::device(call.db, serial);
         return ok(device.value_or(json::object()), call);
       }},
      {V::post, "/api/v1/devices/{serial}/release", Role::admin, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         requireDevice(call, serial);
         write<bool>(call, [=](Database& db) { return store::releaseDevice(db, serial); });
         call.context.hub->releaseDevice(serial);
         log(LogLevel::info, "device_released", {{"device", serial}, {"by", call.who.name}});
         auto device = store::device(call.db, serial);
         return ok(device.value_or(json::object()), call);
       }},
      {V::get, "/api/v1/devices/{serial}/measurements", Role::viewer, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         const int64_t id = requireDevice(call, serial);
         const Window window = deviceWindow(call);
         return ok({{"series", seriesJson(call, {{serial, id, window.from_ns, window.to_ns}}, maxPoints(call))}}, call);
       }},
      {V::get, "/api/v1/devices/{serial}/export.csv", Role::viewer, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         const int64_t id = requireDevice(call, serial);
         const Window window = deviceWindow(call);
         return csvResult(call, {deviceSegment(call, serial, id, window)}, serial + ".csv");
       }},
      {V::get, "/api/v1/devices/{serial}/calibrations", Role::viewer, false,
       [](Call& call) {
         requireDevice(call, call.path.at("serial"));
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"calibrations", store::listCalibrations(call.db, call.path.at("serial"), limit)}}, call);
       }},
      {V::get, "/api/v1/devices/{serial}/commands", Role::viewer, false,
       [](Call& call) {
         requireDevice(call, call.path.at("serial"));
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"commands", store::listCommands(call.db, call.path.at("serial"), limit)}}, call);
       }},
      {V::post, "/api/v1/devices/{serial}/commands/{kind}", Role::operator_, false, postCommand},
      {V::get, "/api/v1/commands", Role::viewer, false,
       [](Call& call) {
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"commands", store::listCommands(call.db, queryText(call, "device"), limit)}}, call);
       }},
      {V::get, "/api/v1/commands/{id}", Role::viewer, false,
       [](Call& call) {
         const int64_t id = parseInteger("command id", call.path.at("id"), 1, std::numeric_limits<int64_t>::max());
         auto command = store::command(call.db, id);
         if (!command) throw ApiError{http::status::not_found, "not_found", "no command with id " + call.path.at("id")};
         return ok(*command, call);
       }},
      {V::get, "/api/v1/events", Role::viewer, false,
       [](Call& call) {
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"events", store::listEvents(call.db, queryText(call, "device"), limit)}}, call);
       }},
      {V::get, "/api/v1/tests", Role::viewer, false,
       [](Call& call) {
         store::TestFilter filter;
         filter.aircraft = queryText(call, "aircraft");
         filter.operator_name = queryText(call, "operator");
         filter.device = queryText(call, "device");
         filter.state = queryText(call, "state");
         if (filter.state && *filter.state != "running" && *filter.state != "stopped") {
           throw ApiError{http::status::bad_request, "bad_parameter", "state must be running or stopped"};
         }
         filter.from_ns = queryInteger(call, "from_ns", 0, std::numeric_limits<int64_t>::max());
         filter.to_ns = queryInteger(call, "to_ns", 0, std::numeric_limits<int64_t>::max());
         filter.limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         filter.offset = queryInteger(call, "offset", 0, 1'000'000'000).value_or(0);
         return ok({{"tests", store::listTests(call.db, filter)}}, call);
       }},
      {V::post, "/api/v1/tests", Role::operator_, false,
       [](Call& call) {
         json body = parseBody(call);
         json clean{{"name", textField(body, "name", true)},
                    {"aircraft", textField(body, "aircraft", false)},
                    {"operator", textField(body, "operator", false)},
                    {"notes", textField(body, "notes", false, 8192)},
                    {"surfaces", json::array()}};
         if (clean["name"].get<std::string>().empty()) throw ApiError{http::status::bad_request, "bad_body", "field 'name' must not be empty"};
         if (clean["operator"].get<std::string>().empty()) clean["operator"] = call.who.name;
         if (body.contains("start_ns")) {
           const json& start = body["start_ns"];
           const bool in_range = start.is_number_integer() &&
                                 (start.is_number_unsigned() ? start.get<uint64_t>() <= static_cast<uint64_t>(kMaxTimeNs)
                                                             : start.get<int64_t>() >= 0 && start.get<int64_t>() <= kMaxTimeNs);
           if (!in_range) {
             throw ApiError{http::status::bad_request, "bad_body",
                            "field 'start_ns' must be an integer in [0, " + std::to_string(kMaxTimeNs) + "] (UTC ns)"};
           }
           clean["start_ns"] = body["start_ns"];
         }
         if (body.contains("surfaces")) {
           if (!body["surfaces"].is_array() || body["surfaces"].size() > 256) {
             throw ApiError{http::status::bad_request, "bad_body", "field 'surfaces' must be an array of at most 256 entries"};
           }
           for (const auto& entry : body["surfaces"]) {
             json surface;
             if (entry.is_string()) {
               surface = {{"device", entry}, {"surface", ""}};
             } else if (entry.is_object()) {
               surface = {{"device", textField(entry, "device", true, 128)}, {"surface", textField(entry, "surface", false, 128)}};
             } else {
               throw ApiError{http::status::bad_request, "bad_body", "each entry of 'surfaces' must be a serial or {device, surface}"};
             }
             if (!pj::isValidName(surface["device"].get<std::string>())) {
               throw ApiError{http::status::bad_request, "bad_body",
                              "a device serial in 'surfaces' must be " + std::string(pj::kNameRule)};
             }
             clean["surfaces"].push_back(surface);
           }
         }
         const int64_t now = nowNs();
         const int64_t id = write<int64_t>(call, [=](Database& db) { return store::createTest(db, clean, now); });
         log(LogLevel::info, "test_started", {{"id", id}, {"name", clean["name"]}, {"by", call.who.name}});
         return ok(store::test(call.db, id).value_or(json{{"id", id}}), call, http::status::created);
       }},
      {V::get, "/api/v1/tests/{id}", Role::viewer, false, [](Call& call) { return ok(requireTest(call), call); }},
      {V::delete_, "/api/v1/tests/{id}", Role::admin, false,
       [](Call& call) {
         const int64_t id = testIdFrom(call);
         requireTest(call);
         write<bool>(call, [=](Database& db) { return store::deleteTest(db, id); });
         log(LogLevel::info, "test_deleted", {{"id", id}, {"by", call.who.name}});
         return ok({{"deleted", id}}, call);
       }},
      {V::post, "/api/v1/tests/{id}/stop", Role::operator_, false,
       [](Call& call) {
         const int64_t id = testIdFrom(call);
         const json test = requireTest(call);
         if (!test["stop_ns"].is_null()) throw ApiError{http::status::conflict, "conflict", "test " + std::to_string(id) + " is already stopped"};
         const int64_t now = nowNs();
         write<bool>(call, [=](Database& db) { return store::stopTest(db, id, now); });
         return ok(store::test(call.db, id).value_or(test), call);
       }},
      {V::get, "/api/v1/tests/{id}/measurements", Role::viewer, false,
       [](Call& call) {
         const json test = requireTest(call);
         return ok({{"test", test}, {"series", seriesJson(call, testSegments(call, test), maxPoints(call))}}, call);
       }},
      {V::get, "/api/v1/tests/{id}/export-link", Role::viewer, false,
       [](Call& call) {
         // from_ns, to_ns and device are checked here as the download will check them, and signed with the link.
         const json test = requireTest(call);
         testWindow(call, test);
         const auto device = queryText(call, "device");
         if (device && !pj::isValidName(*device)) {
           throw ApiError{http::status::bad_request, "bad_parameter", "device must be " + std::string(pj::kNameRule)};
         }
         const std::array<std::string, 3> span = {queryText(call, "from_ns").value_or(""),
                                                   queryText(call, "to_ns").value_or(""), device.value_or("")};
         const int64_t expires_s = nowNs() / 1'000'000'000 + kExportLinkSeconds;
         std::string span_query;
         for (size_t i = 0; i < span.size(); ++i) {
           if (!span[i].empty()) span_query += "&" + std::string(kSignedSpanKeys[i]) + "=" + percentEncode(span[i]);
         }
         auto link = [&](const std::string& kind) {
           const std::string path = "/api/v1/tests/" + call.path.at("id") + "/export." + kind;
           return path.substr(1) + "?expires=" + std::to_string(expires_s) + "&by=" + percentEncode(call.who.name) +
                  span_query + "&signature=" + exportSignature(path, expires_s, call.who.name, span);
         };
         return ok({{"url", link("csv")}, {"metadata_url", link("json")}, {"expires_ns", expires_s * 1'000'000'000}}, call);
       }},
      {V::get, "/api/v1/tests/{id}/export.csv", Role::viewer, false,
       [](Call& call) {
         const json test = requireTest(call);
         return csvResult(call, testSegments(call, test), "test-" + call.path.at("id") + ".csv");
       }},
      {V::get, "/api/v1/tests/{id}/export.json", Role::viewer, false,
       [](Call& call) {
         const json test = requireTest(call);
         return exportJson(call, test, testSegments(call, test), testWindow(call, test));
       }},
      {V::get, "/api/v1/devices/{serial}/export.json", Role::viewer, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         const int64_t id = requireDevice(call, serial);
         const Window window = deviceWindow(call);
         return exportJson(call, std::nullopt, {deviceSegment(call, serial, id, window)}, window);
       }},
      {V::get, "/api/v1/devices/{serial}/limits", Role::viewer, false, getLimits},
      {V::put, "/api/v1/devices/{serial}/limits", Role::operator_, false, putLimits},
      {V::delete_, "/api/v1/devices/{serial}/limits", Role::operator_, false, deleteLimits},
      {V::get, "/api/v1/tests/{id}/surfaces/{serial}/limits", Role::viewer, false, getLimits},
      {V::put, "/api/v1/tests/{id}/surfaces/{serial}/limits", Role::operator_, false, putLimits},
      {V::delete_, "/api/v1/tests/{id}/surfaces/{serial}/limits", Role::operator_, false, deleteLimits},
      {V::post, "/api/v1/events/{id}/ack", Role::operator_, false, acknowledgeEvent},
      {V::get, "/api/v1/audit", Role::viewer, false,
       [](Call& call) {
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"audit", limits::auditList(call.db, limit)}}, call);
       }},
      {V::get, "/api/v1/session", Role::viewer, false,
       [](Call& call) {
         return ok({{"name", call.who.name}, {"role", roleName(call.who.role)},
                    {"anonymous_view", call.context.config.anonymous_viewer}}, call);
       }},
  };
  return table;
}

bool matchRoute(const std::string& pattern, const std::string& path, std::map<std::string, std::string>& params) {
  params.clear();
  size_t p = 0, q = 0;
  while (p < pattern.size() && q <= path.size()) {
    if (pattern[p] == '{') {
      const size_t close = pattern.find('}', p);
      const size_t end = path.find('/', q);
      const std::string value = path.substr(q, end == std::string::npos ? std::string::npos : end - q);
      if (value.empty()) return false;
      params[pattern.substr(p + 1, close - p - 1)] = value;
      p = close + 1;
      q = end == std::string::npos ? path.size() : end;
      continue;
    }
    if (q >= path.size() || pattern[p] != path[q]) return false;
    ++p;
    ++q;
  }
  return p == pattern.size() && q == path.size();
}

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

bool percentDecode(std::string_view in, std::string& out, bool plus_is_space) {
  out.clear();
  for (size_t i = 0; i < in.size(); ++i) {
    if (in[i] == '%') {
      if (i + 2 >= in.size()) return false;
      const int hi = hexValue(in[i + 1]), lo = hexValue(in[i + 2]);
      if (hi < 0 || lo < 0) return false;
      const char c = static_cast<char>(hi * 16 + lo);
      if (c == '\0') return false;
      out.push_back(c);
      i += 2;
    } else if (in[i] == '+' && plus_is_space) {
      out.push_back(' ');
    } else {
      out.push_back(in[i]);
    }
  }
  return true;
}

}  // namespace

bool splitTarget(std::string_view target, std::string& path, std::vector<std::pair<std::string, std::string>>& query) {
  query.clear();
  const size_t mark = target.find('?');
  if (!percentDecode(target.substr(0, mark), path, false)) return false;
  if (path.empty() || path[0] != '/') return false;
  if (mark == std::string_view::npos) return true;
  std::string_view rest = target.substr(mark + 1);
  while (!rest.empty()) {
    const size_t amp = rest.find('&');
    const std::string_view part = rest.substr(0, amp);
    rest = amp == std::string_view::npos ? std::string_view() : rest.substr(amp + 1);
    if (part.empty()) continue;
    const size_t eq = part.find('=');
    std::string key, value;
    if (!percentDecode(part.substr(0, eq), key, true)) return false;
    if (eq != std::string_view::npos && !percentDecode(part.substr(eq + 1), value, true)) return false;
    query.emplace_back(std::move(key), std::move(value));
  }
  return true;
}

Response errorResponse(http::status status, const std::string& code, const std::string& message, unsigned version,
                       bool keep_alive) {
  Response response{status, version};
  response.set(http::field::content_type, "application/json");
  response.keep_alive(keep_alive);
  response.body() = json{{"code", code}, {"message", message}}.dump(-1, ' ', false, json::error_handler_t::replace);
  response.prepare_payload();
  return response;
}

std::vector<std::pair<std::string, std::string>> httpRoutes() {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& route : routeTable()) out.emplace_back(std::string(http::to_string(route.method)), route.pattern);
  return out;
}

std::optional<Principal> Api::authenticate(const http::request<http::string_body>& request) {
  std::string token;
  const auto header = request[http::field::authorization];
  if (header.starts_with("Bearer ")) token = std::string(header.substr(7));
  std::string path;
  std::vector<std::pair<std::string, std::string>> query;
  const bool target_ok = splitTarget(request.target(), path, query);
  auto queryValue = [&](const std::string& name) {
    for (const auto& [key, value] : query) {
      if (key == name) return value;
    }
    return std::string();
  };
  // A token in a URL ends up in histories, logs and Referer headers: only browsers' WebSockets, which cannot send
  // headers, may carry one there. Downloads use signed links that expire (export-link).
  if (token.empty() && target_ok && request.method() == http::verb::get && path == "/ws/live") token = queryValue("token");
  if (token.empty() && target_ok && request.method() == http::verb::get && !queryValue("signature").empty()) {
    int64_t expires_s = 0;
    const std::string expires = queryValue("expires"), by = queryValue("by");
    const std::array<std::string, 3> span = {queryValue("from_ns"), queryValue("to_ns"), queryValue("device")};
    // Each key once and only the signed ones: the handler reads the last of a repeated key, this the first.
    std::map<std::string, int> seen;
    bool query_ok = true;
    for (const auto& [key, value] : query) {
      const bool known = key == "expires" || key == "signature" ||
                         std::find(kSignedSpanKeys.begin(), kSignedSpanKeys.end(), key) != kSignedSpanKeys.end();
      if (!known || ++seen[key] > 1) query_ok = false;
    }
    const auto [end, ec] = std::from_chars(expires.data(), expires.data() + expires.size(), expires_s);
    if (!query_ok || ec != std::errc() || end != expires.data() + expires.size() ||
        !(path.ends_with("/export.csv") || path.ends_with("/export.json")) || expires_s < nowNs() / 1'000'000'000 ||
        !signatureMatches(queryValue("signature"), exportSignature(path, expires_s, by, span))) {
      ++context_.metrics.auth_failures;
      return std::nullopt;
    }
    return Principal{by, Role::viewer, by == "anonymous"};
  }
  if (token.empty()) {
    if (context_.config.anonymous_viewer) return Principal{"anonymous", Role::viewer, true};
    return std::nullopt;
  }
  if (token.size() > 256) return std::nullopt;
  auto lease = context_.readers.acquire();
  auto info = store::findToken(lease.db(), token);
  if (!info || info->role == Role::gateway) {
    ++context_.metrics.auth_failures;
    return std::nullopt;
  }
  return Principal{info->name, info->role};
}

ApiResult Api::handle(const http::request<http::string_body>& request) {
  const unsigned version = request.version();
  const bool keep_alive = request.keep_alive();
  std::string path;
  std::vector<std::pair<std::string, std::string>> query_list;
  if (!splitTarget(request.target(), path, query_list)) {
    return {errorResponse(http::status::bad_request, "bad_target", "the request target is malformed", version, keep_alive), nullptr};
  }
  std::map<std::string, std::string> params;
  const Route* route = nullptr;
  bool path_known = false;
  for (const auto& candidate : routeTable()) {
    if (!matchRoute(candidate.pattern, path, params)) continue;
    path_known = true;
    if (candidate.method == request.method()) {
      route = &candidate;
      break;
    }
  }
  if (!route) {
    if (path_known) {
      return {errorResponse(http::status::method_not_allowed, "method_not_allowed",
                            std::string(request.method_string()) + " is not allowed on " + path, version, keep_alive),
              nullptr};
    }
    return {errorResponse(http::status::not_found, "no_route", "no API route " + path, version, keep_alive), nullptr};
  }
  matchRoute(route->pattern, path, params);
  // The same rule as at the wire: a serial that cannot have been stored is refused before any lookup.
  if (const auto serial = params.find("serial"); serial != params.end() && !pj::isValidName(serial->second)) {
    return {errorResponse(http::status::bad_request, "bad_serial",
                          "device serial in the path must be " + std::string(pj::kNameRule), version, keep_alive),
            nullptr};
  }
  try {
    Principal who{"anonymous", Role::viewer};
    if (!route->public_) {
      auto principal = authenticate(request);
      if (!principal) {
        return {errorResponse(http::status::unauthorized, "unauthorized", "a valid API token is required", version, keep_alive), nullptr};
      }
      if (!roleAllows(principal->role, route->role)) {
        return {errorResponse(http::status::forbidden, "forbidden",
                              "this needs the " + roleName(route->role) + " role; the token has " + roleName(principal->role),
                              version, keep_alive),
                nullptr};
      }
      if (principal->anonymous && route->pattern == kTokenOnlyRoute) {
        return {errorResponse(http::status::unauthorized, "unauthorized", "/metrics needs a token (any role)", version, keep_alive),
                nullptr};
      }
      who = *principal;
    }
    auto lease = context_.readers.acquire();
    Call call{context_, request, who, params, {}, lease.db()};
    for (auto& [key, value] : query_list) call.query[key] = value;
    return route->handler(call);
  } catch (const ApiError& error) {
    return {errorResponse(error.status, error.code, error.message, version, keep_alive), nullptr};
  } catch (const WriterError& error) {
    return {errorResponse(http::status::service_unavailable, "unavailable", error.what(), version, keep_alive), nullptr};
  } catch (const SqliteError& error) {
    if (!Database::interrupted(error)) {
      log(LogLevel::error, "api_internal_error", {{"path", path}, {"reason", error.what()}});
      return {errorResponse(http::status::internal_server_error, "internal", "internal error; see the server log", version, keep_alive), nullptr};
    }
    log(LogLevel::warn, "query_timed_out", {{"path", path}, {"limit_ms", context_.config.query_timeout_ms}});
    return {errorResponse(http::status::service_unavailable, "unavailable",
                          "the query ran over --query-timeout-ms " + std::to_string(context_.config.query_timeout_ms) +
                              ": ask for a shorter time range",
                          version, keep_alive),
            nullptr};
  } catch (const std::exception& error) {
    log(LogLevel::error, "api_internal_error", {{"path", path}, {"reason", error.what()}});
    return {errorResponse(http::status::internal_server_error, "internal", "internal error; see the server log", version, keep_alive), nullptr};
  }
}

}  // namespace rams::server
