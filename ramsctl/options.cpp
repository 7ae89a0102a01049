#include "options.hpp"

#include <charconv>
#include <cmath>

namespace rams::ramsctl {

Options::Options(std::span<const std::string_view> arguments, std::span<const OptionSpec> specs) {
  for (std::size_t i = 0; i < arguments.size(); ++i) {
    std::string_view argument = arguments[i];
    if (argument.substr(0, 2) != "--") {
      error_ = "unexpected argument '" + std::string(argument) + "'";
      return;
    }
    argument.remove_prefix(2);
    std::string_view name = argument;
    std::optional<std::string_view> inline_value;
    if (const auto equals = argument.find('='); equals != std::string_view::npos) {
      name = argument.substr(0, equals);
      inline_value = argument.substr(equals + 1);
    }
    const OptionSpec* spec = nullptr;
    for (const auto& candidate : specs)
      if (candidate.name == name) spec = &candidate;
    if (spec == nullptr) {
      error_ = "unknown option '--" + std::string(name) + "'";
      return;
    }
    if (!spec->takes_value) {
      if (inline_value) {
        error_ = "option '--" + std::string(name) + "' takes no value";
        return;
      }
      given_.emplace_back(name, std::string_view{});
      continue;
    }
    if (!inline_value) {
      if (i + 1 >= arguments.size()) {
        error_ = "option '--" + std::string(name) + "' needs a value";
        return;
      }
      inline_value = arguments[++i];
    }
    given_.emplace_back(name, *inline_value);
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
