// rams-server: serve (default), token add|list|revoke, backup, migrate. See --help.
#include <csignal>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <span>
#include <thread>

#include "local_devices.hpp"
#include "rest_json.hpp"
#include "rams/host/options.hpp"
#include "rams/proto/json/names.hpp"
#include "rams/server/config.hpp"
#include "rams/server/log.hpp"
#include "rams/server/server.hpp"
#include "rams/server/store.hpp"
#include "pg_store.hpp"
#include "storage.hpp"

using namespace rams::server;

namespace {

// The maintenance subcommands read their options through the same layer as serve (rams/host/options.hpp): the
// same --key value / --key=value forms, the same errors naming the option, their own --help.
namespace host = rams::host;

// --db FILE|URI or --data-dir DIR (default data directory).
struct DatabaseChoice {
  std::string db, data_dir;
  void addTo(host::OptionTable& table) {
    table.text("db", "FILE|URI", &db,
               "the database file, or a PostgreSQL URI postgresql://... (default: the file in --data-dir)");
    table.text("data-dir", "DIR", &data_dir, "the data directory (default: the server's, see rams-server --help)");
  }
  std::string path() const {
    if (!db.empty()) return db;
    ServerConfig config;
    config.data_dir = data_dir.empty() ? defaultDataDir() : data_dir;
    std::filesystem::create_directories(config.data_dir);
    return config.databasePath();
  }
};

// Parses `arguments` into `table`; prints its help and returns false for --help; throws the error naming the
// option (main turns it into exit status 2).
bool parseOrHelp(host::OptionTable& table, const std::string& command, std::span<const std::string> arguments) {
  auto parsed = table.parse(arguments);
  if (!parsed) throw std::invalid_argument(command + ": " + parsed.error());
  if (*parsed) std::cout << table.help();
  return !*parsed;
}

std::unique_ptr<Store> openMigrated(const std::string& location) {
  migrateStore(location);
  return openStore(location, Store::Mode::writer);
}

int tokenAdd(std::span<const std::string> arguments) {
  std::string role_text, name;
  DatabaseChoice database;
  host::OptionTable table(
      "usage: rams-server token add --role viewer|operator|admin|gateway [--name NAME] [--data-dir DIR | --db FILE]\n"
      "Creates a token and prints it once (the server keeps only a salted SHA-256 of it).\n\n",
      "");
  table.text("role", "ROLE", &role_text, "viewer, operator, admin or gateway (required)")
      .text("name", "NAME", &name, "who holds it; for a gateway token, the gateway id it speaks for (default: the role)");
  database.addTo(table);
  if (!parseOrHelp(table, "token add", arguments)) return 0;
  const auto role = parseRole(role_text);
  if (!role) throw std::invalid_argument("token add: --role must be viewer, operator, admin or gateway");
  if (name.empty()) name = role_text;
  // A gateway token speaks for the gateway id it is named after, so the name follows that id's rule.
  if (*role == Role::gateway && !rams::proto::json::isValidName(name)) {
    throw std::invalid_argument("token add --role gateway: --name is the gateway id it speaks for and must be " +
                                std::string(rams::proto::json::kNameRule));
  }
  auto db = openMigrated(database.path());
  const std::string token = newToken();
  const int64_t id = db->addToken(name, *role, token, nowNs());
  std::cerr << "token " << id << " (" << name << ", " << role_text
            << ") created; it is shown only now, the server stores only a salted SHA-256 of it:\n";
  std::cout << token << "\n";
  return 0;
}

int tokenList(std::span<const std::string> arguments) {
  DatabaseChoice database;
  host::OptionTable table("usage: rams-server token list [--data-dir DIR | --db FILE]\n\n", "");
  database.addTo(table);
  if (!parseOrHelp(table, "token list", arguments)) return 0;
  auto db = openMigrated(database.path());
  std::cout << rest::toJson(db->listTokens()).dump(2) << "\n";
  return 0;
}

int tokenRevoke(std::span<const std::string> arguments) {
  // The token id comes first (token revoke ID [options]), as token list prints it.
  if (arguments.empty() || arguments[0] == "--help" || arguments[0] == "-h") {
    std::cout << "usage: rams-server token revoke ID [--data-dir DIR | --db FILE]\n";
    if (arguments.empty()) throw std::invalid_argument("token revoke: expected one token id");
    return 0;
  }
  const auto id = host::parseInteger(arguments[0], 1, std::numeric_limits<std::int64_t>::max());
  if (!id) throw std::invalid_argument("token revoke: the token id " + id.error());
  DatabaseChoice database;
  host::OptionTable table("usage: rams-server token revoke ID [--data-dir DIR | --db FILE]\n\n", "");
  database.addTo(table);
  if (!parseOrHelp(table, "token revoke", arguments.subspan(1))) return 0;
  auto db = openMigrated(database.path());
  if (!db->revokeToken(*id)) {
    std::cerr << "no active token with id " << *id << "\n";
    return 1;
  }
  std::cerr << "token " << *id << " revoked\n";
  return 0;
}

int tokenCommand(std::span<const std::string> arguments) {
  if (arguments.empty()) throw std::invalid_argument("token: expected add, list or revoke");
  const std::string& action = arguments[0];
  if (action == "add") return tokenAdd(arguments.subspan(1));
  if (action == "list") return tokenList(arguments.subspan(1));
  if (action == "revoke") return tokenRevoke(arguments.subspan(1));
  throw std::invalid_argument("token: unknown action '" + action + "' (expected add, list or revoke)");
}

// A consistent snapshot, safe while the server runs (backupDatabase, sqlite.hpp).
int backupCommand(std::span<const std::string> arguments) {
  std::string target;
  DatabaseChoice database;
  host::OptionTable table("usage: rams-server backup --to FILE [--data-dir DIR | --db FILE]\n"
                          "A consistent copy of the database, safe while the server runs.\n\n",
                          "");
  table.text("to", "FILE", &target, "where the copy goes (required)");
  database.addTo(table);
  if (!parseOrHelp(table, "backup", arguments)) return 0;
  if (target.empty()) throw std::invalid_argument("backup: --to FILE is required");
  const std::string path = database.path();
  if (isPostgresLocation(path)) {
    throw std::invalid_argument("backup: a PostgreSQL store is backed up with pg_dump or pg_basebackup (deploy/README.md)");
  }
  backupDatabase(path, target);
  std::cerr << "backup of " << path << " written to " << target << "\n";
  return 0;
}

int migrateCommand(std::span<const std::string> arguments) {
  DatabaseChoice database;
  host::OptionTable table("usage: rams-server migrate [--data-dir DIR | --db FILE]\n"
                          "Brings the database to this version's schema.\n\n",
                          "");
  database.addTo(table);
  if (!parseOrHelp(table, "migrate", arguments)) return 0;
  const std::string location = database.path();
  migrateStore(location);
  std::cerr << "schema at version " << (isPostgresLocation(location) ? kPgSchemaVersion : kSchemaVersion) << "\n";
  return 0;
}

Server* g_server = nullptr;

int serve(const std::vector<std::string>& args) {
  const ServerConfig config = parseServeArguments(args);
  setLogLevel(config.log_level);  // before the server opens, so LocalDevices logs in the chosen format too
  setLogFormat(config.log_format);
  // A file size limit (ulimit -f) must show up as a failed write, which ingest reports and retries, not kill the
  // server with SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);  // reload the TLS certificate (a renewal), then go on serving
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);  // every thread inherits this; one thread waits for the signal
  std::filesystem::create_directories(config.data_dir);
  std::unique_ptr<LocalDevices> local;
  if (!config.devices.empty()) local = std::make_unique<LocalDevices>(config);
  Server server(config);
  g_server = &server;
  server.start();
  std::cout << "rams-server listening on " << config.listen_address << ":" << server.port() << std::endl;
  if (local) local->start(server.port());
  int signal = 0;
  while (sigwait(&signals, &signal) == 0 && signal == SIGHUP) server.reloadTls();
  log(LogLevel::info, "shutdown", {{"signal", signal == SIGTERM ? "SIGTERM" : "SIGINT"}});
  if (local) local->stop();  // first, so what the devices sent last reaches the database
  server.stop();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    const std::span<const std::string> rest = args.empty() ? std::span<const std::string>() : std::span(args).subspan(1);
    if (!args.empty() && args[0] == "token") return tokenCommand(rest);
    if (!args.empty() && args[0] == "backup") return backupCommand(rest);
    if (!args.empty() && args[0] == "migrate") return migrateCommand(rest);
    for (const auto& arg : args) {
      if (arg == "--help" || arg == "-h" || arg == "help") {
        std::cout << serveHelp();
        return 0;
      }
    }
    if (!args.empty() && args[0] == "serve") args.erase(args.begin());
    return serve(args);
  } catch (const std::invalid_argument& error) {
    std::cerr << "rams-server: " << error.what() << "\n";
    return 2;
  } catch (const std::exception& error) {
    std::cerr << "rams-server: " << error.what() << "\n";
    return 1;
  }
}
