// REST: every route, roles, bad input -> 4xx JSON errors, OpenAPI document in step with the routes, CSV, static.
#include <algorithm>
#include <cctype>
#include <fstream>
#include <set>
#include <tuple>

#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

constexpr int64_t kT0 = 1'765'000'000'000'000'000;

class RestTest : public ServerFixture {
 protected:
  void SetUp() override {
    ServerFixture::SetUp();
    auto gateway = connectGateway();
    for (uint64_t seq = 1; seq <= 10; ++seq) {
      ASSERT_TRUE(gateway->send(makeBatch("dev-1", seq, kT0 + static_cast<int64_t>(seq - 1) * 100'000'000, 100)));
    }
    ASSERT_TRUE(waitAck(*gateway, "dev-1", 10));
  }
  HttpResult post(const std::string& target, const std::string& body, const std::string& token) {
    return httpRequest(port_, "POST", target, body, token);
  }
  int64_t createTest() {
    auto created = post("/api/v1/tests",
                        R"({"name":"sweep 1","aircraft":"D-EABC","notes":"n","start_ns":)" + std::to_string(kT0) +
                            R"(,"surfaces":[{"device":"dev-1","surface":"left elevator"}]})",
                        operator_token_);
    EXPECT_EQ(created.status, 201u) << created.body;
    return created.parsed()["id"].get<int64_t>();
  }
};

void expectError(const HttpResult& result, unsigned status, const std::string& code) {
  EXPECT_EQ(result.status, status) << result.body;
  const auto body = result.parsed();
  ASSERT_TRUE(body.is_object()) << result.body;
  EXPECT_EQ(body["code"], code) << result.body;
  EXPECT_TRUE(body["message"].is_string() && !body["message"].get<std::string>().empty());
}

TEST_F(RestTest, OpenApiDocumentsExactlyTheRoutes) {
  std::ifstream in(RAMS_SERVER_OPENAPI);
  const auto doc = json::parse(in, nullptr, false);
  ASSERT_FALSE(doc.is_discarded());
  std::set<std::pair<std::string, std::string>> documented, served;
  for (const auto& [path, item] : doc["paths"].items()) {
    for (const auto& [method, operation] : item.items()) {
      std::string upper = method;
      for (auto& c : upper) c = static_cast<char>(std::toupper(c));
      documented.emplace(upper, path);
      ASSERT_TRUE(operation.contains("responses")) << method << " " << path;
    }
  }
  for (const auto& route : httpRoutes()) served.insert(route);
  EXPECT_EQ(documented, served);
  // And each documented route really answers (anything but the router's own "no_route" / 405).
  for (const auto& [method, path] : documented) {
    std::string target = path;
    for (const auto& [name, value] : {std::pair<std::string, std::string>{"{serial}", "dev-1"}, {"{id}", "1"}, {"{kind}", "zero"}}) {
      if (auto at = target.find(name); at != std::string::npos) target.replace(at, name.size(), value);
    }
    const auto result = httpRequest(port_, method, target, "{}", admin_token_);
    EXPECT_NE(result.status, 405u) << method << " " << target;
    EXPECT_FALSE(result.status == 404 && result.parsed().value("code", "") == "no_route") << method << " " << target;
  }
}

