#include "rams/host/options.hpp"

#include <boost/program_options/errors.hpp>
#include <boost/program_options/parsers.hpp>
#include <boost/program_options/value_semantic.hpp>
#include <boost/program_options/variables_map.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

namespace rams::host {

namespace {

// A value refused by its option's check; the message already names the option.
struct OptionFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

template <class T>
std::string numberText(T value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

// A scalar option given twice (on the command line, or in the file) keeps its last value.
void keepLast(po::parsed_options& parsed, const po::options_description& description) {
  std::set<std::string> seen;
  std::vector<po::option> kept;
  for (auto it = parsed.options.rbegin(); it != parsed.options.rend(); ++it) {
    const auto* option = description.find_nothrow(it->string_key, false, false, false);
    const bool repeatable = option != nullptr && option->semantic()->is_composing();
    if (repeatable || it->string_key.empty() || seen.insert(it->string_key).second) kept.push_back(*it);
  }
  std::reverse(kept.begin(), kept.end());
  parsed.options = std::move(kept);
}

// The file's values of the options in `replaced` (item lists) that the flags already gave are not used.
void dropOverridden(po::parsed_options& from_file, const po::variables_map& from_flags,
                    const std::set<std::string>& replaced) {
  std::erase_if(from_file.options, [&](const po::option& option) {
    return replaced.count(option.string_key) > 0 && from_flags.count(option.string_key) > 0;
  });
}

}  // namespace

std::string trimBlanks(const std::string& text) {
  const auto first = text.find_first_not_of(" \t\r");
  if (first == std::string::npos) return {};
  return text.substr(first, text.find_last_not_of(" \t\r") - first + 1);
}

Result<std::int64_t> parseInteger(const std::string& text, std::int64_t minimum, std::int64_t maximum) {
  std::int64_t value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error != std::errc{} || end != text.data() + text.size() || value < minimum || value > maximum)
    return Error{"expected an integer in " + numberText(minimum) + ".." + numberText(maximum) + ", got '" + text + "'"};
  return value;
}

Result<std::uint64_t> parseUnsigned(const std::string& text, std::uint64_t minimum, std::uint64_t maximum) {
  std::uint64_t value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error != std::errc{} || end != text.data() + text.size() || value < minimum || value > maximum) {
    const std::string range = maximum == std::numeric_limits<std::uint64_t>::max()
                                  ? ">= " + numberText(minimum)
                                  : "in " + numberText(minimum) + ".." + numberText(maximum);
    return Error{"expected an integer " + range + ", got '" + text + "'"};
  }
  return value;
}

Result<double> parseReal(const std::string& text, double minimum, double maximum) {
  double value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error != std::errc{} || end != text.data() + text.size() || !(value >= minimum) ||
      !(value <= maximum))
    return Error{"expected a number in " + numberText(minimum) + ".." + numberText(maximum) + ", got '" + text + "'"};
  return value;
}

Result<bool> parseBoolean(const std::string& text) {
  if (text == "true" || text == "1" || text == "yes") return true;
  if (text == "false" || text == "0" || text == "no") return false;
  return Error{"expected true or false, got '" + text + "'"};
}

std::string describeOptionError(const po::error& error) {
  if (const auto* unknown = dynamic_cast<const po::unknown_option*>(&error))
    return "unknown option '" + unknown->get_option_name() + "'";
  if (const auto* syntax = dynamic_cast<const po::invalid_command_line_syntax*>(&error)) {
    if (syntax->kind() == po::invalid_syntax::missing_parameter)
      return "option '" + syntax->get_option_name() + "' needs a value";
    if (syntax->kind() == po::invalid_syntax::extra_parameter)
      return "option '" + syntax->get_option_name() + "' takes no value";
  }
  return error.what();
}

OptionTable::OptionTable(std::string usage, std::string epilogue, std::size_t column)
    : usage_(std::move(usage)),
      epilogue_(std::move(epilogue)),
      column_(column),
      description_(std::make_shared<po::options_description>()) {}

OptionTable& OptionTable::add(const char* name, const char* placeholder, const char* help, bool listed,
                              po::value_semantic* semantic) {
  description_->add_options()(name, semantic, help);
  entries_.push_back({name, placeholder, help, listed});
  return *this;
}

