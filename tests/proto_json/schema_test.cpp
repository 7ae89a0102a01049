// The JSON Schemas in proto/schema/ agree with the vectors, the README examples and the serializer.
// A small validator for the subset of draft 2020-12 the schemas use; a schema using any other keyword fails.
#include <gtest/gtest.h>

#include <set>

#include "rams/proto/json/codec.hpp"
#include "test_files.hpp"

namespace rams::proto::json {
namespace {

using nlohmann::json;
using test::filesIn;
using test::readFile;
using test::readVector;
using test::sourcePath;

const std::set<std::string> kSupportedKeywords = {
    "$schema", "$id",      "title",     "description", "type",      "required",  "properties", "enum",
    "const",   "items",    "minItems",  "maxItems",    "minLength", "maxLength", "minimum",    "maximum"};

bool hasType(const json& value, const json& types) {
  if (types.is_array()) {
    return std::any_of(types.begin(), types.end(), [&](const json& type) { return hasType(value, type); });
  }
  const std::string type = types.get<std::string>();
  if (type == "object") return value.is_object();
  if (type == "array") return value.is_array();
  if (type == "string") return value.is_string();
  if (type == "integer") return value.is_number_integer();
  if (type == "number") return value.is_number();
  if (type == "boolean") return value.is_boolean();
  if (type == "null") return value.is_null();
  return false;
}

std::size_t codePoints(const std::string& text) {
  std::size_t count = 0;
  for (const char c : text) count += (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  return count;
}

// Appends a line per violation to problems.
void validate(const json& value, const json& schema, const std::string& path, std::vector<std::string>& problems) {
  const auto problem = [&](const std::string& what) { problems.push_back((path.empty() ? "/" : path) + ": " + what); };
  for (const auto& [keyword, argument] : schema.items()) {
    if (!kSupportedKeywords.count(keyword)) problem("schema uses unsupported keyword " + keyword);
  }
  if (schema.contains("type") && !hasType(value, schema["type"])) {
    problem("is not of type " + schema["type"].dump());
    return;
  }
  if (schema.contains("const") && value != schema["const"]) problem("is not " + schema["const"].dump());
  if (schema.contains("enum")) {
    const auto& options = schema["enum"];
    if (std::find(options.begin(), options.end(), value) == options.end()) problem("not in enum " + options.dump());
  }
  if (value.is_number()) {
    const double x = value.get<double>();
    if (schema.contains("minimum") && x < schema["minimum"].get<double>()) problem("below minimum");
    if (schema.contains("maximum") && x > schema["maximum"].get<double>()) problem("above maximum");
    // exact comparison for large integers, where double rounding would hide an off-by-one
    if (value.is_number_unsigned() && schema.contains("maximum") && schema["maximum"].is_number_unsigned() &&
        value.get<std::uint64_t>() > schema["maximum"].get<std::uint64_t>()) {
      problem("above maximum");
    }
  }
  if (value.is_string()) {
    const std::size_t length = codePoints(value.get<std::string>());
    if (schema.contains("minLength") && length < schema["minLength"].get<std::size_t>()) problem("too short");
    if (schema.contains("maxLength") && length > schema["maxLength"].get<std::size_t>()) problem("too long");
  }
  if (value.is_array()) {
    if (schema.contains("minItems") && value.size() < schema["minItems"].get<std::size_t>()) problem("too few items");
    if (schema.contains("maxItems") && value.size() > schema["maxItems"].get<std::size_t>()) problem("too many items");
    if (schema.contains("items")) {
      for (std::size_t i = 0; i < value.size(); ++i) {
        validate(value[i], schema["items"], path + "/" + std::to_string(i), problems);
      }
    }
  }
  if (value.is_object()) {
    if (schema.contains("required")) {
      for (const auto& key : schema["required"]) {
        if (!value.contains(key.get<std::string>())) problem("missing required " + key.get<std::string>());
      }
    }
    if (schema.contains("properties")) {
      for (const auto& [key, sub_schema] : schema["properties"].items()) {
        if (value.contains(key)) validate(value[key], sub_schema, path + "/" + key, problems);
      }
    }
  }
}

json loadSchema(const std::string& type) {
  return json::parse(readFile(sourcePath("proto/schema/" + type + ".schema.json")));
}

// Empty when text is a JSON object valid against the schema of its "type".
std::vector<std::string> schemaProblems(const std::string& text) {
  const json value = json::parse(text, nullptr, false);
  if (!value.is_object() || !value.contains("type") || !value["type"].is_string()) return {"not a typed object"};
  const auto path = sourcePath("proto/schema/" + value["type"].get<std::string>() + ".schema.json");
  if (!std::filesystem::exists(path)) return {"no schema file " + path.string()};
  std::vector<std::string> problems;
  validate(value, json::parse(readFile(path)), "", problems);
  return problems;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string text;
  for (const auto& line : lines) text += line + "\n";
  return text;
}

// One default-constructed struct per message type.
template <class... T>
std::vector<Message> defaultMessages(std::variant<T...>*) {
  return {Message{T{}}...};
}

// Object keys written, as JSON paths ("stats/frames"); arrays of objects use "committed/*/seq".
void collectKeys(const json& value, const std::string& prefix, std::set<std::string>& keys) {
  if (value.is_object()) {
    for (const auto& [key, child] : value.items()) {
      keys.insert(prefix + key);
      collectKeys(child, prefix + key + "/", keys);
    }
  } else if (value.is_array()) {
    for (const auto& child : value) collectKeys(child, prefix + "*/", keys);
  }
}

void collectSchemaKeys(const json& schema, const std::string& prefix, std::set<std::string>& keys) {
  if (schema.contains("properties")) {
    for (const auto& [key, child] : schema["properties"].items()) {
      keys.insert(prefix + key);
      collectSchemaKeys(child, prefix + key + "/", keys);
    }
  }
  if (schema.contains("items")) collectSchemaKeys(schema["items"], prefix + "*/", keys);
}

TEST(Schemas, OneDraft202012SchemaPerMessageTypeUsingOnlyTheSupportedSubset) {
  const auto files = filesIn("proto/schema", ".json");
  EXPECT_EQ(files.size(), std::variant_size_v<Message>);
  for (const Message& message : defaultMessages(static_cast<Message*>(nullptr))) {
    const std::string type = typeName(message);
    SCOPED_TRACE(type);
    const json schema = loadSchema(type);
    EXPECT_EQ(schema["$schema"], "https://json-schema.org/draft/2020-12/schema");
    EXPECT_EQ(schema["title"], type);
    EXPECT_EQ(schema["properties"]["type"]["const"], type);
    std::vector<std::string> problems;
    validate(json::object(), schema, "", problems);  // walks the keywords of the top level
    for (const auto& line : problems) EXPECT_EQ(line.find("unsupported keyword"), std::string::npos) << line;
  }
}

TEST(Schemas, EveryVectorValidatesAgainstItsSchema) {
  std::vector<std::filesystem::path> files = filesIn("proto/vectors/json/valid", ".json");
  const auto equivalent = filesIn("proto/vectors/json/equivalent", ".json");
  files.insert(files.end(), equivalent.begin(), equivalent.end());
  for (const auto& file : files) {
    SCOPED_TRACE(file.filename().string());
    const auto problems = schemaProblems(readFile(file));
    EXPECT_TRUE(problems.empty()) << joined(problems);
  }
}

// Where a schema can express the rule (types, ranges, required fields, sizes), it rejects the same
// invalid vectors the parser rejects. (Unit vectors, count == column length etc. are parser-only.)
TEST(Schemas, SchemaRejectsInvalidVectorsWhoseRuleItCanExpress) {
  std::istringstream lines(readFile(sourcePath("proto/vectors/json/invalid/expected.tsv")));
  std::string line;
  int checked = 0;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string file, code, field;
    std::getline(fields, file, '\t');
    std::getline(fields, code, '\t');
    std::getline(fields, field, '\t');
    if (field.rfind("args.", 0) == 0) continue;  // kind-specific command arguments: parser-only rules
    if (code != "missing_field" && code != "wrong_type" && code != "out_of_range" && code != "too_large") continue;
    const std::string text = readFile(sourcePath("proto/vectors/json/invalid/" + file));
    const json value = json::parse(text, nullptr, false);
    if (!value.is_object() || !value.contains("type") || !value["type"].is_string()) continue;
    if (value["type"] == "event" && value.value("kind", "") == "fault" && !value.contains("code")) continue;
    SCOPED_TRACE(file);
    ++checked;
    EXPECT_FALSE(schemaProblems(text).empty()) << "schema accepts what the parser rejects (" << code << ")";
  }
  EXPECT_GE(checked, 25);
}

// Every field the serializer writes is declared in the schema, and every field the schema requires is
// always written: the structs and the schemas cannot drift apart.
TEST(Schemas, SerializerWritesExactlyTheDeclaredFields) {
  std::vector<Message> messages = defaultMessages(static_cast<Message*>(nullptr));
  for (const auto& file : filesIn("proto/vectors/json/valid", ".json")) {
    const ParseResult result = parseMessage(readVector(file));
    ASSERT_TRUE(std::holds_alternative<Message>(result)) << file;
    messages.push_back(std::get<Message>(result));
  }
  for (const Message& message : messages) {
    const std::string type = typeName(message);
    SCOPED_TRACE(type);
    const json written = json::parse(serialize(message));
    const json schema = loadSchema(type);
    std::set<std::string> written_keys, declared_keys;
    collectKeys(written, "", written_keys);
    collectSchemaKeys(schema, "", declared_keys);
    for (const auto& key : written_keys) {
      if (key.rfind("args/", 0) == 0) continue;  // command args are free-form beyond the declared ones
      EXPECT_TRUE(declared_keys.count(key)) << "written but not in the schema: " << key;
    }
    for (const auto& key : schema["required"]) EXPECT_TRUE(written.contains(key.get<std::string>())) << key;
  }
}

// The ```json blocks of proto/README.md section 2.
std::vector<std::string> readmeExamples() {
  const std::string readme = readFile(sourcePath("proto/README.md"));
  const std::size_t start = readme.find("## 2. Framed JSON");
  const std::size_t stop = readme.find("\n## ", start + 1);
  const std::string section = readme.substr(start, stop == std::string::npos ? std::string::npos : stop - start);
  std::vector<std::string> examples;
  const std::string open = "```json\n";
  for (std::size_t at = section.find(open); at != std::string::npos; at = section.find(open, at)) {
    const std::size_t body = at + open.size();
    const std::size_t close = section.find("```", body);
    if (close == std::string::npos) break;
    examples.push_back(section.substr(body, close - body));
    at = close + 3;
  }
  return examples;
}

TEST(Readme, EveryExampleParsesAndValidatesAndEveryTypeHasOne) {
  const auto examples = readmeExamples();
  std::set<std::string> types;
  for (const auto& example : examples) {
    SCOPED_TRACE(example);
    const ParseResult result = parseMessage(example);
    const auto* message = std::get_if<Message>(&result);
    ASSERT_NE(message, nullptr) << std::get<ParseError>(result).message;
    types.insert(typeName(*message));
    const auto problems = schemaProblems(example);
    EXPECT_TRUE(problems.empty()) << joined(problems);
  }
  EXPECT_EQ(types.size(), std::variant_size_v<Message>);
}

}  // namespace
}  // namespace rams::proto::json
