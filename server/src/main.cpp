// rams-server: serve (default), token add|list|revoke, backup, migrate. See --help.
#include <sqlite3.h>

#include <csignal>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <thread>

#include "local_devices.hpp"
#include "rest_json.hpp"
#include "rams/proto/json/names.hpp"
#include "rams/server/config.hpp"
#include "rams/server/log.hpp"
#include "rams/server/server.hpp"
#include "rams/server/store.hpp"

using namespace rams::server;

namespace {

// --db FILE or --data-dir DIR (default data directory) for the maintenance subcommands.
std::string databaseArgument(std::vector<std::string>& args) {
  std::string db, dir;
  std::vector<std::string> rest;
  for (size_t i = 0; i < args.size(); ++i) {
    if ((args[i] == "--db" || args[i] == "--data-dir") && i + 1 < args.size()) {
      (args[i] == "--db" ? db : dir) = args[i + 1];
      ++i;
    } else {
      rest.push_back(args[i]);
    }
  }
  args = rest;
  if (!db.empty()) return db;
  ServerConfig config;
  config.data_dir = dir.empty() ? defaultDataDir() : dir;
  std::filesystem::create_directories(config.data_dir);
  return config.databasePath();
}

std::string option(std::vector<std::string>& args, const std::string& name, const std::string& fallback) {
  for (size_t i = 0; i + 1 < args.size(); ++i) {
    if (args[i] == name) {
      std::string value = args[i + 1];
      args.erase(args.begin() + static_cast<long>(i), args.begin() + static_cast<long>(i) + 2);
      return value;
    }
  }
  return fallback;
}

std::unique_ptr<Database> openMigrated(const std::string& path) {
  auto db = std::make_unique<Database>(path, Database::Mode::read_write);
  configureConnection(*db, true);
  migrate(*db);
  return db;
}

int tokenCommand(std::vector<std::string> args) {
  if (args.empty()) throw std::invalid_argument("token: expected add, list or revoke");
  const std::string action = args[0];
  args.erase(args.begin());
  const std::string path = databaseArgument(args);
  if (action == "add") {
    const std::string role_text = option(args, "--role", "");
    const auto role = parseRole(role_text);
    if (!role) throw std::invalid_argument("token add: --role must be viewer, operator, admin or gateway");
    const std::string name = option(args, "--name", role_text);
    // A gateway token speaks for the gateway id it is named after, so the name follows that id's rule.
    if (*role == Role::gateway && !rams::proto::json::isValidName(name)) {
      throw std::invalid_argument("token add --role gateway: --name is the gateway id it speaks for and must be " +
                                  std::string(rams::proto::json::kNameRule));
    }
    if (!args.empty()) throw std::invalid_argument("token add: unexpected argument '" + args[0] + "'");
    auto db = openMigrated(path);
    const std::string token = newToken();
    const int64_t id = store::addToken(*db, name, *role, token, nowNs());
    std::cerr << "token " << id << " (" << name << ", " << role_text
              << ") created; it is shown only now, the server stores only a salted SHA-256 of it:\n";
    std::cout << token << "\n";
    return 0;
  }
  if (action == "list") {
    auto db = openMigrated(path);
    std::cout << rest::toJson(store::listTokens(*db)).dump(2) << "\n";
    return 0;
  }
  if (action == "revoke") {
    if (args.size() != 1) throw std::invalid_argument("token revoke: expected one token id");
    auto db = openMigrated(path);
    if (!store::revokeToken(*db, std::stoll(args[0]))) {
      std::cerr << "no active token with id " << args[0] << "\n";
      return 1;
    }
    std::cerr << "token " << args[0] << " revoked\n";
    return 0;
  }
  throw std::invalid_argument("token: unknown action '" + action + "'");
}

// A consistent snapshot, safe while the server runs (backupDatabase, sqlite.hpp).
int backupCommand(std::vector<std::string> args) {
  const std::string target = option(args, "--to", "");
  const std::string path = databaseArgument(args);
  if (target.empty()) throw std::invalid_argument("backup: --to FILE is required");
  if (!args.empty()) throw std::invalid_argument("backup: unexpected argument '" + args[0] + "'");
  backupDatabase(path, target);
  std::cerr << "backup of " << path << " written to " << target << "\n";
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
  for (const auto& arg : args) {
    if (arg == "--help" || arg == "-h" || arg == "help") {
      std::cout << serveHelp();
      return 0;
    }
  }
  try {
    if (!args.empty() && args[0] == "token") return tokenCommand({args.begin() + 1, args.end()});
    if (!args.empty() && args[0] == "backup") return backupCommand({args.begin() + 1, args.end()});
    if (!args.empty() && args[0] == "migrate") {
      std::vector<std::string> rest(args.begin() + 1, args.end());
      openMigrated(databaseArgument(rest));
      std::cerr << "schema at version " << kSchemaVersion << "\n";
      return 0;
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