po::value_semantic* OptionTable::scalar(const char* name, Apply apply, bool switch_alone) {
  auto* semantic = po::value<std::string>()->notifier([name = std::string(name), apply](const std::string& text) {
    if (auto applied = apply(text); !applied) throw OptionFailure("option '--" + name + "': " + applied.error());
  });
  if (switch_alone) semantic->implicit_value("true");
  return semantic;
}

OptionTable& OptionTable::value(const char* name, const char* placeholder, const char* help, Apply apply) {
  return add(name, placeholder, help, true, scalar(name, std::move(apply)));
}

OptionTable& OptionTable::text(const char* name, const char* placeholder, std::string* target, const char* help,
                               std::function<Result<void>(const std::string&)> check) {
  return value(name, placeholder, help, [target, check](const std::string& text) -> Result<void> {
    if (check)
      if (auto checked = check(text); !checked) return checked;
    *target = text;
    return {};
  });
}

OptionTable& OptionTable::list(const char* name, const char* placeholder, std::vector<std::string>* target,
                               const char* help) {
  auto* semantic = po::value<std::vector<std::string>>()->composing()->notifier(
      [name = std::string(name), target](const std::vector<std::string>& values) {
        for (const auto& value : values)
          if (value.empty()) throw OptionFailure("option '--" + name + "': empty value");
        *target = values;
      });
  return add(name, placeholder, help, true, semantic);
}

OptionTable& OptionTable::itemList(const char* name, const char* placeholder, std::vector<std::string>* target,
                                   const char* help, std::function<Result<void>(const std::string&)> check) {
  flags_replace_file_.insert(name);
  auto* semantic = po::value<std::vector<std::string>>()->composing()->notifier(
      [name = std::string(name), target, check](const std::vector<std::string>& values) {
        std::vector<std::string> items;
        for (const auto& value : values) {
          std::size_t start = 0;
          while (true) {
            const auto comma = value.find(',', start);
            const std::string raw = value.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
            const std::string item = trimBlanks(raw);
            const std::string where = "option '--" + name + "'";
            if (item.empty()) throw OptionFailure(where + ": empty item in '" + value + "'");
            if (std::find(items.begin(), items.end(), item) != items.end())
              throw OptionFailure(where + ": '" + item + "' given twice");
            if (check)
              if (auto checked = check(item); !checked) throw OptionFailure(where + ": " + checked.error());
            items.push_back(item);
            if (comma == std::string::npos) break;
            start = comma + 1;
          }
        }
        *target = std::move(items);
      });
  return add(name, placeholder, help, true, semantic);
}

OptionTable& OptionTable::milliseconds(const char* name, std::chrono::milliseconds* target, std::int64_t minimum,
                                       std::int64_t maximum, const char* help) {
  return value(name, "MS", help, [target, minimum, maximum](const std::string& text) -> Result<void> {
    auto parsed = parseInteger(text, minimum, maximum);
    if (!parsed) return Error{"milliseconds " + parsed.error().substr(std::string("expected an integer ").size())};
    *target = std::chrono::milliseconds(*parsed);
    return {};
  });
}

OptionTable& OptionTable::boolean(const char* name, const char* placeholder, bool* target, const char* help,
                                  bool switch_alone) {
  auto apply = [target](const std::string& text) -> Result<void> {
    auto parsed = parseBoolean(text);
    if (!parsed) return Error{parsed.error()};
    *target = *parsed;
    return {};
  };
  return add(name, placeholder, help, true, scalar(name, apply, switch_alone));
}

OptionTable& OptionTable::hidden(const char* name, Apply apply) {
  return add(name, "", "", false, scalar(name, std::move(apply)));
}

OptionTable& OptionTable::configFile(ConfigFileFormat format, const char* help) {
  has_config_ = true;
  config_format_ = format;
  return add("config", "FILE", help, true, po::value<std::string>());
}

