#pragma once
// The options layer of every host program: Boost.Program_options reads the flags (--key=value or --key value)
// and the config file (--config FILE: KEY=VALUE lines, '#' starts a comment; or a JSON object for rams-server),
// an OptionTable says what each key is, checks its value and prints --help. Flags override the file; a flag
// given twice keeps the last value; list options (--device) collect every value from the file and the flags;
// item lists (--server a,b --server c) collect the flags' items, or else the file's.
// Every error names the option ("option '--baud': expected an integer in 50..4000000, got 'fast'").
// --log-level and --log-format (logging()) are the same in every program and set up rams/host/log.hpp.
#include <boost/program_options/cmdline.hpp>
#include <boost/program_options/options_description.hpp>
#include <boost/program_options/variables_map.hpp>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "rams/host/log.hpp"
#include "rams/host/result.hpp"

namespace rams::host {

namespace po = boost::program_options;

enum class ConfigFileFormat { key_value, json };

class OptionTable {
 public:
  /// usage: the text above the option list; epilogue: below it (both printed as they are by help()).
  /// column: where the option descriptions start in help().
  OptionTable(std::string usage, std::string epilogue, std::size_t column = 30);
  OptionTable(const OptionTable&) = delete;  // the checks refer to the table (--log-level, --log-format)
  OptionTable& operator=(const OptionTable&) = delete;

  /// A value handled by `apply`, which returns an error sentence for a bad value (without the option's name).
  using Apply = std::function<Result<void>(const std::string& value)>;
  OptionTable& value(const char* name, const char* placeholder, const char* help, Apply apply);
  /// A string stored as given; `check` may refuse it.
  OptionTable& text(const char* name, const char* placeholder, std::string* target, const char* help,
                    std::function<Result<void>(const std::string&)> check = {});
  /// Repeatable: every value from the file and the flags, in that order of the flags, then the file.
  OptionTable& list(const char* name, const char* placeholder, std::vector<std::string>* target, const char* help);
  /// Repeatable, each value also a comma-separated list (blanks around an item ignored): the items of every flag in
  /// order, or the file's when no flag gives the option (flags override the file, as for a scalar). An empty item,
  /// one given twice, or one `check` refuses is an error naming it.
  OptionTable& itemList(const char* name, const char* placeholder, std::vector<std::string>* target, const char* help,
                        std::function<Result<void>(const std::string&)> check = {});
  /// An integer or a number in [minimum, maximum].
  template <class T>
  OptionTable& number(const char* name, const char* placeholder, T* target, T minimum, T maximum, const char* help);
  /// Milliseconds in [minimum, maximum].
  OptionTable& milliseconds(const char* name, std::chrono::milliseconds* target, std::int64_t minimum,
                            std::int64_t maximum, const char* help);
  /// true|false (also 1/0, yes/no). switch_alone: given without a value it means true.
  OptionTable& boolean(const char* name, const char* placeholder, bool* target, const char* help,
                       bool switch_alone = false);
  /// Accepted but not listed in --help (an older spelling of a key).
  OptionTable& hidden(const char* name, Apply apply);
  /// --config FILE in this format.
  OptionTable& configFile(ConfigFileFormat format, const char* help);
  /// --log-level (debug, info, warn, error; default info) and --log-format (text, json; default as given).
  OptionTable& logging(LogFormat default_format);

  /// Parses the arguments after the program name and stores every value. Returns true when --help or -h was
  /// given (then nothing is stored), false after a successful parse, or the error naming the bad option.
  Result<bool> parse(std::span<const std::string> arguments);
  Result<bool> parse(int argc, const char* const* argv);

  /// usage, the options (each wrapped at 116 columns), --help, epilogue.
  std::string help() const;

  /// The levels --log-level/--log-format set, once parse() succeeded (the defaults before).
  LogLevel logLevel() const { return log_level_; }
  LogFormat logFormat() const { return log_format_; }
  /// Sets the logger (rams/host/log.hpp) to them.
  void applyLogging() const;

 private:
  struct Entry {
    std::string name, placeholder, help;
    bool listed;
  };
  OptionTable& add(const char* name, const char* placeholder, const char* help, bool listed,
                   po::value_semantic* semantic);
  po::value_semantic* scalar(const char* name, Apply apply, bool switch_alone = false);
  Result<void> loadConfigFile(const std::string& path, po::variables_map& values);

  std::string usage_, epilogue_;
  std::size_t column_;
  std::vector<Entry> entries_;
  std::shared_ptr<po::options_description> description_;
  bool has_config_ = false;
  ConfigFileFormat config_format_ = ConfigFileFormat::key_value;
  LogLevel log_level_ = LogLevel::info;
  LogFormat log_format_ = LogFormat::text;
  std::string format_help_;  // --log-format's help names the program's default
  std::set<std::string> flags_replace_file_;  // item lists: the file's values count only without a flag
};

/// An integer in [minimum, maximum] from its decimal text, or why not ("expected an integer in 1..64, got 'x'").
Result<std::int64_t> parseInteger(const std::string& text, std::int64_t minimum, std::int64_t maximum);
Result<std::uint64_t> parseUnsigned(const std::string& text, std::uint64_t minimum, std::uint64_t maximum);
Result<double> parseReal(const std::string& text, double minimum, double maximum);
Result<bool> parseBoolean(const std::string& text);
/// `text` without the blanks (space, tab, carriage return) at either end.
std::string trimBlanks(const std::string& text);

/// The command-line style of every program: long options only (--key=value, --key value), no abbreviations, so
/// a typo is an error and never another option.
inline constexpr int kLongOptionStyle = po::command_line_style::allow_long |
                                        po::command_line_style::long_allow_adjacent |
                                        po::command_line_style::long_allow_next;

/// The sentence for a Boost.Program_options error, in the words of these programs.
std::string describeOptionError(const po::error& error);

template <class T>
OptionTable& OptionTable::number(const char* name, const char* placeholder, T* target, T minimum, T maximum,
                                 const char* help) {
  return value(name, placeholder, help, [target, minimum, maximum](const std::string& text) -> Result<void> {
    if constexpr (std::is_floating_point_v<T>) {
      auto parsed = parseReal(text, static_cast<double>(minimum), static_cast<double>(maximum));
      if (!parsed) return Error{parsed.error()};
      *target = static_cast<T>(*parsed);
    } else if constexpr (std::is_signed_v<T>) {
      auto parsed = parseInteger(text, static_cast<std::int64_t>(minimum), static_cast<std::int64_t>(maximum));
      if (!parsed) return Error{parsed.error()};
      *target = static_cast<T>(*parsed);
    } else {
      auto parsed = parseUnsigned(text, static_cast<std::uint64_t>(minimum), static_cast<std::uint64_t>(maximum));
      if (!parsed) return Error{parsed.error()};
      *target = static_cast<T>(*parsed);
    }
    return {};
  });
}

}  // namespace rams::host
