#include "command_line.hpp"

#include <charconv>
#include <cmath>

namespace maghead::tools {

void CommandLine::flag(std::string_view name, bool* target) {
    options_.push_back({std::string(name), Kind::flag, target});
}
void CommandLine::versionAndHelp(bool* version, bool* help) {
    flag("--version", version);
    flag("--help", help);
    flag("-h", help);
}
void CommandLine::text(std::string_view name, std::string* target) {
    options_.push_back({std::string(name), Kind::text, target});
}
void CommandLine::number(std::string_view name, double* target, double min, double max) {
    options_.push_back({std::string(name), Kind::number, target, min, max});
}
void CommandLine::integer(std::string_view name, long* target, long min, long max) {
    options_.push_back(
        {std::string(name), Kind::integer, target, static_cast<double>(min), static_cast<double>(max)});
}
void CommandLine::hex(std::string_view name, std::int64_t* target) {
    options_.push_back({std::string(name), Kind::hex, target});
}
void CommandLine::positional(std::vector<std::string>* target, std::size_t max_count) {
    positional_ = target;
    max_positional_ = max_count;
}

bool CommandLine::assign(const Option& option, std::string_view value) {
    switch (option.kind) {
        case Kind::flag:
            return false;
        case Kind::text:
            *static_cast<std::string*>(option.target) = std::string(value);
            return true;
        case Kind::number: {
            double parsed = 0.0;
            const char* end = value.data() + value.size();
            const auto [ptr, ec] = std::from_chars(value.data(), end, parsed);
            if (value.empty() || ec != std::errc() || ptr != end || !std::isfinite(parsed)) {
                error_ = option.name + ": '" + std::string(value) + "' is not a number";
                return false;
            }
            if (parsed < option.min || parsed > option.max) {
                error_ = option.name + ": " + std::string(value) + " is outside [" +
                         std::to_string(option.min) + ", " + std::to_string(option.max) + "]";
                return false;
            }
            *static_cast<double*>(option.target) = parsed;
            return true;
        }
        case Kind::integer: {
            long parsed = 0;
            const char* end = value.data() + value.size();
            const auto [ptr, ec] = std::from_chars(value.data(), end, parsed);
            if (value.empty() || ec != std::errc() || ptr != end) {
                error_ = option.name + ": '" + std::string(value) + "' is not a whole number";
                return false;
            }
            if (static_cast<double>(parsed) < option.min || static_cast<double>(parsed) > option.max) {
                error_ = option.name + ": " + std::string(value) + " is outside [" +
                         std::to_string(static_cast<long>(option.min)) + ", " +
                         std::to_string(static_cast<long>(option.max)) + "]";
                return false;
            }
            *static_cast<long*>(option.target) = parsed;
            return true;
        }
        case Kind::hex: {
            std::string_view digits = value;
            if (digits.starts_with("0x") || digits.starts_with("0X")) digits.remove_prefix(2);
            std::uint64_t parsed = 0;
            const char* end = digits.data() + digits.size();
            const auto [ptr, ec] = std::from_chars(digits.data(), end, parsed, 16);
            if (digits.empty() || ec != std::errc() || ptr != end || parsed > 0x7FFFFFFFFFFFFFFFULL) {
                error_ = option.name + ": '" + std::string(value) + "' is not a hexadecimal device id";
                return false;
            }
            *static_cast<std::int64_t*>(option.target) = static_cast<std::int64_t>(parsed);
            return true;
        }
    }
    return false;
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
        if (match->kind == Kind::flag) {
            if (inline_value) {
                error_ = match->name + " takes no value";
                return false;
            }
            *static_cast<bool*>(match->target) = true;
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
        if (!assign(*match, value)) return false;
    }
    return true;
}

}  // namespace maghead::tools