OptionTable& OptionTable::logging(LogFormat default_format) {
  log_format_ = default_format;
  value("log-level", "LEVEL", "debug, info, warn, error (default info)", [this](const std::string& text) -> Result<void> {
    const auto level = parseLogLevel(text);
    if (!level) return Error{"expected debug, info, warn or error, got '" + text + "'"};
    log_level_ = *level;
    return {};
  });
  const std::string help = std::string("log records on stderr as text lines or JSON lines (default ") +
                           (default_format == LogFormat::json ? "json" : "text") + ")";
  format_help_ = help;
  return value("log-format", "FORMAT", format_help_.c_str(), [this](const std::string& text) -> Result<void> {
    const auto format = parseLogFormat(text);
    if (!format) return Error{"expected text or json, got '" + text + "'"};
    log_format_ = *format;
    return {};
  });
}

void OptionTable::applyLogging() const {
  setLogLevel(log_level_);
  setLogFormat(log_format_);
}

Result<void> OptionTable::loadConfigFile(const std::string& path, po::variables_map& values) {
  std::ifstream in(path);
  if (!in) return Error{"config file '" + path + "' cannot be read"};
  try {
    if (config_format_ == ConfigFileFormat::key_value) {
      auto parsed = po::parse_config_file(in, *description_);
      keepLast(parsed, *description_);
      dropOverridden(parsed, values, flags_replace_file_);
      po::store(parsed, values);
      return {};
    }
    const auto document = nlohmann::json::parse(in, nullptr, false);
    if (document.is_discarded() || !document.is_object())
      return Error{"config file '" + path + "' is not a JSON object"};
    po::parsed_options parsed(description_.get());
    for (const auto& [key, value] : document.items()) {
      const auto add = [&parsed, &key](const nlohmann::json& item) {
        po::option option(key, {item.is_string() ? item.get<std::string>() : item.dump()});
        option.original_tokens = {key};
        parsed.options.push_back(std::move(option));
      };
      if (value.is_array()) {
        for (const auto& item : value) add(item);
      } else {
        add(value);
      }
    }
    dropOverridden(parsed, values, flags_replace_file_);
    po::store(parsed, values);
  } catch (const po::error& error) {
    return Error{"config file '" + path + "': " + describeOptionError(error)};
  }
  return {};
}

Result<bool> OptionTable::parse(std::span<const std::string> arguments) {
  for (const auto& argument : arguments)
    if (argument == "--help" || argument == "-h") return true;
  po::variables_map values;
  try {
    auto parsed = po::command_line_parser(std::vector<std::string>(arguments.begin(), arguments.end()))
                      .options(*description_)
                      .style(kLongOptionStyle)
                      .run();
    for (const auto& option : parsed.options) {
      if (option.position_key != -1 || option.string_key.empty()) {
        const std::string token = option.original_tokens.empty() ? "" : option.original_tokens.front();
        return Error{"unexpected argument '" + token + "' (options start with --; see --help)"};
      }
    }
    keepLast(parsed, *description_);
    po::store(parsed, values);
    if (has_config_ && values.count("config"))
      if (auto loaded = loadConfigFile(values["config"].as<std::string>(), values); !loaded) return Error{loaded.error()};
    po::notify(values);
  } catch (const OptionFailure& failure) {
    return Error{failure.what()};
  } catch (const po::error& error) {
    return Error{describeOptionError(error) + " (see --help)"};
  }
  return false;
}

Result<bool> OptionTable::parse(int argc, const char* const* argv) {
  const std::vector<std::string> arguments(argv + std::min(argc, 1), argv + argc);
  return parse(arguments);
}

std::string OptionTable::help() const {
  constexpr std::size_t kWidth = 116;
  std::string out = usage_;
  const auto describe = [&](std::string head, const std::string& help) {
    std::size_t at = head.size();
    if (at + 2 > column_) {
      head += "  ";
      at += 2;
    } else {
      head.append(column_ - at, ' ');
      at = column_;
    }
    std::istringstream words(help);
    std::string word;
    bool first = true;
    while (words >> word) {
      if (!first && at + 1 + word.size() > kWidth) {
        head += '\n';
        head.append(column_, ' ');
        at = column_;
        first = true;
      }
      if (!first) {
        head += ' ';
        ++at;
      }
      head += word;
      at += word.size();
      first = false;
    }
    out += head + "\n";
  };
  for (const auto& entry : entries_) {
    if (!entry.listed) continue;
    describe("  --" + entry.name + (entry.placeholder.empty() ? "" : " " + entry.placeholder), entry.help);
  }
  describe("  --help", "this text");
  out += epilogue_;
  return out;
}

}  // namespace rams::host
