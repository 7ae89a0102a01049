#pragma once
// The subcommands' `--name value` / `--name=value` / `--flag` options, read with Boost.Program_options in the
// style and error wording of every host program (rams/host/options.hpp); a subcommand reads them in its own order.
#include <Eigen/Core>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace rams::ramsctl {

struct OptionSpec {
  std::string_view name;  // without the leading "--"
  bool takes_value;
};

class Options {
 public:
  // On failure error() names the offending argument.
  Options(std::span<const std::string_view> arguments, std::span<const OptionSpec> specs);

  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  bool has(std::string_view name) const;
  std::optional<std::string_view> value(std::string_view name) const;

 private:
  std::vector<std::pair<std::string, std::string>> given_;
  std::string error_;
};

// "x,y,z" -> vector; nullopt when not three finite numbers.
std::optional<Eigen::Vector3d> parseVector3(std::string_view text);
// A finite number; nullopt otherwise.
std::optional<double> parseNumber(std::string_view text);

}  // namespace rams::ramsctl