TEST_F(RestTest, DevicesListDetailRename) {
  auto list = get(port_, "/api/v1/devices").parsed();
  ASSERT_EQ(list["devices"].size(), 1u);
  EXPECT_EQ(list["devices"][0]["serial"], "dev-1");
  EXPECT_TRUE(list["devices"][0]["live"]["connected"].is_boolean());
  auto renamed = httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", R"({"name":"left elevator"})", operator_token_);
  EXPECT_EQ(renamed.status, 200u) << renamed.body;
  EXPECT_EQ(get(port_, "/api/v1/devices/dev-1").parsed()["name"], "left elevator");
  expectError(get(port_, "/api/v1/devices/nope"), 404, "not_found");
  expectError(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", R"({"name":"x"})"), 403, "forbidden");
  expectError(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", R"({"name":"x"})", viewer_token_), 403, "forbidden");
  expectError(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", R"({"name":"x"})", "rams_bad"), 401, "unauthorized");
  expectError(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", R"({"name":5})", operator_token_), 400, "bad_body");
  expectError(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", "not json", operator_token_), 400, "bad_body");
  expectError(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", R"({"name":")" + std::string(500, 'x') + "\"}", operator_token_), 400, "bad_body");
}

TEST_F(RestTest, TestsLifecycleAndFilters) {
  const int64_t id = createTest();
  auto detail = get(port_, "/api/v1/tests/" + std::to_string(id)).parsed();
  EXPECT_EQ(detail["state"], "running");
  EXPECT_EQ(detail["operator"], "alice");  // defaults to the token's name
  EXPECT_EQ(detail["surfaces"][0]["surface"], "left elevator");
  EXPECT_EQ(get(port_, "/api/v1/tests?aircraft=D-EABC").parsed()["tests"].size(), 1u);
  EXPECT_EQ(get(port_, "/api/v1/tests?aircraft=OTHER").parsed()["tests"].size(), 0u);
  EXPECT_EQ(get(port_, "/api/v1/tests?device=dev-1&state=running").parsed()["tests"].size(), 1u);
  EXPECT_EQ(get(port_, "/api/v1/tests?state=stopped").parsed()["tests"].size(), 0u);
  auto stopped = post("/api/v1/tests/" + std::to_string(id) + "/stop", "", operator_token_);
  EXPECT_EQ(stopped.status, 200u) << stopped.body;
  EXPECT_EQ(stopped.parsed()["state"], "stopped");
  expectError(post("/api/v1/tests/" + std::to_string(id) + "/stop", "", operator_token_), 409, "conflict");
  auto data = get(port_, "/api/v1/tests/" + std::to_string(id) + "/measurements?max_points=100").parsed();
  ASSERT_EQ(data["series"].size(), 1u);
  EXPECT_EQ(data["series"][0]["device"], "dev-1");
  EXPECT_LE(data["series"][0]["count"].get<int64_t>(), 100);
  expectError(httpRequest(port_, "DELETE", "/api/v1/tests/" + std::to_string(id), "", operator_token_), 403, "forbidden");
  EXPECT_EQ(httpRequest(port_, "DELETE", "/api/v1/tests/" + std::to_string(id), "", admin_token_).status, 200u);
  expectError(get(port_, "/api/v1/tests/" + std::to_string(id)), 404, "not_found");
}

TEST_F(RestTest, BadIdsRangesAndBodiesAre4xx) {
  expectError(get(port_, "/api/v1/tests/abc"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/tests/0"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/tests/99999999999999999999999"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/tests/12345"), 404, "not_found");
  expectError(get(port_, "/api/v1/devices/dev-1/measurements?from_ns=10&to_ns=5"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/devices/dev-1/measurements?from_ns=-1"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/devices/dev-1/measurements?max_points=1"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/devices/dev-1/measurements?max_points=lots"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/tests?limit=0"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/tests?state=paused"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/commands/xyz"), 400, "bad_parameter");
  expectError(get(port_, "/api/v1/commands/77"), 404, "not_found");
  expectError(get(port_, "/api/v1/nothing"), 404, "no_route");
  expectError(get(port_, "/api/v1/devices/%zz"), 400, "bad_target");
  expectError(httpRequest(port_, "PUT", "/api/v1/devices", "", admin_token_), 405, "method_not_allowed");
  expectError(post("/api/v1/tests", "[]", operator_token_), 400, "bad_body");
  expectError(post("/api/v1/tests", R"({"aircraft":"x"})", operator_token_), 400, "bad_body");
  expectError(post("/api/v1/tests", R"({"name":"a","surfaces":"dev-1"})", operator_token_), 400, "bad_body");
  expectError(post("/api/v1/tests", R"({"name":"a","start_ns":-5})", operator_token_), 400, "bad_body");
  expectError(post("/api/v1/devices/dev-1/commands/explode", "{}", operator_token_), 404, "not_found");
  expectError(post("/api/v1/devices/dev-1/commands/zero", R"({"timeout_ms":1})", operator_token_), 400, "bad_body");
  expectError(post("/api/v1/devices/dev-1/commands/zero", R"({"args":[1]})", operator_token_), 400, "bad_body");
  expectError(post("/api/v1/devices/ghost/commands/zero", "{}", operator_token_), 404, "not_found");
  expectError(post("/api/v1/devices/dev-1/commands/zero", "{}", viewer_token_), 403, "forbidden");
  // Over the body limit: 413, and the server keeps serving.
  expectError(post("/api/v1/tests", R"({"name":")" + std::string(200'000, 'x') + "\"}", operator_token_), 413, "too_large");
  EXPECT_EQ(get(port_, "/healthz").status, 200u);
}

TEST_F(RestTest, CsvExportIsStreamedChunked) {
  auto csv = get(port_, "/api/v1/devices/dev-1/export.csv?from_ns=0&to_ns=4000000000000000000");
  EXPECT_EQ(csv.status, 200u);
  EXPECT_TRUE(csv.chunked);
  EXPECT_EQ(csv.content_type, "text/csv; charset=utf-8");
  const auto lines = std::count(csv.body.begin(), csv.body.end(), '\n');
  EXPECT_EQ(lines, 1001);
  EXPECT_EQ(csv.body.substr(0, csv.body.find('\n')), "device,t_ns,angle_rad,angle_deg,sigma_rad,stationary,bias_radps,status,time_utc,surface");
  EXPECT_EQ(csv.body.substr(csv.body.find('\n') + 1, 6), "dev-1,");
  const int64_t id = createTest();
  auto test_csv = get(port_, "/api/v1/tests/" + std::to_string(id) + "/export.csv?to_ns=4000000000000000000");
  EXPECT_EQ(test_csv.status, 200u);
  EXPECT_EQ(std::count(test_csv.body.begin(), test_csv.body.end(), '\n'), 1001);
  expectError(get(port_, "/api/v1/tests/" + std::to_string(id) + "/export.csv?device=other"), 404, "not_found");
}

// HTTP/1.0 has no chunked encoding: the body is sent as it is, Connection: close, and ends with the connection.
TEST_F(RestTest, CsvExportOverHttp10EndsWithTheConnection) {
  const auto raw = rawExchange(port_,
                               "GET /api/v1/devices/dev-1/export.csv?from_ns=0&to_ns=4000000000000000000 HTTP/1.0\r\n"
                               "Host: 127.0.0.1\r\n\r\n",
                               std::chrono::milliseconds(20000));
  ASSERT_TRUE(raw.closed_by_server);
  const auto end_of_header = raw.received.find("\r\n\r\n");
  ASSERT_NE(end_of_header, std::string::npos) << raw.received.substr(0, 300);
  std::string header = raw.received.substr(0, end_of_header);
  std::transform(header.begin(), header.end(), header.begin(), [](unsigned char c) { return std::tolower(c); });
  EXPECT_EQ(header.rfind("http/1.0 200", 0), 0u) << header;
  EXPECT_NE(header.find("connection: close"), std::string::npos) << header;
  EXPECT_EQ(header.find("transfer-encoding"), std::string::npos) << header;
  EXPECT_EQ(header.find("content-length"), std::string::npos) << header;
  const std::string body = raw.received.substr(end_of_header + 4);
  EXPECT_EQ(body, get(port_, "/api/v1/devices/dev-1/export.csv?from_ns=0&to_ns=4000000000000000000").body);
  EXPECT_EQ(std::count(body.begin(), body.end(), '\n'), 1001);
}

TEST_F(RestTest, StaticFilesAndTraversal) {
  expectError(get(port_, "/"), 404, "not_found");  // no dashboard yet
  {
    std::ofstream(dir_.path() / "web" / "index.html") << "<h1>RAMS</h1>";
    std::ofstream(dir_.path() / "secret.txt") << "secret";
  }
  auto index = get(port_, "/");
  EXPECT_EQ(index.status, 200u);
  EXPECT_EQ(index.body, "<h1>RAMS</h1>");
  EXPECT_EQ(index.content_type, "text/html; charset=utf-8");
  EXPECT_EQ(index.cache_control, "no-cache");
  // A Vite build: hashed assets are immutable, the rest revalidates; MIME types the browser insists on.
  std::filesystem::create_directories(dir_.path() / "web" / "assets");
  for (const char* name : {"index-4f9a1c2B.js", "index-Dk3_x9aQ.css", "logo.svg", "inter-latin-5b2c7d1e.woff2"}) {
    std::ofstream(dir_.path() / "web" / "assets" / name) << "x";
  }
  const std::vector<std::tuple<std::string, std::string, std::string>> expected{
      {"/assets/index-4f9a1c2B.js", "text/javascript; charset=utf-8", "public, max-age=31536000, immutable"},
      {"/assets/index-Dk3_x9aQ.css", "text/css; charset=utf-8", "public, max-age=31536000, immutable"},
      {"/assets/logo.svg", "image/svg+xml", "no-cache"},
      {"/assets/inter-latin-5b2c7d1e.woff2", "font/woff2", "public, max-age=31536000, immutable"}};
  for (const auto& [target, type, cache] : expected) {
    const auto asset = get(port_, target);
    EXPECT_EQ(asset.status, 200u) << target;
    EXPECT_EQ(asset.content_type, type) << target;
    EXPECT_EQ(asset.cache_control, cache) << target;
  }
  // Dashboard routes (no extension) reload into index.html; a missing asset or API path is still a 404.
  EXPECT_EQ(get(port_, "/devices/dev-1").body, "<h1>RAMS</h1>");
  expectError(get(port_, "/assets/missing-12345678.js"), 404, "not_found");
  expectError(get(port_, "/api/v1/nothing"), 404, "no_route");
  for (const std::string& bad : std::vector<std::string>{"/../secret.txt", "/%2e%2e/secret.txt", "/a/../../secret.txt", "/..%2fsecret.txt", "//etc/passwd"}) {
    auto result = get(port_, bad);
    EXPECT_EQ(result.status, 404u) << bad;
    EXPECT_EQ(result.body.find("secret"), std::string::npos) << bad;
  }
}

TEST(WebRootTest, DefaultIsWebDistOfTheCurrentDirectoryWhenPresent) {
  TempDir dir;
  const auto previous = std::filesystem::current_path();
  std::filesystem::current_path(dir.path());
  const std::string without = defaultWebRoot();
  std::filesystem::create_directories(dir.path() / "web" / "dist");
  const std::string with = defaultWebRoot();
  std::filesystem::current_path(previous);
  EXPECT_EQ(with, "web/dist");
  // Elsewhere: this checkout's web/dist once the dashboard is built, else web/dist relative to the directory.
  EXPECT_TRUE(without == "web/dist" || without == std::string(RAMS_SOURCE_DIR) + "/web/dist") << without;
  ServerConfig config = parseServeArguments({});
  EXPECT_FALSE(config.web_root.empty());
  EXPECT_EQ(parseServeArguments({"--web-root", "/srv/rams"}).web_root, "/srv/rams");
}

TEST_F(RestTest, HealthAndMetrics) {
  EXPECT_EQ(get(port_, "/healthz").parsed()["status"], "ok");
  const auto metrics = get(port_, "/metrics", viewer_token_);
  EXPECT_EQ(metrics.status, 200u);
  for (const char* name : {"rams_ingest_rows_total 1000", "rams_writer_queue_depth", "rams_gateways_connected",
                           "rams_browsers_connected", "rams_db_commit_seconds_last", "rams_ingest_rows_per_second"}) {
    EXPECT_NE(metrics.body.find(name), std::string::npos) << name;
  }
}

class PrivateRestTest : public ServerFixture {
  void configure(ServerConfig& config) override { config.anonymous_viewer = false; }
};

TEST_F(PrivateRestTest, WithoutAnonymousViewerEveryApiCallNeedsAToken) {
  expectError(get(port_, "/api/v1/devices"), 401, "unauthorized");
  EXPECT_EQ(get(port_, "/api/v1/devices", viewer_token_).status, 200u);
  EXPECT_EQ(get(port_, "/healthz").status, 200u);
  WsClient live(port_, "/ws/live");
  EXPECT_FALSE(live.connected());
  WsClient with_token(port_, "/ws/live?token=" + viewer_token_);
  EXPECT_TRUE(with_token.connected());
}

}  // namespace
}  // namespace rams::server::testing
