#include "options.hpp"

#include <boost/program_options/parsers.hpp>
#include <boost/program_options/value_semantic.hpp>
#include <charconv>
#include <cmath>

#include "rams/host/options.hpp"

namespace rams::ramsctl {

namespace po = boost::program_options;

Options::Options(std::span<const std::string_view> arguments, std::span<const OptionSpec> specs) {
  po::options_description description;
  for (const auto& spec : specs) {
    const std::string name(spec.name);
    if (spec.takes_value) {
      description.add_options()(name.c_str(), po::value<std::string>(), "");
    } else {
      description.add_options()(name.c_str(), "");
    }
  }
  try {
    const auto parsed = po::command_line_parser(std::vector<std::string>(arguments.begin(), arguments.end()))
                            .options(description)
                            .style(host::kLongOptionStyle)
                            .run();
    for (const auto& option : parsed.options) {
      if (option.position_key != -1 || option.string_key.empty()) {
        error_ = "unexpected argument '" + (option.original_tokens.empty() ? "" : option.original_tokens.front()) + "'";
        return;
      }
      given_.emplace_back(option.string_key, option.value.empty() ? std::string{} : option.value.front());
    }
  } catch (const po::error& error) {
    error_ = host::describeOptionError(error);
  }
}

bool Options::has(std::string_view name) const {
  for (const auto& [given, value] : given_)
    if (given == name) return true;
  return false;
}

std::optional<std::string_view> Options::value(std::string_view name) const {
  std::optional<std::string_view> found;
  for (const auto& [given, value] : given_)
    if (given == name) found = value;  // the last one wins, as in most tools
  return found;
}

std::optional<double> parseNumber(std::string_view text) {
  while (!text.empty() && text.front() == ' ') text.remove_prefix(1);
  while (!text.empty() && text.back() == ' ') text.remove_suffix(1);
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  double value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error != std::errc{} || end != text.data() + text.size() || !std::isfinite(value))
    return std::nullopt;
  return value;
}

std::optional<Eigen::Vector3d> parseVector3(std::string_view text) {
  Eigen::Vector3d vector;
  for (int i = 0; i < 3; ++i) {
    const auto comma = text.find(',');
    if ((i < 2) == (comma == std::string_view::npos)) return std::nullopt;
    const auto number = parseNumber(text.substr(0, comma));
    if (!number) return std::nullopt;
    vector[i] = *number;
    text = i < 2 ? text.substr(comma + 1) : std::string_view{};
  }
  return vector;
}

}  // namespace rams::ramsctl
