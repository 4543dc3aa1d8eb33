#include "command_line.hpp"

#include <charconv>
#include <cmath>
#include <sstream>

namespace maghead::settings {

namespace {

std::string shortest(double value) {
    std::ostringstream text;
    text << value;
    return text.str();
}

/// The number in `value`, or the problem with it.
std::string parseBounded(std::string_view name, std::string_view value, double min, double max,
                         double& parsed) {
    const char* end = value.data() + value.size();
    const auto [ptr, ec] = std::from_chars(value.data(), end, parsed);
    if (value.empty() || ec != std::errc() || ptr != end || !std::isfinite(parsed))
        return std::string(name) + ": '" + std::string(value) + "' is not a number";
    if (parsed < min || parsed > max)
        return std::string(name) + ": " + std::string(value) + " is outside [" + shortest(min) + ", " +
               shortest(max) + "]";
    return {};
}

}  // namespace

void CommandLine::add(std::string_view name, Accept accept) {
    options_.push_back({std::string(name), nullptr, std::move(accept)});
}

void CommandLine::flag(std::string_view name, bool* target) {
    options_.push_back({std::string(name), target, {}});
}

void CommandLine::versionAndHelp(bool* version, bool* help) {
    flag("--version", version);
    flag("--help", help);
    flag("-h", help);
}

void CommandLine::text(std::string_view name, std::string* target) {
    add(name, [target](std::string_view value) {
        *target = std::string(value);
        return std::string();
    });
}

void CommandLine::text(std::string_view name, std::optional<std::string>* target) {
    add(name, [target](std::string_view value) {
        *target = std::string(value);
        return std::string();
    });
}

std::string CommandLine::notOneOf(const std::string& name, std::string_view value,
                                  const std::vector<std::string>& words) {
    std::string listed;
    for (const std::string& word : words) listed += (listed.empty() ? "" : ", ") + word;
    return name + ": '" + std::string(value) + "' is not one of " + listed;
}

void CommandLine::choice(std::string_view name, std::string* target,
                         std::initializer_list<std::string_view> choices) {
    std::vector<std::string> allowed(choices.begin(), choices.end());
    add(name, [name = std::string(name), target, allowed](std::string_view value) {
        for (const std::string& each : allowed) {
            if (value == each) {
                *target = each;
                return std::string();
            }
        }
        return notOneOf(name, value, allowed);
    });
}

void CommandLine::number(std::string_view name, double* target, double min, double max) {
    add(name, [name = std::string(name), target, min, max](std::string_view value) {
        double parsed = 0.0;
        std::string problem = parseBounded(name, value, min, max, parsed);
        if (problem.empty()) *target = parsed;
        return problem;
    });
}

void CommandLine::number(std::string_view name, std::optional<double>* target, double min, double max) {
    add(name, [name = std::string(name), target, min, max](std::string_view value) {
        double parsed = 0.0;
        std::string problem = parseBounded(name, value, min, max, parsed);
        if (problem.empty()) *target = parsed;
        return problem;
    });
}

void CommandLine::integer(std::string_view name, long* target, long min, long max) {
    add(name, [name = std::string(name), target, min, max](std::string_view value) {
        long parsed = 0;
        const char* end = value.data() + value.size();
        const auto [ptr, ec] = std::from_chars(value.data(), end, parsed);
        if (value.empty() || ec != std::errc() || ptr != end)
            return name + ": '" + std::string(value) + "' is not a whole number";
        if (parsed < min || parsed > max)
            return name + ": " + std::string(value) + " is outside [" + std::to_string(min) + ", " +
                   std::to_string(max) + "]";
        *target = parsed;
        return std::string();
    });
}

void CommandLine::hex(std::string_view name, std::optional<std::uint64_t>* target) {
    addHex(name, target, true);
}

void CommandLine::deviceId(std::string_view name, std::optional<std::uint64_t>* target) {
    addHex(name, target, false);
}

void CommandLine::addHex(std::string_view name, std::optional<std::uint64_t>* target, bool zero_allowed) {
    add(name, [name = std::string(name), target, zero_allowed](std::string_view value) {
        std::string_view digits = value;
        if (digits.starts_with("0x") || digits.starts_with("0X")) digits.remove_prefix(2);
        std::uint64_t parsed = 0;
        const char* end = digits.data() + digits.size();
        const auto [ptr, ec] = std::from_chars(digits.data(), end, parsed, 16);
        if (digits.empty() || ec != std::errc() || ptr != end)
            return name + ": '" + std::string(value) + "' is not a device id (hex, e.g. 037003F8)";
        if (parsed == 0 && !zero_allowed) return name + ": 0 is not a device id (hex, e.g. 037003F8)";
        *target = parsed;
        return std::string();
    });
}

void CommandLine::positional(std::vector<std::string>* target, std::size_t max_count) {
    positional_ = target;
    max_positional_ = max_count;
}

bool CommandLine::parse(int argc, const char* const* argv) {
    for (int i = 1; i < argc; ++i) {
        std::string_view arg = argv[i];
        if (arg == "-" || !arg.starts_with("-")) {
            if (positional_ == nullptr || positional_->size() >= max_positional_) {
                error_ = "unexpected argument '" + std::string(arg) + "'";
                return false;
            }
            positional_->emplace_back(arg);
            continue;
        }
        std::optional<std::string_view> inline_value;
        if (const auto equals = arg.find('='); arg.starts_with("--") && equals != std::string_view::npos) {
            inline_value = arg.substr(equals + 1);
            arg = arg.substr(0, equals);
        }
        const Option* match = nullptr;
        for (const Option& option : options_) {
            if (option.name == arg) match = &option;
        }
        if (!match) {
            error_ = "unknown option '" + std::string(argv[i]) + "'";
            return false;
        }
        if (match->flag) {
            if (inline_value) {
                error_ = match->name + " takes no value";
                return false;
            }
            *match->flag = true;
            continue;
        }
        std::string_view value;
        if (inline_value) {
            value = *inline_value;
        } else if (i + 1 < argc) {
            value = argv[++i];
        } else {
            error_ = match->name + " needs a value";
            return false;
        }
        error_ = match->accept(value);
        if (!error_.empty()) return false;
    }
    return true;
}

}  // namespace maghead::settings
