// Commands: POST .../commands/{kind} validates and stores one, then hands it to the command tracker
// (command_tracker.hpp) on the network threads; the GET routes read their stored phases.
#include "hub.hpp"
#include "rams/proto/json/codec.hpp"
#include "rams/proto/json/names.hpp"
#include "rams/server/log.hpp"
#include "rest.hpp"
#include "rest_json.hpp"
#include "storage.hpp"

namespace rams::server::rest {

namespace pj = rams::proto::json;

namespace {

// A weak proposal is applied only on an explicit "accept anyway": the operator must have seen why it is weak.
void checkAcceptable(Call& call, const std::string& serial, bool accept_weak) {
  const auto device = call.db.device(serial);
  if (!device) return;
  const json& proposal = device->proposal;
  if (proposal.is_null()) {
    // The device is the judge when the server's view may be stale (its hello says a proposal waits).
    if (device->info.value("proposal_pending", false)) return;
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
  const int64_t id = write<int64_t>(call, [=](Store& db) {
    return db.insertCommand(serial, kind_name, args, who, timeout_ms, now);
  });
  ++call.context.metrics.commands;
  log(LogLevel::info, "command_submitted", {{"id", id}, {"device", serial}, {"kind", kind_name}, {"by", who}});
  net::post(call.context.io, [hub = call.context.hub.get(), id, serial, kind, args, timeout_ms, who] {
    hub->commands.dispatch(id, serial, kind, args, static_cast<uint32_t>(timeout_ms), who);
  });
  json out{{"id", id}, {"device", serial}, {"kind", kind_name}, {"args", args}, {"timeout_ms", timeout_ms},
           {"state", "pending"}, {"requested_by", who}, {"created_ns", now}};
  return ok(out, call, http::status::accepted);
}

}  // namespace

std::vector<Route> commandRoutes() {
  using V = http::verb;
  return {
      {V::get, "/api/v1/devices/{serial}/commands", Role::viewer, false,
       [](Call& call) {
         requireDevice(call, call.path.at("serial"));
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"commands", toJson(call.db.listCommands(call.path.at("serial"), limit))}}, call);
       }},
      {V::post, "/api/v1/devices/{serial}/commands/{kind}", Role::operator_, false, postCommand},
      {V::get, "/api/v1/commands", Role::viewer, false,
       [](Call& call) {
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"commands", toJson(call.db.listCommands(queryText(call, "device"), limit))}}, call);
       }},
      {V::get, "/api/v1/commands/{id}", Role::viewer, false,
       [](Call& call) {
         const int64_t id = parseInteger("command id", call.path.at("id"), 1, std::numeric_limits<int64_t>::max());
         auto command = call.db.command(id);
         if (!command) throw ApiError{http::status::not_found, "not_found", "no command with id " + call.path.at("id")};
         return ok(toJson(*command), call);
       }},
  };
}

}  // namespace rams::server::rest
