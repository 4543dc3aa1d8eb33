#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace maghead::tools {

/// The one command-line parser of the tools and the test programs: "--name VALUE", "--name=VALUE",
/// flags and positional arguments. Each option writes into a variable the program owns; the
/// first problem is kept as one clear line.
class CommandLine {
public:
    void flag(std::string_view name, bool* target);
    void text(std::string_view name, std::string* target);
    /// A finite number within [min, max].
    void number(std::string_view name, double* target, double min, double max);
    /// --version, and --help or -h, as every tool takes them.
    void versionAndHelp(bool* version, bool* help);
    /// A whole number within [min, max].
    void integer(std::string_view name, long* target, long min, long max);
    /// An integer in hexadecimal, with or without 0x (an Xsens device id).
    void hex(std::string_view name, std::int64_t* target);
    /// Arguments that are not options ("-" is one) are appended to `target`, at most max_count
    /// of them; without this call any is an error.
    void positional(std::vector<std::string>* target, std::size_t max_count = SIZE_MAX);

    /// Parses argv; false with error() set on an unknown option, a missing or bad value.
    bool parse(int argc, const char* const* argv);
    const std::string& error() const { return error_; }

private:
    enum class Kind { flag, text, number, integer, hex };
    struct Option {
        std::string name;
        Kind kind;
        void* target;
        double min = 0.0, max = 0.0;
    };
    bool assign(const Option& option, std::string_view value);

    std::vector<Option> options_;
    std::vector<std::string>* positional_ = nullptr;
    std::size_t max_positional_ = 0;
    std::string error_;
};

/// The default LCM URL of magheadd: multicast that stays on this host (ttl=0).
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";
inline constexpr const char* kDefaultChannelPrefix = "MAGHEAD_";

}  // namespace maghead::tools
